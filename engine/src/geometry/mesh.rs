//! An indexed triangle mesh with per-vertex normals, and its clean-up: smooth normals,
//! degenerate-triangle removal, validation.

use glam::Vec3;

/// An indexed triangle mesh in its object's local frame (metres).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Human-readable name (from the file, or the generator).
    pub name: String,
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<Vec3>,
    /// Counter-clockwise triangles (seen from outside), as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

/// Why a mesh cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    /// A vertex position is NaN or infinite.
    #[error("vertex {vertex} has a non-finite position {position}")]
    NonFinitePosition {
        /// Index of the vertex.
        vertex: usize,
        /// The offending position.
        position: Vec3,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} uses vertex {index}, but there are only {vertex_count} vertices")]
    IndexOutOfRange {
        /// Index of the triangle.
        triangle: usize,
        /// The offending vertex index.
        index: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// The normals do not match the positions one to one.
    #[error("{normals} normals for {positions} positions")]
    NormalCountMismatch {
        /// Number of normals.
        normals: usize,
        /// Number of positions.
        positions: usize,
    },
    /// Nothing is left to render.
    #[error("the mesh has no triangles with non-zero area")]
    Empty,
}

impl Mesh {
    /// A mesh from positions and triangles, with area-weighted smooth normals.
    pub fn with_smooth_normals(name: impl Into<String>, positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Self {
        let mut mesh = Self {
            name: name.into(),
            positions,
            normals: Vec::new(),
            triangles,
        };
        mesh.compute_smooth_normals();
        mesh
    }

    /// Replaces the normals with area-weighted averages of the adjacent face normals.
    /// Vertices on no triangle get +Y.
    pub fn compute_smooth_normals(&mut self) {
        let mut normals = vec![Vec3::ZERO; self.positions.len()];
        for &[a, b, c] in &self.triangles {
            let (Some(&pa), Some(&pb), Some(&pc)) = (
                self.positions.get(a as usize),
                self.positions.get(b as usize),
                self.positions.get(c as usize),
            ) else {
                continue; // Out-of-range triangles are reported by `validate`.
            };
            // Unnormalised cross product: its length is twice the area, so this weights by area.
            let face = (pb - pa).cross(pc - pa);
            for i in [a, b, c] {
                normals[i as usize] += face;
            }
        }
        self.normals = normals.into_iter().map(|n| n.normalize_or(Vec3::Y)).collect();
    }

    /// Checks that positions are finite, indices in range and normals complete.
    pub fn validate(&self) -> Result<(), MeshError> {
        if let Some((vertex, &position)) = self.positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(MeshError::NonFinitePosition { vertex, position });
        }
        let vertex_count = self.positions.len();
        for (triangle, tri) in self.triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= vertex_count) {
                return Err(MeshError::IndexOutOfRange {
                    triangle,
                    index,
                    vertex_count,
                });
            }
        }
        if self.normals.len() != vertex_count {
            return Err(MeshError::NormalCountMismatch {
                normals: self.normals.len(),
                positions: vertex_count,
            });
        }
        if self.triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        Ok(())
    }

    /// Removes triangles with (near) zero area or repeated vertices and returns how
    /// many were removed. Call after [`Mesh::validate`] has checked the indices.
    pub fn remove_degenerate_triangles(&mut self) -> usize {
        let before = self.triangles.len();
        let positions = &self.positions;
        self.triangles.retain(|&[a, b, c]| {
            if a == b || b == c || a == c {
                return false;
            }
            let [pa, pb, pc] = [a, b, c].map(|i| positions[i as usize]);
            let doubled_area = (pb - pa).cross(pc - pa).length();
            let scale = (pb - pa).length_squared().max((pc - pa).length_squared());
            doubled_area > 1e-12 * scale && doubled_area > 0.0
        });
        before - self.triangles.len()
    }

    /// Axis-aligned bounds `(min, max)`, or `None` for a mesh without vertices.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degenerate_triangles_are_removed_and_counted() {
        let mut mesh = Mesh::with_smooth_normals(
            "t",
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::X * 2.0],
            vec![[0, 1, 2], [0, 1, 3], [1, 1, 2]],
        );
        assert_eq!(
            mesh.remove_degenerate_triangles(),
            2,
            "collinear and repeated-index triangles"
        );
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
    }

    #[test]
    fn validation_names_the_bad_element() {
        let mesh = Mesh::with_smooth_normals("t", vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 5]]);
        assert_eq!(
            mesh.validate(),
            Err(MeshError::IndexOutOfRange {
                triangle: 0,
                index: 5,
                vertex_count: 3
            })
        );
    }
}
