//! Procedural meshes for the paper's scenes (sphere, cube, prism, ring) and floors.
//! All are closed and wound counter-clockwise seen from outside, except the open ring
//! and the floor, which are single surfaces.

use std::collections::HashMap;

use glam::{Vec2, Vec3};

use super::Mesh;

/// A geodesic sphere of `radius` around the origin: an icosahedron subdivided
/// `subdivisions` times (20 * 4^n triangles), with exact radial normals.
pub fn icosphere(name: &str, radius: f32, subdivisions: u32) -> Mesh {
    let (mut positions, mut triangles) = icosahedron();
    for _ in 0..subdivisions {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let mut midpoint = |i: u32, j: u32| {
                let key = (i.min(j), i.max(j));
                *midpoints.entry(key).or_insert_with(|| {
                    positions.push(((positions[i as usize] + positions[j as usize]) * 0.5).normalize());
                    positions.len() as u32 - 1
                })
            };
            let ab = midpoint(a, b);
            let bc = midpoint(b, c);
            let ca = midpoint(c, a);
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        triangles = next;
    }
    Mesh {
        name: name.to_owned(),
        normals: positions.clone(),
        positions: positions.into_iter().map(|p| p * radius).collect(),
        triangles,
    }
}

/// The 12 unit vertices and 20 faces of a regular icosahedron.
pub fn icosahedron() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let positions = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .map(|p| Vec3::from_array(p).normalize())
    .to_vec();
    let triangles = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    (positions, triangles)
}

/// Appends a flat planar polygon (convex, counter-clockwise seen from outside).
fn push_flat_polygon(mesh: &mut Mesh, corners: &[Vec3]) {
    let normal = (corners[1] - corners[0]).cross(corners[2] - corners[0]).normalize();
    let base = mesh.positions.len() as u32;
    mesh.positions.extend_from_slice(corners);
    mesh.normals.extend(std::iter::repeat_n(normal, corners.len()));
    for i in 1..corners.len() as u32 - 1 {
        mesh.triangles.push([base, base + i, base + i + 1]);
    }
}

/// An axis-aligned box centred on the origin with flat faces.
pub fn cuboid(name: &str, half_extents: Vec3) -> Mesh {
    let h = half_extents;
    let corner = |x: f32, y: f32, z: f32| Vec3::new(x * h.x, y * h.y, z * h.z);
    let mut mesh = Mesh {
        name: name.to_owned(),
        ..Mesh::default()
    };
    let faces = [
        [
            corner(1., -1., -1.),
            corner(1., 1., -1.),
            corner(1., 1., 1.),
            corner(1., -1., 1.),
        ],
        [
            corner(-1., -1., 1.),
            corner(-1., 1., 1.),
            corner(-1., 1., -1.),
            corner(-1., -1., -1.),
        ],
        [
            corner(-1., 1., -1.),
            corner(-1., 1., 1.),
            corner(1., 1., 1.),
            corner(1., 1., -1.),
        ],
        [
            corner(-1., -1., 1.),
            corner(-1., -1., -1.),
            corner(1., -1., -1.),
            corner(1., -1., 1.),
        ],
        [
            corner(-1., -1., 1.),
            corner(1., -1., 1.),
            corner(1., 1., 1.),
            corner(-1., 1., 1.),
        ],
        [
            corner(1., -1., -1.),
            corner(-1., -1., -1.),
            corner(-1., 1., -1.),
            corner(1., 1., -1.),
        ],
    ];
    for face in faces {
        push_flat_polygon(&mut mesh, &face);
    }
    mesh
}

/// A prism with an equilateral triangular cross-section of circumradius `radius` in
/// the XY plane, extruded `half_length` either side along Z, with flat faces.
pub fn triangular_prism(name: &str, radius: f32, half_length: f32) -> Mesh {
    let corners: Vec<Vec2> = (0..3)
        .map(|i| {
            let angle = std::f32::consts::FRAC_PI_2 + i as f32 * std::f32::consts::TAU / 3.0;
            Vec2::new(angle.cos(), angle.sin()) * radius
        })
        .collect();
    let at = |c: Vec2, z: f32| Vec3::new(c.x, c.y, z);
    let mut mesh = Mesh {
        name: name.to_owned(),
        ..Mesh::default()
    };
    push_flat_polygon(
        &mut mesh,
        &[
            at(corners[0], half_length),
            at(corners[1], half_length),
            at(corners[2], half_length),
        ],
    );
    push_flat_polygon(
        &mut mesh,
        &[
            at(corners[2], -half_length),
            at(corners[1], -half_length),
            at(corners[0], -half_length),
        ],
    );
    for i in 0..3 {
        let (a, b) = (corners[i], corners[(i + 1) % 3]);
        push_flat_polygon(
            &mut mesh,
            &[
                at(a, -half_length),
                at(b, -half_length),
                at(b, half_length),
                at(a, half_length),
            ],
        );
    }
    mesh
}

