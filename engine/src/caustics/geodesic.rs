//! Geodesic spheres of light directions (Wyman, Hansen and Shirley 2004, sec. 4.1):
//! an icosahedron subdivided `n` times with its vertices projected to the unit sphere.
//!
//! Vertex sets are nested: the vertices of level `n` are the first `10 * 4^n + 2`
//! vertices of every finer level, so a denser bake keeps every sample already baked.
//! Queries never scan the samples. Each face of level `n` is split into the four faces
//! `4f .. 4f + 3` of level `n + 1` (three corners, then the middle), and the children
//! tile their parent exactly (midpoints lie on the parent's great-circle edges), so
//! the face containing a direction is found by descent: the nearest of the 20
//! icosahedron faces, then per level the side of the middle child's three edges. A
//! walk across edges from a nearby face (the previous answer along a path) is cheaper
//! when it is short; a greedy climb over neighbours finds the nearest sample.

use glam::{Vec3A, Vec4};

use crate::geometry::shapes::icosahedron;

/// Finest subdivision level supported (40,962 vertices, 81,920 faces).
pub const MAX_GEODESIC_LEVEL: u32 = 6;

/// The face containing a direction, with the weights of its three vertices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphericalTriangle {
    /// Index of the face.
    pub face: u32,
    /// Its vertex indices (counter-clockwise seen from outside).
    pub vertices: [u32; 3],
    /// Barycentric weights of the direction's gnomonic projection onto the face's
    /// plane: non-negative, summing to 1, 1 at a vertex and 0 on the opposite edge, so
    /// a blend with them is continuous across edges.
    pub weights: [f32; 3],
}

/// A face's three edge planes through the centre, `v_i x v_(i+1)` for edge i (vertex i
/// to i + 1): a direction is on the face's side of edge i when its dot product with
/// plane i is not negative, and its barycentric weights are its dot products with the
/// planes opposite each vertex over the face's volume. One cache line per face, so a
/// walk step reads one line instead of a face and three vertices.
///
/// The planes are stored by coordinate (`rows[k]` holds coordinate k of planes 0, 1
/// and 2), so a direction's three sides are three products and two sums of four
/// lanes. They are summed in a dot product's order, so each side is bit for bit the
/// plane's dot product with the direction.
#[derive(Clone, Copy, Debug)]
#[repr(align(64))]
struct EdgePlanes {
    rows: [Vec4; 3],
    /// `1 / (a . (b x c))`.
    inverse_volume: f32,
}

impl EdgePlanes {
    fn new(planes: [Vec3A; 3], inverse_volume: f32) -> Self {
        Self {
            rows: std::array::from_fn(|k| Vec4::new(planes[0][k], planes[1][k], planes[2][k], 0.0)),
            inverse_volume,
        }
    }

    /// The dot products of `v` with planes 0, 1 and 2 (lanes x, y and z; w is 0).
    #[inline(always)]
    fn sides(&self, v: Vec3A) -> Vec4 {
        let [x, y, z] = self.rows;
        x * v.x + y * v.y + z * v.z
    }
}

/// Bit i set where lane i of `sides` (i < 3) is negative: the edges a direction lies
/// beyond.
#[inline(always)]
fn beyond_edges(sides: Vec4) -> u32 {
    sides.cmplt(Vec4::ZERO).bitmask() & 0b111
}

/// A geodesic sphere at one subdivision level.
#[derive(Clone, Debug)]
pub struct GeodesicSphere {
    level: u32,
    vertices: Vec<Vec3A>,
    faces: Vec<[u32; 3]>,
    /// Edge planes of every level's faces, coarsest first (the last is this level's).
    level_planes: Vec<Vec<EdgePlanes>>,
    /// Unit centres of the 20 icosahedron faces, four at a time: `x`, `y`, `z` of
    /// faces `4 g..4 g + 4` in group `g`.
    top_centres: Box<[[Vec4; 3]; 5]>,
    /// For each face, the face across each edge (edge i runs from vertex i to i+1).
    face_neighbours: Vec<[u32; 3]>,
    /// For each vertex, its neighbouring vertices.
    vertex_neighbours: Vec<Vec<u32>>,
    /// For each vertex, the faces around it.
    vertex_faces: Vec<Vec<u32>>,
    /// Unit face centres.
    face_centres: Vec<Vec3A>,
}

