//! The symmetry of a specular mesh, found from its vertices, normals and triangles, so
//! that a bake without a `[light_samples]` choice bakes only the light directions the
//! symmetry does not give for free (the paper's section 3.1: a sphere needs one light
//! sample, a body of revolution one per polar angle).
//!
//! Every test is stated as a fraction of the mesh's bounding radius R (measured from
//! the centre of its bounding box, the centre the bake rotates samples about):
//! - **sphere**: every vertex lies within [`SYMMETRY_TOLERANCE`] R of the sphere of
//!   radius R, every normal points away from the centre within the same tolerance,
//!   no edge's chord sags more than [`MAX_FACET_SAG`] R below the sphere, and the
//!   triangles cover the whole sphere (their area within 3% of 4 pi R^2);
//! - **axial**: the line of every vertex normal passes within [`SYMMETRY_TOLERANCE`] R
//!   of one axis through the centre (the normals lie in meridian planes), and the
//!   vertices' azimuths about that axis leave no gap wider than a facet whose sag is
//!   [`MAX_FACET_SAG`] of its radius (about 16 degrees). The axis is the direction
//!   every normal's moment `(p - c) x n` is most nearly perpendicular to.

use glam::{DVec3, Vec3};

use crate::geometry::Mesh;

/// How far (as a fraction of the bounding radius) a mesh may be from an exact
/// symmetry and still be baked with it.
pub const SYMMETRY_TOLERANCE: f32 = 1e-3;

/// The largest sag of a facet below the smooth surface, as a fraction of its radius,
/// for a faceted mesh to count as smooth.
pub const MAX_FACET_SAG: f32 = 0.01;

/// The symmetry a mesh was found to have.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Symmetry {
    /// A sphere about the centre of its bounding box.
    Sphere,
    /// A body of revolution about `axis` (unit, through the centre of the bounding
    /// box, in the mesh's frame).
    Axial {
        /// The axis of revolution.
        axis: Vec3,
    },
    /// Neither.
    None,
}

impl Symmetry {
    /// Whether an axial symmetry's axis is the mesh's +Y (or -Y) axis, about which
    /// axial light samples are laid out.
    pub fn about_y(&self) -> bool {
        matches!(self, Symmetry::Axial { axis } if axis.y.abs() >= 1.0 - SYMMETRY_TOLERANCE)
    }

    /// A short description, for `game inspect` and the bake table.
    pub fn describe(&self) -> String {
        match self {
            Symmetry::Sphere => "sphere".to_owned(),
            Symmetry::Axial { .. } if self.about_y() => "axial about +Y".to_owned(),
            Symmetry::Axial { axis } => format!("axial about ({:.3}, {:.3}, {:.3})", axis.x, axis.y, axis.z),
            Symmetry::None => "none".to_owned(),
        }
    }
}

/// The symmetry of `mesh` within [`SYMMETRY_TOLERANCE`] and [`MAX_FACET_SAG`].
pub fn detect_symmetry(mesh: &Mesh) -> Symmetry {
    let Some((lo, hi)) = mesh.bounds() else {
        return Symmetry::None;
    };
    if mesh.triangles.is_empty() || mesh.normals.len() != mesh.positions.len() {
        return Symmetry::None;
    }
    let centre = ((lo + hi) * 0.5).as_dvec3();
    let radius = mesh
        .positions
        .iter()
        .map(|p| (p.as_dvec3() - centre).length())
        .fold(0.0, f64::max);
    if radius <= 0.0 {
        return Symmetry::None;
    }
    if is_sphere(mesh, centre, radius) {
        return Symmetry::Sphere;
    }
    let axis = least_moment_axis(mesh, centre);
    if is_axial(mesh, centre, radius, axis) {
        // Point the axis up where it can, so that +Y and -Y read the same.
        let axis = if axis.y < 0.0 || (axis.y == 0.0 && (axis.x + axis.z) < 0.0) {
            -axis
        } else {
            axis
        };
        return Symmetry::Axial { axis: axis.as_vec3() };
    }
    Symmetry::None
}

fn is_sphere(mesh: &Mesh, centre: DVec3, radius: f64) -> bool {
    let tolerance = f64::from(SYMMETRY_TOLERANCE) * radius;
    let on_sphere = mesh.positions.iter().zip(&mesh.normals).all(|(p, n)| {
        let d = p.as_dvec3() - centre;
        let distance = d.length();
        (radius - distance) <= tolerance
            && distance > 0.0
            && n.as_dvec3().normalize_or_zero().dot(d / distance) >= 1.0 - f64::from(SYMMETRY_TOLERANCE)
    });
    if !on_sphere {
        return false;
    }
    let max_sag = f64::from(MAX_FACET_SAG) * radius;
    let mut area = 0.0;
    for triangle in &mesh.triangles {
        let [a, b, c] = triangle.map(|i| mesh.positions[i as usize].as_dvec3());
        for (p, q) in [(a, b), (b, c), (c, a)] {
            let half_chord = 0.5 * (p - q).length();
            let sag = radius - (radius * radius - half_chord * half_chord).max(0.0).sqrt();
            if sag > max_sag {
                return false;
            }
        }
        area += 0.5 * (b - a).cross(c - a).length();
    }
    let sphere_area = 4.0 * std::f64::consts::PI * radius * radius;
    (0.97..=1.0 + 1e-3).contains(&(area / sphere_area))
}

