//! Acceleration structures: one compressed wide BVH (obvhs CWBVH, Ylitie et al. 2017)
//! per mesh, built once and shared by every instance of the mesh, and a top level
//! over the instances, rebuilt every frame from their world bounds so objects can move
//! without rebuilding their mesh BVH.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use bevy_ecs::prelude::*;
use glam::{Affine3A, Vec2, Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::{build_cwbvh, build_cwbvh_from_tris};
use obvhs::ray::{Ray, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;

use super::camera::PreparedCamera;
use super::scene::{Instance, PreparedLight, RenderScene};
use crate::geometry::Mesh;
use crate::scene::{
    Camera, DirectionalLight, GlobalTransform, MainCamera, Material, MeshId, MeshRef, MeshStore, SunDisk,
};

/// A ray for obvhs traversal. obvhs orders a node's children by `direction < 0.0` but
/// inverts the direction with `signum`, and the two disagree for -0.0 (e.g. the
/// `(-0, -1, -0)` of a negated axis): such a ray misses everything. Adding +0.0 turns
/// every -0.0 into +0.0 and leaves all other values unchanged.
#[inline(always)]
pub(crate) fn traversal_ray(origin: Vec3A, direction: Vec3A, t_min: f32, t_max: f32) -> Ray {
    Ray::new(origin, direction + Vec3A::ZERO, t_min, t_max)
}

/// A mesh's bottom-level BVH, with its triangles reordered into the BVH's leaf order
/// so a hit needs no indirection through `primitive_indices`.
pub struct MeshBvh {
    bvh: CwBvh,
    triangles: Vec<RtTriangle>,
    /// Vertex indices of each reordered triangle, for normal interpolation.
    corners: Vec<[u32; 3]>,
    mesh: Arc<Mesh>,
    /// Local-space bounds of the mesh.
    pub bounds: Aabb,
}

/// A hit in a mesh's local frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LocalHit {
    pub t: f32,
    pub triangle: u32,
    pub barycentric: Vec2,
}

impl std::fmt::Debug for MeshBvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshBvh")
            .field("mesh", &self.mesh.name)
            .field("triangles", &self.triangles.len())
            .field("nodes", &self.bvh.nodes.len())
            .finish()
    }
}

impl MeshBvh {
    /// Builds the BVH of a validated, non-empty mesh.
    pub fn build(mesh: Arc<Mesh>) -> Self {
        let source: Vec<Triangle> = mesh
            .triangles
            .iter()
            .map(|&[a, b, c]| Triangle {
                v0: mesh.positions[a as usize].into(),
                v1: mesh.positions[b as usize].into(),
                v2: mesh.positions[c as usize].into(),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(&source, BvhBuildParams::medium_build(), &mut Duration::default());
        let triangles = bvh
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&source[i as usize]))
            .collect();
        let corners = bvh
            .primitive_indices
            .iter()
            .map(|&i| mesh.triangles[i as usize])
            .collect();
        let bounds = source.iter().fold(Aabb::empty(), |acc, t| acc.union(&t.aabb()));
        Self {
            bvh,
            triangles,
            corners,
            mesh,
            bounds,
        }
    }

    /// Closest hit of a local-space ray within `[ray.tmin, ray.tmax]`.
    #[inline]
    pub(crate) fn intersect(&self, ray: Ray) -> Option<LocalHit> {
        let mut hit = RayHit::none();
        if self
            .bvh
            .ray_traverse(ray, &mut hit, |ray, id| self.triangles[id].intersect(ray))
        {
            let triangle = hit.primitive_id;
            let ray_at_hit = Ray::new(ray.origin, ray.direction, ray.tmin, hit.t);
            let barycentric = self.triangles[triangle as usize].compute_barycentric(&ray_at_hit);
            Some(LocalHit {
                t: hit.t,
                triangle,
                barycentric,
            })
        } else {
            None
        }
    }

    /// True when a local-space ray hits anything within `[ray.tmin, ray.tmax]`.
    #[inline]
    pub(crate) fn occluded(&self, ray: Ray) -> bool {
        !self
            .bvh
            .ray_traverse_miss(ray, |ray, id| self.triangles[id].intersect(ray))
    }

    /// Local geometric normal (unit, outward for counter-clockwise winding) and
    /// interpolated shading normal of a hit.
    #[inline]
    pub(crate) fn normals(&self, hit: &LocalHit) -> (Vec3A, Vec3A) {
        let geometric = self.triangles[hit.triangle as usize].compute_normal();
        let [a, b, c] = self.corners[hit.triangle as usize];
        let normals = &self.mesh.normals;
        let Vec2 { x: u, y: v } = hit.barycentric;
        let shading =
            Vec3A::from(normals[a as usize] * (1.0 - u - v) + normals[b as usize] * u + normals[c as usize] * v);
        (geometric, shading.normalize_or(geometric))
    }

    /// Number of triangles in the mesh.
    pub fn triangle_count(&self) -> usize {
        self.mesh.triangles.len()
    }
}

/// The bottom-level BVHs built so far, by mesh id. A mesh's BVH is built the first
/// frame an entity uses it.
#[derive(Resource, Default, Debug)]
pub struct BlasCache {
    built: HashMap<MeshId, Arc<MeshBvh>>,
}

impl BlasCache {
    fn get_or_build(&mut self, id: MeshId, meshes: &MeshStore) -> Option<Arc<MeshBvh>> {
        if let Some(bvh) = self.built.get(&id) {
            return Some(bvh.clone());
        }
        let mesh = meshes.get(id)?;
        if mesh.triangles.is_empty() {
            return None;
        }
        let bvh = Arc::new(MeshBvh::build(mesh.clone()));
        self.built.insert(id, bvh.clone());
        Some(bvh)
    }
}