impl GeodesicSphere {
    /// The geodesic sphere of `level` subdivisions (clamped to [`MAX_GEODESIC_LEVEL`]).
    pub fn new(level: u32) -> Self {
        let level = level.min(MAX_GEODESIC_LEVEL);
        let (positions, mut faces) = icosahedron();
        let mut vertices: Vec<Vec3A> = positions.into_iter().map(Vec3A::from).collect();
        let centres: Vec<Vec3A> = faces
            .iter()
            .map(|face| {
                let [a, b, c] = face.map(|v| vertices[v as usize]);
                (a + b + c).normalize()
            })
            .collect();
        let top_centres = Box::new(std::array::from_fn(|group| {
            let four = &centres[4 * group..4 * group + 4];
            std::array::from_fn(|axis| Vec4::from_array(std::array::from_fn(|k| four[k][axis])))
        }));
        let planes_of = |faces: &[[u32; 3]], vertices: &[Vec3A]| -> Vec<EdgePlanes> {
            faces
                .iter()
                .map(|face| {
                    let [a, b, c] = face.map(|v| vertices[v as usize]);
                    EdgePlanes::new([a.cross(b), b.cross(c), c.cross(a)], 1.0 / a.dot(b.cross(c)))
                })
                .collect()
        };
        let mut level_planes = vec![planes_of(&faces, &vertices)];
        for _ in 0..level {
            let mut midpoints = std::collections::HashMap::new();
            let mut next = Vec::with_capacity(faces.len() * 4);
            for [a, b, c] in faces {
                let mut midpoint = |i: u32, j: u32| {
                    *midpoints.entry((i.min(j), i.max(j))).or_insert_with(|| {
                        vertices.push((vertices[i as usize] + vertices[j as usize]).normalize());
                        vertices.len() as u32 - 1
                    })
                };
                let (ab, bc, ca) = (midpoint(a, b), midpoint(b, c), midpoint(c, a));
                next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            }
            faces = next;
            level_planes.push(planes_of(&faces, &vertices));
        }
        let mut edge_faces = std::collections::HashMap::new();
        for (f, face) in faces.iter().enumerate() {
            for i in 0..3 {
                edge_faces.insert((face[i], face[(i + 1) % 3]), f as u32);
            }
        }
        let face_neighbours = faces
            .iter()
            .map(|face| std::array::from_fn(|i| edge_faces[&(face[(i + 1) % 3], face[i])]))
            .collect();
        let mut vertex_neighbours = vec![Vec::new(); vertices.len()];
        for face in &faces {
            for i in 0..3 {
                let (a, b) = (face[i], face[(i + 1) % 3]);
                if !vertex_neighbours[a as usize].contains(&b) {
                    vertex_neighbours[a as usize].push(b);
                }
                if !vertex_neighbours[b as usize].contains(&a) {
                    vertex_neighbours[b as usize].push(a);
                }
            }
        }
        let mut vertex_faces = vec![Vec::new(); vertices.len()];
        for (f, face) in faces.iter().enumerate() {
            for &v in face {
                vertex_faces[v as usize].push(f as u32);
            }
        }
        let face_centres = faces
            .iter()
            .map(|f| (vertices[f[0] as usize] + vertices[f[1] as usize] + vertices[f[2] as usize]).normalize())
            .collect();
        Self {
            level,
            vertices,
            faces,
            level_planes,
            top_centres,
            face_neighbours,
            vertex_neighbours,
            vertex_faces,
            face_centres,
        }
    }

    /// The edge planes of this level's faces.
    fn edge_planes(&self) -> &[EdgePlanes] {
        &self.level_planes[self.level_planes.len() - 1]
    }