/// An open cylinder (a band with no caps) of `radius` about the Y axis, from
/// `-half_height` to `half_height`, with outward radial normals.
pub fn open_cylinder(name: &str, radius: f32, half_height: f32, segments: u32) -> Mesh {
    let mut mesh = Mesh {
        name: name.to_owned(),
        ..Mesh::default()
    };
    for i in 0..segments {
        let angle = i as f32 / segments as f32 * std::f32::consts::TAU;
        let normal = Vec3::new(angle.cos(), 0.0, angle.sin());
        mesh.positions.push(normal * radius - Vec3::Y * half_height);
        mesh.positions.push(normal * radius + Vec3::Y * half_height);
        mesh.normals.extend([normal, normal]);
    }
    for i in 0..segments {
        let j = (i + 1) % segments;
        let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
        mesh.triangles.push([b0, t0, t1]);
        mesh.triangles.push([b0, t1, b1]);
    }
    mesh
}

/// A square in the XZ plane centred on the origin, facing +Y.
pub fn floor(name: &str, half_size: f32) -> Mesh {
    let h = half_size;
    let mut mesh = Mesh {
        name: name.to_owned(),
        ..Mesh::default()
    };
    push_flat_polygon(
        &mut mesh,
        &[
            Vec3::new(-h, 0.0, h),
            Vec3::new(h, 0.0, h),
            Vec3::new(h, 0.0, -h),
            Vec3::new(-h, 0.0, -h),
        ],
    );
    mesh
}

/// The squares of one colour of a `tiles x tiles` checkerboard covering the square of
/// [`floor`]: those whose (column + row) parity equals `parity` (0 or 1). The two
/// parities together tile the floor exactly.
pub fn checker_floor(name: &str, half_size: f32, tiles: u32, parity: u32) -> Mesh {
    let mut mesh = Mesh {
        name: name.to_owned(),
        ..Mesh::default()
    };
    let tile = 2.0 * half_size / tiles as f32;
    for row in 0..tiles {
        for column in (0..tiles).filter(|c| (c + row) % 2 == parity % 2) {
            let (x0, z0) = (-half_size + column as f32 * tile, -half_size + row as f32 * tile);
            let (x1, z1) = (x0 + tile, z0 + tile);
            push_flat_polygon(
                &mut mesh,
                &[
                    Vec3::new(x0, 0.0, z1),
                    Vec3::new(x1, 0.0, z1),
                    Vec3::new(x1, 0.0, z0),
                    Vec3::new(x0, 0.0, z0),
                ],
            );
        }
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed mesh wound counter-clockwise from outside encloses a positive volume.
    fn signed_volume(mesh: &Mesh) -> f32 {
        mesh.triangles
            .iter()
            .map(|&[a, b, c]| {
                let [pa, pb, pc] = [a, b, c].map(|i| mesh.positions[i as usize]);
                pa.dot(pb.cross(pc)) / 6.0
            })
            .sum()
    }

    #[test]
    fn closed_shapes_are_wound_outward_with_the_right_volume() {
        let sphere = icosphere("s", 1.0, 4);
        assert_eq!(sphere.triangles.len(), 20 * 4usize.pow(4));
        let v = signed_volume(&sphere);
        assert!((v - 4.0 / 3.0 * std::f32::consts::PI).abs() < 0.02, "sphere volume {v}");
        let cube = cuboid("c", Vec3::ONE);
        assert!(
            (signed_volume(&cube) - 8.0).abs() < 1e-4,
            "cube volume {}",
            signed_volume(&cube)
        );
        let prism = triangular_prism("p", 1.0, 1.0);
        // Equilateral triangle of circumradius 1 has area 3 sqrt(3) / 4; length 2.
        let expected = 3.0 * 3f32.sqrt() / 4.0 * 2.0;
        assert!(
            (signed_volume(&prism) - expected).abs() < 1e-4,
            "prism volume {}",
            signed_volume(&prism)
        );
    }

    #[test]
    fn flat_normals_agree_with_winding() {
        for mesh in [
            cuboid("c", Vec3::ONE),
            triangular_prism("p", 1.0, 1.0),
            floor("f", 1.0),
            checker_floor("k", 1.0, 4, 1),
        ] {
            for &[a, b, c] in &mesh.triangles {
                let [pa, pb, pc] = [a, b, c].map(|i| mesh.positions[i as usize]);
                let face = (pb - pa).cross(pc - pa).normalize();
                assert!(
                    face.dot(mesh.normals[a as usize]) > 0.999,
                    "{}: normal disagrees with winding",
                    mesh.name
                );
            }
        }
    }
}
