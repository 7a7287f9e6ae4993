//! Whether a mesh is convex: every vertex lies behind the plane of every triangle (seen
//! from the side its counter-clockwise winding faces). Then the whole mesh lies behind
//! each triangle's plane, so a ray that leaves a triangle toward its front can never
//! hit the mesh again, and the ray tracer need not test it (a glass ball's reflected
//! rays and the rays it refracts out).

use glam::Vec3A;
use rayon::prelude::*;

use super::Mesh;

/// How far in front of a triangle's plane a vertex may lie, as a share of the mesh's
/// size, and still count as behind it (rounding of flat faces split in triangles).
const PLANE_TOLERANCE: f32 = 1e-5;

/// Vertices per cluster: each triangle's plane is tested against a cluster's box first,
/// and against its vertices only where the box reaches in front of the plane.
const CLUSTER: usize = 32;

/// Largest `triangles x clusters` the test runs for (a convex mesh of about 500k
/// triangles). Larger meshes are reported as not convex, which only costs speed.
const MAX_BOX_TESTS: u64 = 200_000_000;

/// True when every vertex of `mesh` lies behind (or on) the plane of every triangle
/// with a non-zero area, to within `PLANE_TOLERANCE` of the mesh's size; false for an
/// empty mesh and for one too large to test.
///
/// The vertices are sorted along a Morton curve and cut into clusters of `CLUSTER`
/// with their bounding boxes. A box wholly behind a plane clears its vertices at once,
/// so each triangle tests a few clusters' vertices, not all of them: 27.6M instructions
/// for the sphere scene, where testing every vertex added about 100 ms to its first
/// frame.
pub fn is_convex(mesh: &Mesh) -> bool {
    let box_tests = mesh.triangles.len() as u64 * mesh.positions.len().div_ceil(CLUSTER) as u64;
    if mesh.triangles.is_empty() || box_tests > MAX_BOX_TESTS {
        return false;
    }
    let Some((lo, hi)) = mesh.bounds().map(|(lo, hi)| (Vec3A::from(lo), Vec3A::from(hi))) else {
        return false;
    };
    let positions: Vec<Vec3A> = mesh.positions.iter().map(|&p| Vec3A::from(p)).collect();
    let tolerance = PLANE_TOLERANCE * (hi - lo).length();
    if !tolerance.is_finite() {
        return false;
    }
    let mut sorted = positions.clone();
    // A flat axis (a floor's height) keeps every vertex at code 0 along it.
    let scale = 1023.0 / (hi - lo).max(Vec3A::splat(1e-30));
    sorted.sort_by_key(|&p| morton_code(((p - lo) * scale).as_uvec3().min(glam::UVec3::splat(1023))));
    let clusters: Vec<(Vec3A, Vec3A, &[Vec3A])> = sorted
        .chunks(CLUSTER)
        .map(|vertices| {
            let (lo, hi) = vertices
                .iter()
                .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), &p| {
                    (lo.min(p), hi.max(p))
                });
            ((lo + hi) * 0.5, (hi - lo) * 0.5, vertices)
        })
        .collect();
    mesh.triangles.par_iter().all(|&[a, b, c]| {
        let [a, b, c] = [a, b, c].map(|i| positions[i as usize]);
        let normal = (b - a).cross(c - a);
        let length = normal.length();
        if length <= 0.0 {
            return true;
        }
        let (normal, offset) = (normal / length, normal.dot(a) / length);
        let limit = offset + tolerance;
        clusters.iter().all(|&(centre, half, vertices)| {
            normal.dot(centre) + normal.abs().dot(half) <= limit || vertices.iter().all(|&p| normal.dot(p) <= limit)
        })
    })
}

/// The 30-bit Morton code of a point with 10-bit coordinates: their bits interleaved.
fn morton_code(p: glam::UVec3) -> u32 {
    let spread = |v: u32| {
        let v = (v | (v << 16)) & 0x0300_00FF;
        let v = (v | (v << 8)) & 0x0300_F00F;
        let v = (v | (v << 4)) & 0x030C_30C3;
        (v | (v << 2)) & 0x0924_9249
    };
    spread(p.x) | (spread(p.y) << 1) | (spread(p.z) << 2)
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::geometry::shapes::{cuboid, icosphere, triangular_prism};

    #[test]
    fn balls_boxes_and_prisms_are_convex() {
        assert!(is_convex(&icosphere("ball", 1.0, 3)));
        assert!(is_convex(&cuboid("box", Vec3::new(1.0, 2.0, 0.5))));
        assert!(is_convex(&triangular_prism("prism", 1.0, 2.0)));
    }

    #[test]
    fn morton_codes_interleave_the_coordinates() {
        assert_eq!(morton_code(glam::UVec3::new(1, 0, 0)), 1);
        assert_eq!(morton_code(glam::UVec3::new(0, 1, 0)), 2);
        assert_eq!(morton_code(glam::UVec3::new(0, 0, 1)), 4);
        assert_eq!(morton_code(glam::UVec3::splat(1023)), (1 << 30) - 1);
    }

    #[test]
    fn dents_inward_faces_and_empty_meshes_are_not() {
        let mut dented = icosphere("dented", 1.0, 3);
        dented.positions[0] *= 0.9;
        assert!(!is_convex(&dented));
        // The same ball with its triangles wound the other way: its vertices lie in
        // front of every plane.
        let mut inside_out = icosphere("inside out", 1.0, 2);
        for triangle in &mut inside_out.triangles {
            triangle.swap(1, 2);
        }
        assert!(!is_convex(&inside_out));
        assert!(!is_convex(&Mesh::default()));
    }
}