    /// The subdivision level.
    pub fn level(&self) -> u32 {
        self.level
    }

    /// Unit vertex directions; the first `10 * 4^k + 2` are level `k`'s.
    pub fn vertices(&self) -> &[Vec3A] {
        &self.vertices
    }

    /// Faces as counter-clockwise vertex triples.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// The face across edge `edge` (from vertex `edge` to `edge + 1`) of `face`.
    pub fn face_neighbour(&self, face: u32, edge: usize) -> u32 {
        self.face_neighbours[face as usize][edge]
    }

    /// The dot products of `v` with the edge planes of `face`, `v_i x v_(i+1)` for edge
    /// i (vertex i to i + 1): a point is on the face's side of edge i when its product
    /// with plane i is not negative.
    #[inline]
    pub fn face_sides(&self, face: u32, v: Vec3A) -> [f32; 3] {
        let [x, y, z, _] = self.edge_planes()[face as usize].sides(v).to_array();
        [x, y, z]
    }

    /// Unit face centres.
    pub fn face_centres(&self) -> &[Vec3A] {
        &self.face_centres
    }

    /// Vertex count of level `level`: 12, 42, 162, 642, 2562, 10242, 40962.
    pub fn vertex_count(level: u32) -> usize {
        10 * 4usize.pow(level) + 2
    }

    /// Face count of level `level`: 20 * 4^level.
    pub fn face_count(level: u32) -> usize {
        20 * 4usize.pow(level)
    }

    /// Walks from `face` across edges toward `direction`, at most `steps` steps: the
    /// face that contains it with the direction's sides of its edges, or `None` when
    /// it is farther.
    fn walk(&self, mut face: u32, direction: Vec3A, steps: usize) -> Option<(u32, Vec4)> {
        let edge_planes = self.edge_planes();
        for step in 0..steps {
            let sides = edge_planes[face as usize].sides(direction);
            let beyond = beyond_edges(sides);
            if beyond == 0 {
                return Some((face, sides));
            }
            // The first edge beyond, from edge `step % 3` on: varying the first edge
            // examined keeps ties from cycling.
            let rotate = (step % 3) as u32;
            let rotated = (beyond >> rotate | beyond << (3 - rotate)) & 0b111;
            let edge = (rotated.trailing_zeros() + rotate) % 3;
            face = self.face_neighbours[face as usize][edge as usize];
        }
        None
    }

    /// The face containing `direction` by descent from the icosahedron: the same answer
    /// for the same direction whatever came before, in `3 * level` plane tests.
    fn descend(&self, direction: Vec3A) -> u32 {
        let mut face = self.nearest_top_face(direction);
        for planes in &self.level_planes[1..] {
            // The middle child [ab, bc, ca]: beyond its edge ab-bc lies corner b's
            // child, beyond bc-ca corner c's, beyond ca-ab corner a's. The first edge
            // the direction lies beyond is found without branches: which child holds
            // it cannot be predicted from the previous lookup's.
            let beyond = beyond_edges(planes[4 * face as usize + 3].sides(direction));
            // Bit i set where child i (a, b, c) lies beyond the middle.
            let children = (beyond << 1 & 0b110) | beyond >> 2;
            let child = (children | 1 << 3).trailing_zeros();
            face = 4 * face + child;
        }
        face
    }

    /// The icosahedron face whose centre is nearest `direction` (largest dot product;
    /// the last of equals; face 0 for a NaN direction), which is the face containing
    /// it: four dot products at a time, and the largest found without branches, as
    /// this runs for every lookup whose walk is too long.
    fn nearest_top_face(&self, direction: Vec3A) -> u32 {
        let (x, y, z) = (
            Vec4::splat(direction.x),
            Vec4::splat(direction.y),
            Vec4::splat(direction.z),
        );
        let dots = self.top_centres.map(|[cx, cy, cz]| cx * x + cy * y + cz * z);
        let largest = Vec4::splat(dots.iter().fold(Vec4::NEG_INFINITY, |m, d| m.max(*d)).max_element());
        let equal = dots.iter().enumerate().fold(0u32, |bits, (group, d)| {
            bits | d.cmpeq(largest).bitmask() << (4 * group)
        });
        equal.checked_ilog2().unwrap_or(0)
    }

