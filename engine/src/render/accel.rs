//! Acceleration structures: one 4-wide BVH ([`WideBvh`], built by obvhs) per mesh, with
//! its triangles in [`TrianglePacket`]s in leaf order, built once and shared by every
//! instance of the mesh; and a top level over the instances, rebuilt every frame from
//! their world bounds so objects can move without rebuilding their mesh BVH.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use arrayvec::ArrayVec;
use bevy_ecs::prelude::*;
use glam::{Affine3A, Vec2, Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::builder::{build_bvh2, build_bvh2_from_tris};
use obvhs::triangle::Triangle;

use super::camera::PreparedCamera;
use super::merged_objects::MergedObjectsCache;
use super::scene::{BaseColorScale, FrameChange, Instance, MergedGroup, PreparedLight, RenderScene, TopLevel};
use super::triangle_packet::TrianglePacket;
use super::wide_bvh::{MAX_PACKET_RAYS, TraceRay, WideBvh};
use crate::geometry::Mesh;
use crate::scene::{
    BaseColorTexture, Camera, DirectionalLight, Emission, GlobalTransform, MainCamera, Material, MeshId, MeshRef,
    MeshStore, SunDisk, VertexColors,
};

/// A ray for BVH traversal along `origin + t * direction`, `t` in `[t_min, t_max]`.
#[inline(always)]
pub(crate) fn traversal_ray(origin: Vec3A, direction: Vec3A, t_min: f32, t_max: f32) -> TraceRay {
    TraceRay::new(origin, direction, t_min, t_max)
}

/// Triangles per leaf of a mesh BVH: one [`TrianglePacket`].
const TRIANGLES_PER_LEAF: u32 = 4;

/// A mesh's bottom-level BVH, with its triangles packed four to a leaf in the BVH's
/// leaf order, so a leaf is one SIMD test and needs no index indirection.
pub struct MeshBvh {
    bvh: WideBvh,
    packets: Vec<TrianglePacket>,
    /// Per triangle of the mesh, where it sits in `packets`: packet index times four
    /// plus its lane.
    slots: Vec<u32>,
    mesh: Arc<Mesh>,
    /// Local-space bounds of the mesh.
    pub bounds: Aabb,
    /// Whether the mesh is convex ([`crate::geometry::is_convex`]): a ray leaving one of
    /// its triangles toward the front cannot hit it again. Tested only by
    /// [`Self::with_convexity`], which the render scene's instances are built with;
    /// false for the bake's and the merged objects' BVHs, which never ask.
    pub convex: bool,
}

/// A hit in a mesh's local frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LocalHit {
    pub t: f32,
    /// Index of the triangle in its mesh.
    pub triangle: u32,
    /// Weights of the triangle's second and third vertex.
    pub barycentric: Vec2,
    /// The triangle's unnormalised geometric normal, `(b - a) x (c - a)` for its
    /// corners `a`, `b`, `c`: outward for counter-clockwise winding.
    pub geometric: Vec3A,
}