/// The unit direction `a` minimising `sum ((p - c) x n . a)^2` over the vertices:
/// the axis every normal line meets, for a body of revolution.
fn least_moment_axis(mesh: &Mesh, centre: DVec3) -> DVec3 {
    let mut moments = [[0.0f64; 3]; 3];
    for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
        let l = (p.as_dvec3() - centre).cross(n.as_dvec3());
        let l = l.to_array();
        for (i, row) in moments.iter_mut().enumerate() {
            for (j, value) in row.iter_mut().enumerate() {
                *value += l[i] * l[j];
            }
        }
    }
    let apply = |v: DVec3, shift: f64| {
        let m = moments;
        DVec3::new(
            shift * v.x - (m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z),
            shift * v.y - (m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z),
            shift * v.z - (m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z),
        )
    };
    let rayleigh = |v: DVec3| v.dot(DVec3::splat(0.0) - apply(v, 0.0));
    // Power iteration on trace * I - M, whose largest eigenvector is M's smallest.
    let trace = moments[0][0] + moments[1][1] + moments[2][2];
    [DVec3::X, DVec3::Y, DVec3::Z]
        .into_iter()
        .map(|start| {
            let mut v = start;
            for _ in 0..200 {
                v = apply(v, trace).normalize_or(v);
            }
            v
        })
        .min_by(|a, b| rayleigh(*a).total_cmp(&rayleigh(*b)))
        .unwrap_or(DVec3::Y)
}

fn is_axial(mesh: &Mesh, centre: DVec3, radius: f64, axis: DVec3) -> bool {
    let tolerance = f64::from(SYMMETRY_TOLERANCE) * radius;
    let meridional = mesh.positions.iter().zip(&mesh.normals).all(|(p, n)| {
        let moment = (p.as_dvec3() - centre).cross(n.as_dvec3().normalize_or_zero());
        moment.dot(axis).abs() <= tolerance
    });
    if !meridional {
        return false;
    }
    let across = axis.any_orthonormal_vector();
    let other = axis.cross(across);
    let mut azimuths: Vec<f64> = mesh
        .positions
        .iter()
        .filter_map(|p| {
            let d = p.as_dvec3() - centre;
            let radial = d - axis * d.dot(axis);
            (radial.length() > tolerance).then(|| radial.dot(other).atan2(radial.dot(across)))
        })
        .collect();
    if azimuths.is_empty() {
        return false;
    }
    azimuths.sort_by(f64::total_cmp);
    let widest_gap = azimuths.windows(2).map(|pair| pair[1] - pair[0]).fold(
        azimuths[0] + std::f64::consts::TAU - azimuths[azimuths.len() - 1],
        f64::max,
    );
    widest_gap <= 2.0 * (1.0 - f64::from(MAX_FACET_SAG)).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes;
    use glam::Quat;

    fn transformed(mesh: &Mesh, rotation: Quat, offset: Vec3) -> Mesh {
        Mesh {
            name: mesh.name.clone(),
            positions: mesh.positions.iter().map(|p| rotation * *p + offset).collect(),
            normals: mesh.normals.iter().map(|n| rotation * *n).collect(),
            triangles: mesh.triangles.clone(),
        }
    }

    #[test]
    fn spheres_and_bodies_of_revolution_are_found_and_boxes_are_not() {
        let ball = shapes::icosphere("ball", 1.0, 3);
        assert_eq!(detect_symmetry(&ball), Symmetry::Sphere);
        let moved = transformed(&ball, Quat::from_rotation_x(0.4), Vec3::new(3.0, -1.0, 2.0));
        assert_eq!(
            detect_symmetry(&moved),
            Symmetry::Sphere,
            "a moved ball is still a sphere"
        );
        // A coarse icosphere's facets sag more than 1% of its radius.
        assert_ne!(detect_symmetry(&shapes::icosphere("coarse", 1.0, 1)), Symmetry::Sphere);
        let cube = shapes::cuboid("cube", Vec3::ONE);
        assert_eq!(detect_symmetry(&cube), Symmetry::None);
    }

    #[test]
    fn a_tilted_ring_is_axial_about_its_own_axis() {
        let ring = shapes::open_cylinder("ring", 1.0, 0.5, 64);
        let found = detect_symmetry(&ring);
        assert!(found.about_y(), "{found:?}");
        let tilt = Quat::from_rotation_z(0.6);
        let tilted = transformed(&ring, tilt, Vec3::new(0.5, 0.0, 0.0));
        let Symmetry::Axial { axis } = detect_symmetry(&tilted) else {
            panic!("the tilted ring must be axial");
        };
        assert!(axis.dot(tilt * Vec3::Y).abs() > 0.9999, "axis {axis:?}");
        assert!(!detect_symmetry(&tilted).about_y());
        // Half a ring is not symmetric under every rotation about its axis.
        let mut half = ring.clone();
        half.triangles
            .retain(|t| t.iter().all(|&i| ring.positions[i as usize].z >= -1e-6));
        let used: std::collections::BTreeSet<u32> = half.triangles.iter().flatten().copied().collect();
        let keep: Vec<u32> = used.into_iter().collect();
        let remap = |i: u32| keep.binary_search(&i).unwrap_or_default() as u32;
        half.positions = keep.iter().map(|&i| ring.positions[i as usize]).collect();
        half.normals = keep.iter().map(|&i| ring.normals[i as usize]).collect();
        half.triangles = half.triangles.iter().map(|t| t.map(remap)).collect();
        assert_eq!(detect_symmetry(&half), Symmetry::None);
    }
}