    /// The face containing `direction` (unit), with the blend weights of its vertices.
    pub fn containing_triangle(&self, direction: Vec3A) -> SphericalTriangle {
        let face = self.descend(direction);
        self.triangle(face, self.edge_planes()[face as usize].sides(direction))
    }

    /// Same as [`Self::containing_triangle`], walking from `start`, a face near the
    /// direction (such as the previous answer along a path), when the walk is short;
    /// any face index works.
    pub fn containing_triangle_from(&self, start: u32, direction: Vec3A) -> SphericalTriangle {
        // Beyond a few steps the descent is cheaper.
        const WALK_STEPS: usize = 3;
        let walked = (start as usize)
            .lt(&self.faces.len())
            .then(|| self.walk(start, direction, WALK_STEPS))
            .flatten();
        match walked {
            Some((face, sides)) => self.triangle(face, sides),
            None => self.containing_triangle(direction),
        }
    }

    /// `face` with the blend weights of a direction in it, given the direction's
    /// `sides` of the face's edges.
    #[inline(always)]
    fn triangle(&self, face: u32, sides: Vec4) -> SphericalTriangle {
        let vertices = self.faces[face as usize];
        // Solve direction = wa a + wb b + wc c, then normalise (Cramer's rule: the
        // weight of each vertex is the direction's side of the opposite edge's plane).
        let raw = (sides * self.edge_planes()[face as usize].inverse_volume).max(Vec4::ZERO);
        let raw = [raw.y, raw.z, raw.x];
        let sum = raw[0] + raw[1] + raw[2];
        let weights = if sum > 0.0 {
            raw.map(|w| w / sum)
        } else {
            [1.0, 0.0, 0.0]
        };
        SphericalTriangle {
            face,
            vertices,
            weights,
        }
    }

    /// Index of the vertex nearest to `direction` (largest dot product).
    pub fn nearest_vertex(&self, direction: Vec3A) -> u32 {
        let triangle = self.containing_triangle(direction);
        let dot = |v: u32| self.vertices[v as usize].dot(direction);
        let mut best = triangle
            .vertices
            .into_iter()
            .max_by(|&a, &b| dot(a).total_cmp(&dot(b)))
            .unwrap_or(0);
        // Greedy climb: on a Delaunay-like triangulation it ends at the nearest vertex.
        while let Some(better) = self.vertex_neighbours[best as usize]
            .iter()
            .copied()
            .filter(|&n| dot(n) > dot(best))
            .max_by(|&a, &b| dot(a).total_cmp(&dot(b)))
        {
            best = better;
        }
        best
    }

    /// Index of the face whose centre is nearest to `direction`.
    pub fn nearest_face_centre(&self, direction: Vec3A) -> u32 {
        let dot = |f: u32| self.face_centres[f as usize].dot(direction);
        let mut best = self.containing_triangle(direction).face;
        // Climb over every face sharing a vertex: edge neighbours alone can stall.
        loop {
            let around = self.faces[best as usize]
                .iter()
                .flat_map(|&v| self.vertex_faces[v as usize].iter().copied());
            match around
                .filter(|&f| dot(f) > dot(best))
                .max_by(|&a, &b| dot(a).total_cmp(&dot(b)))
            {
                Some(better) => best = better,
                None => return best,
            }
        }
    }

    /// Solid angle (sr) each vertex stands for: a third of the spherical area of every
    /// face around it. Sums to 4 pi; the normaliser of a barycentric splat onto vertices.
    pub fn vertex_solid_angles(&self) -> Vec<f32> {
        let mut angles = vec![0.0; self.vertices.len()];
        for face in &self.faces {
            let [a, b, c] = face.map(|v| self.vertices[v as usize]);
            let area = spherical_triangle_area(a, b, c);
            for v in face {
                angles[*v as usize] += area / 3.0;
            }
        }
        angles
    }
}