fn transformed_bounds(bounds: &Aabb, transform: &Affine3A) -> Aabb {
    let mut out = Aabb::empty();
    for i in 0..8 {
        let corner = Vec3A::new(
            if i & 1 == 0 { bounds.min.x } else { bounds.max.x },
            if i & 2 == 0 { bounds.min.y } else { bounds.max.y },
            if i & 4 == 0 { bounds.min.z } else { bounds.max.z },
        );
        out.extend(transform.transform_point3a(corner));
    }
    out
}

/// Gathers the frame's instances, camera and lights into the flat [`RenderScene`] the
/// pixel loop reads, and rebuilds the top-level BVH over the instances.
///
/// Instances with a non-finite or singular transform are left out and counted in
/// [`RenderScene::skipped_instances`], so one bad object cannot poison the frame.
pub fn update_acceleration(
    meshes: Res<MeshStore>,
    mut blas: ResMut<BlasCache>,
    mut scene: ResMut<RenderScene>,
    objects: Query<(Entity, &GlobalTransform, &MeshRef, &Material)>,
    cameras: Query<(&GlobalTransform, &Camera), With<MainCamera>>,
    lights: Query<(&GlobalTransform, &DirectionalLight, Option<&SunDisk>)>,
) {
    let mut instances = Vec::new();
    let mut skipped = 0;
    let mut sorted: Vec<_> = objects.iter().collect();
    sorted.sort_by_key(|(entity, ..)| *entity);
    for (entity, global, mesh_ref, material) in sorted {
        let world_from_local = global.0;
        let determinant = world_from_local.matrix3.determinant();
        if !world_from_local.is_finite() || determinant.abs() < 1e-12 {
            skipped += 1;
            continue;
        }
        let Some(bvh) = blas.get_or_build(mesh_ref.0, &meshes) else {
            skipped += 1;
            continue;
        };
        let world_bounds = transformed_bounds(&bvh.bounds, &world_from_local);
        instances.push(Instance {
            entity,
            local_from_world: world_from_local.inverse(),
            normal_to_world: world_from_local.matrix3.inverse().transpose(),
            world_from_local,
            world_bounds,
            material: *material,
            blas: bvh,
        });
    }
    let world_bounds = instances
        .iter()
        .fold(Aabb::empty(), |acc, i| acc.union(&i.world_bounds));
    let tlas = if instances.is_empty() {
        None
    } else {
        let boxes: Vec<Aabb> = instances.iter().map(|i| i.world_bounds).collect();
        Some(build_cwbvh(
            &boxes,
            BvhBuildParams::fast_build(),
            &mut Duration::default(),
        ))
    };
    let extent = if world_bounds.valid() {
        world_bounds.diagonal().max_element()
    } else {
        1.0
    };
    scene.tlas = tlas;
    scene.instances = instances;
    scene.skipped_instances = skipped;
    scene.ray_epsilon = 1e-4 * extent.max(1.0);
    scene.camera = cameras
        .iter()
        .next()
        .and_then(|(global, camera)| PreparedCamera::new(&global.0, camera));
    scene.lights = lights
        .iter()
        .filter_map(|(global, light, disk)| {
            let to_light = Vec3::from(global.0.matrix3.z_axis).normalize_or_zero();
            let radiance = light.color * light.irradiance;
            let angular_radius = disk
                .map(|d| d.angular_radius)
                .filter(|a| a.is_finite())
                .map_or(0.0, |a| a.clamp(0.0, 0.5));
            (to_light != Vec3::ZERO && radiance.is_finite()).then_some(PreparedLight {
                direction_to_light: to_light.into(),
                irradiance: radiance,
                angular_radius,
            })
        })
        .collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_zero_directions_still_hit() {
        let bvh = MeshBvh::build(Arc::new(crate::geometry::shapes::icosphere("s", 1.0, 2)));
        let down = -Vec3A::Y; // (-0, -1, -0)
        assert!(down.x.is_sign_negative(), "the test needs a negative zero");
        let hit = bvh.intersect(traversal_ray(Vec3A::new(0.1, 3.0, 0.2), down, 0.0, f32::INFINITY));
        assert!(
            hit.is_some_and(|h| (h.t - 2.0).abs() < 0.05),
            "a ray straight down must hit the sphere: {hit:?}"
        );
    }

    #[test]
    fn barycentrics_weight_the_second_and_third_vertex() {
        let mesh = Arc::new(Mesh::with_smooth_normals(
            "t",
            vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            vec![[0, 1, 2]],
        ));
        let bvh = MeshBvh::build(mesh);
        let target = Vec3A::new(0.2, 0.5, 0.0);
        let ray = Ray::new_inf(target + Vec3A::Z, Vec3A::NEG_Z);
        let hit = bvh.intersect(ray).expect("ray aimed at the triangle");
        // p = (1-u-v) v0 + u v1 + v v2 with v1 = X, v2 = Y.
        assert!(
            (hit.barycentric - Vec2::new(0.2, 0.5)).length() < 1e-5,
            "{:?}",
            hit.barycentric
        );
        let (geometric, _) = bvh.normals(&hit);
        assert!(
            (geometric - Vec3A::Z).length() < 1e-5,
            "CCW triangle should face +Z, got {geometric}"
        );
    }
}
