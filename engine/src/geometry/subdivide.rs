//! Loop subdivision (Loop 1987): each triangle becomes four and vertices move toward
//! the limit surface; boundary edges use the curve rules, so open meshes such as the
//! Stanford bunny (holes in its base) subdivide cleanly. Used to bring the bunny to the
//! paper's ~70k-triangle scale.

use std::collections::HashMap;

use glam::Vec3;

use super::Mesh;

/// One level of Loop subdivision; normals are recomputed smooth.
pub fn loop_subdivide(mesh: &Mesh) -> Mesh {
    let vertex_count = mesh.positions.len();
    // Each undirected edge: its new vertex index and the vertices opposite it.
    let mut edges: HashMap<(u32, u32), (u32, Vec<u32>)> = HashMap::new();
    let mut next_index = vertex_count as u32;
    let mut edge_vertex = |a: u32, b: u32, opposite: u32| {
        let entry = edges.entry((a.min(b), a.max(b))).or_insert_with(|| {
            next_index += 1;
            (next_index - 1, Vec::new())
        });
        entry.1.push(opposite);
        entry.0
    };
    let mut triangles = Vec::with_capacity(mesh.triangles.len() * 4);
    for &[a, b, c] in &mesh.triangles {
        let ab = edge_vertex(a, b, c);
        let bc = edge_vertex(b, c, a);
        let ca = edge_vertex(c, a, b);
        triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }

    let p = &mesh.positions;
    let mut positions = vec![Vec3::ZERO; next_index as usize];
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); vertex_count];
    let mut boundary_neighbours: Vec<Vec<u32>> = vec![Vec::new(); vertex_count];
    // Sorted so that float sums happen in the same order on every run.
    let mut edges: Vec<_> = edges.into_iter().collect();
    edges.sort_unstable_by_key(|(key, _)| *key);
    for &((a, b), (index, ref opposite)) in &edges {
        let (pa, pb) = (p[a as usize], p[b as usize]);
        positions[index as usize] = if let [c, d] = opposite[..] {
            (pa + pb) * 0.375 + (p[c as usize] + p[d as usize]) * 0.125
        } else {
            boundary_neighbours[a as usize].push(b);
            boundary_neighbours[b as usize].push(a);
            (pa + pb) * 0.5
        };
        neighbours[a as usize].push(b);
        neighbours[b as usize].push(a);
    }
    for v in 0..vertex_count {
        let boundary = &boundary_neighbours[v];
        positions[v] = if boundary.len() == 2 {
            p[v] * 0.75 + (p[boundary[0] as usize] + p[boundary[1] as usize]) * 0.125
        } else if !boundary.is_empty() || neighbours[v].is_empty() {
            p[v] // Non-manifold corner or isolated vertex: keep it where it is.
        } else {
            let n = neighbours[v].len() as f32;
            let beta = if neighbours[v].len() == 3 {
                3.0 / 16.0
            } else {
                3.0 / (8.0 * n)
            };
            let sum: Vec3 = neighbours[v].iter().map(|&u| p[u as usize]).sum();
            p[v] * (1.0 - n * beta) + sum * beta
        };
    }
    Mesh::with_smooth_normals(mesh.name.clone(), positions, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::icosphere;

    #[test]
    fn subdivision_quadruples_triangles_and_stays_closed() {
        let base = icosphere("s", 1.0, 1);
        let fine = loop_subdivide(&base);
        assert_eq!(fine.triangles.len(), base.triangles.len() * 4);
        // A closed mesh: V - E + F = 2 with E = 3F/2.
        let f = fine.triangles.len() as i64;
        assert_eq!(fine.positions.len() as i64 - 3 * f / 2 + f, 2, "Euler characteristic");
        // Loop shrinks a convex mesh slightly toward its inside, never outward.
        let max_radius = fine.positions.iter().map(|p| p.length()).fold(0.0, f32::max);
        assert!(max_radius <= 1.0 + 1e-5, "max radius {max_radius}");
    }
}