/// Area (sr) of the spherical triangle of unit vectors a, b, c (Van Oosterom-Strackee).
pub fn spherical_triangle_area(a: Vec3A, b: Vec3A, c: Vec3A) -> f32 {
    let numerator = a.dot(b.cross(c)).abs();
    let denominator = 1.0 + a.dot(b) + b.dot(c) + c.dot(a);
    2.0 * numerator.atan2(denominator)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic, roughly uniform directions.
    fn directions(count: usize) -> impl Iterator<Item = Vec3A> {
        (0..count).map(move |i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / count as f32;
            let phi = i as f32 * 2.399_963; // golden angle
            let s = (1.0 - z * z).sqrt();
            Vec3A::new(s * phi.cos(), z, s * phi.sin())
        })
    }

    #[test]
    fn counts_and_nesting() {
        let finest = GeodesicSphere::new(5);
        for level in 0..=5 {
            let sphere = GeodesicSphere::new(level);
            assert_eq!(sphere.vertices().len(), GeodesicSphere::vertex_count(level));
            assert_eq!(sphere.faces().len(), GeodesicSphere::face_count(level));
            let n = sphere.vertices().len();
            assert_eq!(
                &finest.vertices()[..n],
                sphere.vertices(),
                "level {level} is not a prefix of level 5"
            );
        }
        assert_eq!(
            (0..=5).map(GeodesicSphere::vertex_count).collect::<Vec<_>>(),
            vec![12, 42, 162, 642, 2562, 10242]
        );
    }

    #[test]
    fn queries_agree_with_brute_force_on_100k_directions() {
        for level in [0, 2, 4] {
            let sphere = GeodesicSphere::new(level);
            for d in directions(100_000) {
                let nearest = sphere.nearest_vertex(d);
                let brute = sphere.vertices().iter().map(|v| v.dot(d)).fold(f32::MIN, f32::max);
                assert!(
                    sphere.vertices()[nearest as usize].dot(d) >= brute - 1e-6,
                    "level {level}: nearest vertex wrong for {d}"
                );
                let triangle = sphere.containing_triangle(d);
                for e in 0..3 {
                    let f = triangle.vertices;
                    let (a, b) = (
                        sphere.vertices()[f[e] as usize],
                        sphere.vertices()[f[(e + 1) % 3] as usize],
                    );
                    assert!(
                        a.cross(b).dot(d) >= -1e-6,
                        "level {level}: face {} does not contain {d}",
                        triangle.face
                    );
                }
                let sum: f32 = triangle.weights.iter().sum();
                assert!((sum - 1.0).abs() < 1e-5 && triangle.weights.iter().all(|&w| w >= 0.0));
                let centre = sphere.nearest_face_centre(d);
                let brute = sphere.face_centres().iter().map(|c| c.dot(d)).fold(f32::MIN, f32::max);
                assert!(
                    sphere.face_centres()[centre as usize].dot(d) >= brute - 1e-6,
                    "level {level}: nearest face wrong"
                );
            }
        }
    }

    #[test]
    fn weights_reproduce_vertices_and_solid_angles_cover_the_sphere() {
        let sphere = GeodesicSphere::new(3);
        for (i, &v) in sphere.vertices().iter().enumerate() {
            let t = sphere.containing_triangle(v);
            let blended: Vec3A = (0..3)
                .map(|k| sphere.vertices()[t.vertices[k] as usize] * t.weights[k])
                .sum();
            assert!(blended.normalize().dot(v) > 1.0 - 1e-5, "vertex {i} not reproduced");
        }
        let total: f32 = sphere.vertex_solid_angles().iter().sum();
        assert!(
            (total - 4.0 * std::f32::consts::PI).abs() < 1e-3,
            "solid angles sum to {total}"
        );
    }
}