impl std::fmt::Debug for MeshBvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshBvh")
            .field("mesh", &self.mesh.name)
            .field("triangles", &self.mesh.triangles.len())
            .field("nodes", &self.bvh.node_count())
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
        let params = BvhBuildParams {
            max_prims_per_leaf: TRIANGLES_PER_LEAF,
            ..BvhBuildParams::medium_build()
        };
        let bvh2 = build_bvh2_from_tris(&source, params, &mut Duration::default());
        let mut packets = Vec::new();
        let bvh = WideBvh::from_bvh2(&bvh2, |primitives| {
            let first = packets.len() as u32;
            for chunk in primitives.chunks(TRIANGLES_PER_LEAF as usize) {
                let corners: Vec<(u32, [Vec3A; 3])> = chunk
                    .iter()
                    .map(|&i| {
                        let t = &source[i as usize];
                        (i, [t.v0, t.v1, t.v2])
                    })
                    .collect();
                packets.push(TrianglePacket::new(&corners));
            }
            (first, packets.len() as u32 - first)
        });
        let bounds = source.iter().fold(Aabb::empty(), |acc, t| acc.union(&t.aabb()));
        let mut slots = vec![0; source.len()];
        for (index, packet) in packets.iter().enumerate() {
            for (lane, triangle) in packet.triangles().into_iter().enumerate() {
                slots[triangle as usize] = (index * 4 + lane) as u32;
            }
        }
        Self {
            bvh,
            packets,
            slots,
            convex: false,
            mesh,
            bounds,
        }
    }

    /// The same BVH, knowing whether its mesh is convex.
    pub fn with_convexity(self) -> Self {
        Self {
            convex: crate::geometry::is_convex(&self.mesh),
            ..self
        }
    }

    /// Closest hit of a local-space ray within `[ray.t_min, ray.t_max]`.
    #[inline]
    pub(crate) fn intersect(&self, ray: TraceRay) -> Option<LocalHit> {
        let mut closest = None;
        let mut t_max = ray.t_max;
        self.bvh.closest_hit(&ray, &mut t_max, |first, count, t_max| {
            for packet in &self.packets[first as usize..(first + count) as usize] {
                if let Some(hit) = packet.intersect(&ray, *t_max) {
                    *t_max = hit.t;
                    closest = Some(hit);
                }
            }
        });
        closest
    }

    /// The hit of a local-space ray on triangle `triangle` of the mesh, if it hits it
    /// within `[ray.t_min, ray.t_max]`: the leaf test itself, so the same hit
    /// [`Self::intersect`] gives when that triangle is the nearest.
    #[inline]
    pub(crate) fn intersect_triangle(&self, ray: &TraceRay, triangle: u32) -> Option<LocalHit> {
        let slot = *self.slots.get(triangle as usize)? as usize;
        self.packets[slot / 4].intersect_lane(ray, slot % 4)
    }

    /// Closest hits of local-space rays traced as one packet (see
    /// [`WideBvh::closest_hit_packet`]): for each ray in `active` that hits closer than
    /// its entry of `t_max`, lowers that entry and calls `on_hit(ray, hit)`, each time a
    /// closer hit is found.
    #[inline]
    pub(crate) fn intersect_packet(
        &self,
        rays: &[TraceRay],
        active: u32,
        t_max: &mut [f32],
        mut on_hit: impl FnMut(usize, LocalHit),
    ) {
        self.bvh
            .closest_hit_packet(rays, active, t_max, |first, count, mask, t_max| {
                for packet in &self.packets[first as usize..(first + count) as usize] {
                    let mut rest = mask;
                    while rest != 0 {
                        let ray = rest.trailing_zeros() as usize;
                        rest &= rest - 1;
                        if let Some(hit) = packet.intersect(&rays[ray], t_max[ray]) {
                            t_max[ray] = hit.t;
                            on_hit(ray, hit);
                        }
                    }
                }
            });
    }

    /// [`Self::intersect_packet`] for rays that start inside this mesh, which must be
    /// convex: such a ray crosses the surface once, where it leaves, so its first hit
    /// is its closest and it stops there. The boxes it crosses are visited farthest
    /// first ([`WideBvh::any_hit_packet_farthest_first`]), so it seldom descends into
    /// the boxes around its origin, which a closest-hit traversal enters first.
    #[inline]
    pub(crate) fn exit_packet(
        &self,
        rays: &[TraceRay],
        active: u32,
        t_max: &mut [f32],
        mut on_hit: impl FnMut(usize, LocalHit),
    ) {
        debug_assert!(self.convex, "only a convex mesh has one exit per ray");
        self.bvh
            .any_hit_packet_farthest_first(rays, active, |first, count, mask| {
                let mut left = 0;
                for packet in &self.packets[first as usize..(first + count) as usize] {
                    let mut rest = mask & !left;
                    while rest != 0 {
                        let ray = rest.trailing_zeros() as usize;
                        rest &= rest - 1;
                        if let Some(hit) = packet.intersect(&rays[ray], t_max[ray]) {
                            t_max[ray] = hit.t;
                            on_hit(ray, hit);
                            left |= 1 << ray;
                        }
                    }
                }
                left
            });
    }

    /// The rays of `active` that hit anything within `[ray.t_min, ray.t_max]`, traced
    /// as one packet (see [`WideBvh::any_hit_packet`]).
    #[inline]
    pub(crate) fn occluded_packet(&self, rays: &[TraceRay], active: u32) -> u32 {
        self.bvh.any_hit_packet(rays, active, |first, count, mask| {
            let mut blocked = 0;
            for packet in &self.packets[first as usize..(first + count) as usize] {
                let mut rest = mask & !blocked;
                while rest != 0 {
                    let ray = rest.trailing_zeros();
                    rest &= rest - 1;
                    if packet.occludes(&rays[ray as usize]) {
                        blocked |= 1 << ray;
                    }
                }
            }
            blocked
        })
    }

    /// True when a local-space ray hits anything within `[ray.t_min, ray.t_max]`.
    #[inline]
    pub(crate) fn occluded(&self, ray: TraceRay) -> bool {
        self.bvh.any_hit(&ray, |first, count| {
            self.packets[first as usize..(first + count) as usize]
                .iter()
                .any(|packet| packet.occludes(&ray))
        })
    }

    /// Local geometric normal (unit, outward for counter-clockwise winding) and
    /// interpolated shading normal (unit) of a hit.
    #[inline]
    pub(crate) fn normals(&self, hit: &LocalHit) -> (Vec3A, Vec3A) {
        let (geometric, shading) = self.unnormalised_normals(hit);
        let geometric = geometric.normalize_or(Vec3A::Z);
        (geometric, shading.normalize_or(geometric))
    }

    /// [`Self::normals`] before they are made unit: the hit's geometric normal (which the
    /// triangle test found with it) and the barycentric blend of the vertex normals. A hit
    /// on a moved instance normalises them once, after they are turned into the world.
    #[inline]
    pub(crate) fn unnormalised_normals(&self, hit: &LocalHit) -> (Vec3A, Vec3A) {
        let [a, b, c] = self.mesh.triangles[hit.triangle as usize];
        let normals = &self.mesh.normals;
        let Vec2 { x: u, y: v } = hit.barycentric;
        let shading =
            Vec3A::from(normals[a as usize] * (1.0 - u - v) + normals[b as usize] * u + normals[c as usize] * v);
        (hit.geometric, shading)
    }

    /// The mesh the BVH was built for.
    pub(crate) fn mesh(&self) -> &Arc<Mesh> {
        &self.mesh
    }

    /// The distance to the closest hit of the mesh-frame ray `origin + t direction`,
    /// `t >= 0`: one ray alone, for ray benchmarks outside the renderer.
    pub fn closest_hit_distance(&self, origin: Vec3A, direction: Vec3A) -> Option<f32> {
        self.intersect(traversal_ray(origin, direction, 0.0, f32::INFINITY))
            .map(|hit| hit.t)
    }

    /// How many of the mesh-frame rays `rays` (`(origin, direction)`, at most
    /// [`MAX_PACKET_RAYS`]) hit the mesh, traced together as the bake traces a
    /// bounce of its photons: for ray benchmarks outside the renderer.
    pub fn packet_hit_count(&self, rays: &[(Vec3A, Vec3A)]) -> usize {
        let rays: ArrayVec<TraceRay, MAX_PACKET_RAYS> = rays
            .iter()
            .take(MAX_PACKET_RAYS)
            .map(|&(origin, direction)| traversal_ray(origin, direction, 0.0, f32::INFINITY))
            .collect();
        let mut t_max = [f32::INFINITY; MAX_PACKET_RAYS];
        let mut hit = [false; MAX_PACKET_RAYS];
        let every_ray = (1u32 << rays.len()) - 1;
        self.intersect_packet(&rays, every_ray, &mut t_max[..rays.len()], |ray, _| hit[ray] = true);
        hit.iter().filter(|&&hit| hit).count()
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
        let bvh = Arc::new(MeshBvh::build(mesh.clone()).with_convexity());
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
    mut merge_cache: ResMut<MergedObjectsCache>,
    mut scene: ResMut<RenderScene>,
    objects: Query<(
        Entity,
        &GlobalTransform,
        &MeshRef,
        &Material,
        Option<&BaseColorTexture>,
        Option<&VertexColors>,
        Option<&Emission>,
    )>,
    cameras: Query<(&GlobalTransform, &Camera), With<MainCamera>>,
    lights: Query<(&GlobalTransform, &DirectionalLight, Option<&SunDisk>)>,
) {
    let mut instances = Vec::new();
    let mut skipped = 0;
    let mut sorted: Vec<_> = objects.iter().collect();
    sorted.sort_by_key(|(entity, ..)| *entity);
    for (entity, global, mesh_ref, material, base_color, vertex_colors, emission) in sorted {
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
            frame_change: FrameChange::of(&world_from_local),
            world_from_local,
            world_bounds,
            material: *material,
            base_color_scale: BaseColorScale::of(base_color, vertex_colors, determinant),
            emission: emission.map_or(Vec3::ZERO, |e| e.0),
            blas: bvh,
        });
    }
    let world_bounds = instances
        .iter()
        .fold(Aabb::empty(), |acc, i| acc.union(&i.world_bounds));
    let (groups, group_of) = merge_cache.update(&instances);
    // Top-level entries: the instances not merged, then the merged groups.
    let entries: Vec<u32> = (0..instances.len() as u32)
        .filter(|&i| group_of[i as usize].is_none())
        .chain((0..groups.len() as u32).map(|g| g | TopLevel::MERGED))
        .collect();
    let tlas = (!entries.is_empty()).then(|| {
        let boxes: Vec<Aabb> = entries
            .iter()
            .map(|&e| match e & TopLevel::MERGED {
                0 => instances[e as usize].world_bounds,
                _ => groups[(e & !TopLevel::MERGED) as usize].bounds,
            })
            .collect();
        let params = BvhBuildParams {
            // One instance per leaf, so each is culled by its own box and visited in
            // order of distance.
            max_prims_per_leaf: 1,
            ..BvhBuildParams::fast_build()
        };
        let bvh2 = build_bvh2(&boxes, params, &mut Duration::default());
        let mut leaf_entries = Vec::new();
        let bvh = WideBvh::from_bvh2(&bvh2, |primitives| {
            let first = leaf_entries.len() as u32;
            leaf_entries.extend(primitives.iter().map(|&p| entries[p as usize]));
            (first, primitives.len() as u32)
        });
        TopLevel {
            bvh,
            entries: leaf_entries,
        }
    });
    let extent = if world_bounds.valid() {
        world_bounds.diagonal().max_element()
    } else {
        1.0
    };
    scene.merged = groups
        .into_iter()
        .map(|objects| {
            let part_instance = objects
                .parts
                .iter()
                .map(|entity| {
                    instances
                        .binary_search_by_key(entity, |i| i.entity)
                        .map_or(u32::MAX, |i| i as u32)
                })
                .collect();
            MergedGroup { objects, part_instance }
        })
        .collect();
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

    /// Rays that start just behind a point of a convex mesh's surface, inside it and
    /// often near an edge, and go further in, find in [`MeshBvh::exit_packet`] the
    /// hit a lone closest-hit traversal finds: the same distance, and the same
    /// triangle but where a ray leaves at an edge, which either face may report.
    #[test]
    fn a_ray_inside_a_convex_mesh_stops_where_it_leaves() {
        use crate::geometry::shapes;
        use crate::render::MAX_PACKET_RAYS;
        let meshes = [
            shapes::icosphere("ball", 1.0, 3),
            shapes::cuboid("box", Vec3::new(0.5, 1.0, 2.0)),
            shapes::triangular_prism("prism", 0.6, 1.5),
        ];
        for mesh in meshes {
            let bvh = MeshBvh::build(Arc::new(mesh.clone())).with_convexity();
            assert!(bvh.convex, "{} is convex", mesh.name);
            let mut rays = Vec::new();
            for (index, triangle) in mesh.triangles.iter().enumerate() {
                let [a, b, c] = triangle.map(|i| Vec3A::from(mesh.positions[i as usize]));
                let inward = -(b - a).cross(c - a).normalize();
                for k in 0..24u32 {
                    let f =
                        |m: u32| ((index as u32 * 131 + k * 17 + m).wrapping_mul(2654435761) % 10007) as f32 / 10007.0;
                    // Every fourth point lies within about 1e-3 of an edge, but far
                    // enough that the start, 1e-5 behind it, is inside (a start moved
                    // off a sharp edge can end up outside the other face).
                    let (u, v) = if k % 4 == 0 {
                        ((0.1 + f(1)) * 1e-3, f(2))
                    } else {
                        (f(1), f(2))
                    };
                    let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
                    let point = a + (b - a) * u + (c - a) * v;
                    let spread = (Vec3A::new(f(3), f(4), f(5)) * 2.0 - Vec3A::ONE).normalize_or(Vec3A::X);
                    let direction = (spread + inward * 1.01).normalize();
                    rays.push(traversal_ray(point + inward * 1e-5, direction, 0.0, f32::INFINITY));
                }
            }
            let (mut checked, mut other_face) = (0, 0);
            for packet in rays.chunks(MAX_PACKET_RAYS) {
                let mut t_max = [f32::INFINITY; MAX_PACKET_RAYS];
                let mut exits = [None; MAX_PACKET_RAYS];
                let all = (1u32 << packet.len()) - 1;
                bvh.exit_packet(packet, all, &mut t_max[..packet.len()], |ray, hit| {
                    exits[ray] = Some(hit)
                });
                for (ray, exit) in packet.iter().zip(exits) {
                    let closest = bvh
                        .intersect(*ray)
                        .unwrap_or_else(|| panic!("{}: {ray:?} does not leave", mesh.name));
                    let exit = exit.expect("the exit is found");
                    assert!(
                        (exit.t - closest.t).abs() <= 1e-5 * closest.t.max(1.0),
                        "{}: exit at {} against the closest hit at {}",
                        mesh.name,
                        exit.t,
                        closest.t
                    );
                    if exit.triangle != closest.triangle {
                        other_face += 1;
                    } else {
                        assert_eq!(
                            exit.t.to_bits(),
                            closest.t.to_bits(),
                            "{}: one triangle, one distance",
                            mesh.name
                        );
                    }
                    checked += 1;
                }
            }
            assert!(
                other_face * 20 < checked,
                "{}: {other_face} of {checked} rays left by another face",
                mesh.name
            );
        }
    }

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
        let ray = traversal_ray(target + Vec3A::Z, Vec3A::NEG_Z, 0.0, f32::INFINITY);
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
