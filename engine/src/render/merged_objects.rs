//! Instance flattening: objects that did not move since the last frame and whose
//! bounds overlap are merged into one world-space BVH, which takes their place in the
//! top-level BVH. glTF files split a mesh into one primitive per material (our
//! checkered floor is two interleaved instances with the same bounds), and without
//! flattening every ray through such a mesh traverses all its parts to the leaves.
//! Objects that merely touch (a ball on the floor) stay apart: merging them would give
//! the floor's flat boxes the ball's height and cost the shadow rays leaving the floor.
//!
//! A merged BVH is rebuilt only when the set of static objects or one of their
//! transforms changes. Meshes above [`MERGE_TRIANGLE_LIMIT`] triangles stay instanced,
//! so stopping or starting a large object never costs a large rebuild.

use std::collections::HashMap;
use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::{Affine3A, Vec2, Vec3};
use obvhs::aabb::Aabb;

use super::accel::MeshBvh;
use super::scene::Instance;
use crate::geometry::Mesh;

/// Largest mesh (in triangles) merged into the static BVH.
pub const MERGE_TRIANGLE_LIMIT: usize = 16_384;

/// Two boxes overlap enough to merge when their intersection has at least this share
/// of the smaller one's surface area.
const MERGE_OVERLAP: f32 = 0.5;

/// Overlapping static objects' triangles in world space in one BVH, and which object
/// each triangle came from.
#[derive(Debug)]
pub struct MergedObjects {
    pub(crate) bvh: MeshBvh,
    /// The merged objects, in entity order.
    pub(crate) parts: Vec<Entity>,
    /// For each triangle of the merged mesh, its index in `parts`.
    pub(crate) triangle_part: Vec<u32>,
    /// For each part, the index of its first triangle in the merged mesh, and whether
    /// its winding was flipped (which swaps a hit's second and third corners).
    part_triangles: Vec<(u32, bool)>,
    /// World bounds of all parts.
    pub(crate) bounds: Aabb,
}

/// One merged object, as the cache compares it from frame to frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PartKey {
    entity: Entity,
    /// The mesh's address (meshes live as long as the BVH cache that holds them).
    mesh: usize,
    transform: [u32; 12],
}

/// Remembers last frame's transforms and the merged BVH built from them.
#[derive(Resource, Default, Debug)]
pub struct MergedObjectsCache {
    previous: HashMap<Entity, [u32; 12]>,
    key: Vec<PartKey>,
    /// The merged groups and, per static candidate of `key`, its group.
    groups: Vec<Arc<MergedObjects>>,
    group_of: HashMap<Entity, u32>,
}

fn transform_bits(transform: &Affine3A) -> [u32; 12] {
    transform.to_cols_array().map(f32::to_bits)
}

impl MergedObjectsCache {
    /// This frame's merged groups for `instances` (sorted by entity), rebuilt only when
    /// the set of unmoved, small instances changed, and for each instance the group
    /// that holds it, if any.
    pub(crate) fn update(&mut self, instances: &[Instance]) -> (Vec<Arc<MergedObjects>>, Vec<Option<u32>>) {
        let mut key = Vec::new();
        let mut candidates = Vec::new();
        let mut current = HashMap::with_capacity(instances.len());
        for instance in instances {
            let bits = transform_bits(&instance.world_from_local);
            current.insert(instance.entity, bits);
            let unmoved = self.previous.get(&instance.entity) == Some(&bits);
            if unmoved && instance.blas.triangle_count() <= MERGE_TRIANGLE_LIMIT {
                key.push(PartKey {
                    entity: instance.entity,
                    mesh: Arc::as_ptr(instance.blas.mesh()) as usize,
                    transform: bits,
                });
                candidates.push(instance);
            }
        }
        self.previous = current;
        if key != self.key {
            self.group_of.clear();
            self.groups = overlapping_groups(&candidates)
                .into_iter()
                .enumerate()
                .map(|(group, members)| {
                    for member in &members {
                        self.group_of.insert(member.entity, group as u32);
                    }
                    Arc::new(merge(&members))
                })
                .collect();
            self.key = key;
        }
        let group_of = instances
            .iter()
            .map(|i| self.group_of.get(&i.entity).copied())
            .collect();
        (self.groups.clone(), group_of)
    }
}

impl MergedObjects {
    /// A hit on merged triangle `triangle` of part `part` with `barycentric` weights, as
    /// the triangle and weights of the part's own mesh.
    pub(crate) fn triangle_in_part(&self, part: u32, triangle: u32, barycentric: Vec2) -> (u32, Vec2) {
        let (first, flipped) = self.part_triangles[part as usize];
        let weights = if flipped {
            Vec2::new(barycentric.y, barycentric.x)
        } else {
            barycentric
        };
        (triangle - first, weights)
    }
}

/// Whether two boxes overlap by at least [`MERGE_OVERLAP`] of the smaller's area.
fn overlap_enough(a: &Aabb, b: &Aabb) -> bool {
    let inside = Aabb::new(a.min.max(b.min), a.max.min(b.max));
    inside.min.cmple(inside.max).all() && inside.half_area() >= MERGE_OVERLAP * a.half_area().min(b.half_area())
}

/// The groups of two or more candidates joined by enough overlap (transitively).
fn overlapping_groups<'a>(candidates: &[&'a Instance]) -> Vec<Vec<&'a Instance>> {
    let mut parent: Vec<usize> = (0..candidates.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for a in 0..candidates.len() {
        for b in a + 1..candidates.len() {
            if overlap_enough(&candidates[a].world_bounds, &candidates[b].world_bounds) {
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut groups: Vec<Vec<&Instance>> = Vec::new();
    let mut group_of_root = HashMap::new();
    for (i, candidate) in candidates.iter().enumerate() {
        let r = root(&mut parent, i);
        let group = *group_of_root.entry(r).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[group].push(*candidate);
    }
    groups.retain(|g| g.len() > 1);
    groups
}

/// One world-space mesh of `parts`, with normals by each part's normal matrix and
/// windings flipped for mirroring transforms (so geometric normals stay outward).
fn merge(parts: &[&Instance]) -> MergedObjects {
    let mut mesh = Mesh {
        name: "merged static objects".into(),
        ..Mesh::default()
    };
    let mut triangle_part = Vec::new();
    let mut part_triangles = Vec::new();
    for (part, instance) in parts.iter().enumerate() {
        let local = instance.blas.mesh();
        let base = mesh.positions.len() as u32;
        let mirrored = instance.world_from_local.matrix3.determinant() < 0.0;
        part_triangles.push((mesh.triangles.len() as u32, mirrored));
        mesh.positions.extend(
            local
                .positions
                .iter()
                .map(|&p| instance.world_from_local.transform_point3(p)),
        );
        mesh.normals.extend(
            local
                .normals
                .iter()
                .map(|&n| (instance.normal_to_world * n).normalize_or(Vec3::Y)),
        );
        mesh.triangles.extend(local.triangles.iter().map(|&[a, b, c]| {
            if mirrored {
                [base + a, base + c, base + b]
            } else {
                [base + a, base + b, base + c]
            }
        }));
        triangle_part.extend(std::iter::repeat_n(part as u32, local.triangles.len()));
    }
    MergedObjects {
        bvh: MeshBvh::build(Arc::new(mesh)),
        parts: parts.iter().map(|i| i.entity).collect(),
        triangle_part,
        part_triangles,
        bounds: parts.iter().fold(Aabb::empty(), |acc, i| acc.union(&i.world_bounds)),
    }
}
