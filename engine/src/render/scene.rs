//! The flat, prepared scene the pixel and photon loops read: instances with their
//! matrices and materials, the top-level BVH, the camera and the lights. Built by
//! [`update_acceleration`](super::update_acceleration) once per frame, never touched by
//! ECS queries inside the hot loop.

use std::cell::RefCell;
use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::{Affine3A, Mat3A, Vec2, Vec3, Vec3A};
use obvhs::aabb::Aabb;

use super::accel::{LocalHit, MeshBvh, traversal_ray};
use super::camera::PreparedCamera;
use super::merged_objects::MergedObjects;
use super::visibility::TriangleRef;
use super::wide_bvh::{MAX_PACKET_RAYS, TraceRay, WideBvh};
use crate::scene::{BaseColorTexture, Material, VertexColors};

/// One placed object.
#[derive(Debug, Clone)]
pub struct Instance {
    /// The entity it came from.
    pub entity: Entity,
    /// Its mesh's BVH.
    pub blas: Arc<MeshBvh>,
    /// Object-to-world matrix.
    pub world_from_local: Affine3A,
    /// World-to-object matrix.
    pub local_from_world: Affine3A,
    /// Inverse transpose of the linear part, for normals.
    pub normal_to_world: Mat3A,
    /// World-space bounds.
    pub world_bounds: Aabb,
    /// Surface material.
    pub material: Material,
    /// What scales the material's base colour where it is hit, if anything does.
    pub base_color_scale: Option<BaseColorScale>,
    /// Radiance the surface gives off (W/m^2/sr), zero for most.
    pub emission: Vec3,
    /// How a ray gets from the world into its frame.
    pub frame_change: FrameChange,
}

/// A base-colour texture, vertex colours, or both: at least one is there.
#[derive(Debug, Clone)]
pub struct BaseColorScale {
    /// The texture, if the material has one.
    pub texture: Option<BaseColorTexture>,
    /// The vertex colours, if the mesh has them.
    pub vertex_colors: Option<VertexColors>,
    /// Lengths in the mesh's frame per world length, by the transform's mean scale
    /// (`|det|^(-1/3)`), for texture footprints.
    pub local_per_world: f32,
}

impl BaseColorScale {
    /// The two on an object whose world-from-local transform has determinant
    /// `determinant` (not zero), or `None` when neither is there.
    pub fn of(
        texture: Option<&BaseColorTexture>,
        vertex_colors: Option<&VertexColors>,
        determinant: f32,
    ) -> Option<Self> {
        (texture.is_some() || vertex_colors.is_some()).then(|| Self {
            texture: texture.cloned(),
            vertex_colors: vertex_colors.cloned(),
            local_per_world: determinant.abs().cbrt().recip(),
        })
    }

    /// The factor at a point of triangle `triangle` with corner weights `barycentric`,
    /// for a texture footprint `footprint` m wide in the mesh's frame.
    fn at(&self, triangle: u32, barycentric: Vec2, footprint: f32) -> Vec3 {
        let texel = self
            .texture
            .as_ref()
            .map_or(Vec3::ONE, |texture| texture.sample(triangle, barycentric, footprint));
        let vertex = self
            .vertex_colors
            .as_ref()
            .map_or(Vec3::ONE, |colors| colors.at(triangle, barycentric));
        texel * vertex
    }
}

/// How rays get from the world into an object's frame. Most placed objects are moved
/// without being turned or scaled, and a terrain or a floor often not at all: their
/// rays keep the world ray's direction, its inverse and its box planes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameChange {
    /// The object's frame is the world's (an identity transform).
    None,
    /// The object is only moved: a ray's origin moves by `local_from_world`'s
    /// translation, its direction stays.
    Offset,
    /// Any other transform: `local_from_world` turns every ray.
    Affine,
}

impl FrameChange {
    /// The change of an object placed by `world_from_local`.
    pub(crate) fn of(world_from_local: &Affine3A) -> Self {
        if world_from_local.matrix3 != Mat3A::IDENTITY {
            FrameChange::Affine
        } else if world_from_local.translation == Vec3A::ZERO {
            FrameChange::None
        } else {
            FrameChange::Offset
        }
    }
}

impl Instance {
    /// A ray `(origin, direction)` in the object's frame within `[0, t_max]`, from the
    /// same ray in the world ready for traversal, `world_ray`. The local direction is
    /// not renormalised, so `t` means the same in both frames.
    #[inline(always)]
    fn ray_in_frame(&self, world_ray: &TraceRay, (origin, direction): (Vec3A, Vec3A), t_max: f32) -> TraceRay {
        let mut ray = match self.frame_change {
            FrameChange::None => *world_ray,
            // The identity matrix times the origin is the origin: the same sum as below.
            FrameChange::Offset => world_ray.moved_to(origin + self.local_from_world.translation),
            FrameChange::Affine => traversal_ray(
                self.local_from_world.transform_point3a(origin),
                self.local_from_world.transform_vector3a(direction),
                0.0,
                t_max,
            ),
        };
        ray.t_max = t_max;
        ray
    }

    /// A packet's rays in the object's frame, within `[0, t_max]`, for the rays of
    /// `mask` (the others are not traced): the world rays `world` (made with the same
    /// `t_max`) themselves when the object's frame is the world's, else the rays
    /// `(origin, direction)` brought into it and written into `local`.
    #[inline(always)]
    fn rays_in_frame<'a>(
        &self,
        (rays, world): (&[(Vec3A, Vec3A)], &'a [TraceRay]),
        mask: u32,
        t_max: f32,
        local: &'a mut [TraceRay],
    ) -> &'a [TraceRay] {
        if self.frame_change == FrameChange::None {
            return world;
        }
        let mut rest = mask;
        while rest != 0 {
            let ray = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            local[ray] = self.ray_in_frame(&world[ray], rays[ray], t_max);
        }
        local
    }
}

/// A thread's packet of rays ready for traversal, in the world and in the frame of the
/// instance being visited, kept between packets: built in place, where a packet
/// returned by value (2.5 kB) was copied with `memcpy` for every packet and every
/// instance it visited (with the integrator's own copies, `memcpy` took 3.4% of a
/// sphere frame's perf samples).
struct PacketRays {
    world: [TraceRay; MAX_PACKET_RAYS],
    local: [TraceRay; MAX_PACKET_RAYS],
}

thread_local! {
    static PACKET_RAYS: RefCell<PacketRays> = RefCell::new({
        let unused = traversal_ray(Vec3A::ZERO, Vec3A::X, 0.0, 0.0);
        PacketRays {
            world: [unused; MAX_PACKET_RAYS],
            local: [unused; MAX_PACKET_RAYS],
        }
    });
}

/// Fills `world` with a packet's rays within `[0, t_max]`.
#[inline(always)]
fn world_rays(rays: &[(Vec3A, Vec3A)], t_max: f32, world: &mut [TraceRay]) {
    for (slot, &(origin, direction)) in world.iter_mut().zip(rays) {
        *slot = traversal_ray(origin, direction, 0.0, t_max);
    }
}

/// A directional light as the integrators see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreparedLight {
    /// Unit vector from the scene toward the light (`L` in the paper).
    pub direction_to_light: Vec3A,
    /// Irradiance (W/m^2, per channel) on a surface facing the light.
    pub irradiance: Vec3,
    /// Half-angle (radians) of the cone the light arrives from (0: a direction).
    pub angular_radius: f32,
}

/// The rays of a packet that start on the surface of a convex instance (its BVH's
/// [`MeshBvh::convex`]), as masks over the packet's rays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RaysOnConvex {
    /// The instance's index in [`RenderScene::instances`].
    pub instance: u32,
    /// The rays that start in front of the triangle they start on and go away from
    /// it: they cannot hit the instance.
    pub leaving: u32,
    /// The rays that start behind it and go further back, inside the instance: their
    /// one hit on it is where they leave.
    pub inside: u32,
}

/// A ray-surface intersection in world space.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    /// Ray parameter of the hit (world units when the ray direction is unit).
    pub t: f32,
    /// Hit position (m).
    pub position: Vec3A,
    /// Unit geometric normal, outward for counter-clockwise winding.
    pub geometric_normal: Vec3A,
    /// Unit interpolated shading normal, on the same side as `geometric_normal`.
    pub shading_normal: Vec3A,
    /// Index into [`RenderScene::instances`].
    pub instance: u32,
    /// The triangle hit, by its index in the instance's mesh.
    pub triangle: u32,
    /// Weights of that triangle's second and third corners at the hit.
    pub barycentric: Vec2,
}

/// The top-level BVH: a [`WideBvh`] whose leaves are ranges of `entries`, each an
/// index into [`RenderScene::instances`], or with [`TopLevel::MERGED`] set an index
/// into [`RenderScene::merged`].
#[derive(Debug)]
pub(crate) struct TopLevel {
    pub bvh: WideBvh,
    pub entries: Vec<u32>,
}

impl TopLevel {
    /// Marks an entry as a merged group.
    pub const MERGED: u32 = 1 << 31;

    /// The entries of a leaf.
    #[inline(always)]
    fn leaf(&self, first: u32, count: u32) -> &[u32] {
        &self.entries[first as usize..(first + count) as usize]
    }
}

/// Overlapping static objects flattened into one world-space BVH, and for each of its
/// parts the index of its instance in [`RenderScene::instances`].
#[derive(Debug)]
pub(crate) struct MergedGroup {
    pub objects: Arc<MergedObjects>,
    pub part_instance: Vec<u32>,
}

/// Everything the pixel loop needs for one frame.
#[derive(Resource, Default, Debug)]
pub struct RenderScene {
    /// Top-level BVH over `instances` (none when the scene is empty).
    pub(crate) tlas: Option<TopLevel>,
    /// Groups of overlapping objects that did not move, each flattened into one
    /// world-space BVH that stands in the top level for its members.
    pub(crate) merged: Vec<MergedGroup>,
    /// The objects, in entity order.
    pub instances: Vec<Instance>,
    /// Objects left out this frame (non-finite or singular transform, empty mesh).
    pub skipped_instances: usize,
    /// The camera, if the scene has a valid one.
    pub camera: Option<PreparedCamera>,
    /// Directional lights.
    pub lights: Vec<PreparedLight>,
    /// Offset (m) applied to secondary ray origins to avoid self-intersection.
    pub ray_epsilon: f32,
    /// Caustic emitters with this frame's light-sample selections (empty when
    /// caustics are off).
    pub caustics: Vec<crate::caustics::PreparedEmitter>,
    /// Which of `caustics` may light a given point.
    pub caustic_regions: crate::caustics::EmitterRegions,
}

impl RenderScene {
    /// Closest hit along `origin + t * direction`, for `t` in `[0, t_max]`.
    pub fn intersect(&self, origin: Vec3A, direction: Vec3A, t_max: f32) -> Option<SurfaceHit> {
        let tlas = self.tlas.as_ref()?;
        let world_ray = traversal_ray(origin, direction, 0.0, t_max);
        let mut best: Option<(u32, LocalHit)> = None;
        let mut closest = t_max;
        tlas.bvh.closest_hit(&world_ray, &mut closest, |first, count, closest| {
            for &entry in tlas.leaf(first, count) {
                let hit = if entry & TopLevel::MERGED != 0 {
                    // Merged objects are in world space: the world ray, cut at the closest hit.
                    let mut ray = world_ray;
                    ray.t_max = *closest;
                    self.merged[(entry & !TopLevel::MERGED) as usize]
                        .objects
                        .bvh
                        .intersect(ray)
                } else {
                    let instance = &self.instances[entry as usize];
                    instance
                        .blas
                        .intersect(instance.ray_in_frame(&world_ray, (origin, direction), *closest))
                };
                if let Some(hit) = hit {
                    *closest = hit.t;
                    best = Some((entry, hit));
                }
            }
        });
        let (entry, local) = best?;
        Some(self.surface_hit(origin, direction, entry, local))
    }

    /// Closest hits of up to [`MAX_PACKET_RAYS`] rays `(origin, direction)` traced
    /// together, as camera rays through a block of neighbouring pixels are: `hits[i]`
    /// is what [`Self::intersect`] gives ray `i` (with no `t_max`), but for which of two
    /// surfaces at exactly the same distance is reported.
    pub fn intersect_packet(&self, rays: &[(Vec3A, Vec3A)], hits: &mut [Option<SurfaceHit>]) {
        self.intersect_packet_from_convex(rays, &[], hits);
    }

    /// [`Self::intersect_packet`] for rays of which some start on the surface of a
    /// convex instance (`convex`, one entry per instance): those leaving it toward the
    /// front of the triangle they start on cannot hit it again and skip it; those going
    /// into it hit it once, where they leave, and stop at their first hit on it. Where
    /// a ray meets two faces at an edge at nearly the same distance, this may report
    /// the other face than [`Self::intersect_packet`] does.
    pub fn intersect_packet_from_convex(
        &self,
        rays: &[(Vec3A, Vec3A)],
        convex: &[RaysOnConvex],
        hits: &mut [Option<SurfaceHit>],
    ) {
        assert!(
            rays.len() <= MAX_PACKET_RAYS && hits.len() == rays.len(),
            "a packet holds at most {MAX_PACKET_RAYS} rays and one hit slot per ray"
        );
        hits.fill(None);
        let Some(tlas) = self.tlas.as_ref() else {
            return;
        };
        let mut closest = [f32::INFINITY; MAX_PACKET_RAYS];
        let mut best: [Option<(u32, LocalHit)>; MAX_PACKET_RAYS] = [None; MAX_PACKET_RAYS];
        let all = (1u32 << rays.len()) - 1;
        PACKET_RAYS.with_borrow_mut(|PacketRays { world, local }| {
            let world = &mut world[..rays.len()];
            world_rays(rays, f32::INFINITY, world);
            tlas.bvh
                .closest_hit_packet(world, all, &mut closest[..rays.len()], |first, count, mask, closest| {
                    for &entry in tlas.leaf(first, count) {
                        let mut on_hit = |ray: usize, hit: LocalHit| best[ray] = Some((entry, hit));
                        if entry & TopLevel::MERGED != 0 {
                            // Merged objects are in world space.
                            self.merged[(entry & !TopLevel::MERGED) as usize]
                                .objects
                                .bvh
                                .intersect_packet(world, mask, closest, on_hit);
                        } else {
                            let on_it = convex
                                .iter()
                                .find(|on_it| on_it.instance == entry)
                                .copied()
                                .unwrap_or_default();
                            let mask = mask & !on_it.leaving;
                            if mask == 0 {
                                continue;
                            }
                            let instance = &self.instances[entry as usize];
                            let local = &mut local[..rays.len()];
                            let local = instance.rays_in_frame((rays, world), mask, f32::INFINITY, local);
                            let inside = mask & on_it.inside;
                            if inside != 0 {
                                instance.blas.exit_packet(local, inside, closest, &mut on_hit);
                            }
                            if mask & !inside != 0 {
                                instance.blas.intersect_packet(local, mask & !inside, closest, on_hit);
                            }
                        }
                    }
                });
        });
        for ((hit, &(origin, direction)), best) in hits.iter_mut().zip(rays).zip(best) {
            *hit = best.map(|(entry, local)| self.surface_hit(origin, direction, entry, local));
        }
    }

    /// The hit of the ray `(origin, direction)` on one triangle, if it hits it: what
    /// [`Self::intersect_packet`] gives the ray when that triangle is its nearest.
    pub(crate) fn hit_on_triangle(&self, (origin, direction): (Vec3A, Vec3A), on: TriangleRef) -> Option<SurfaceHit> {
        let world_ray = traversal_ray(origin, direction, 0.0, f32::INFINITY);
        let local = if on.entry & TopLevel::MERGED != 0 {
            let group = self.merged.get((on.entry & !TopLevel::MERGED) as usize)?;
            group.objects.bvh.intersect_triangle(&world_ray, on.triangle)
        } else {
            let instance = self.instances.get(on.entry as usize)?;
            let local_ray = instance.ray_in_frame(&world_ray, (origin, direction), f32::INFINITY);
            instance.blas.intersect_triangle(&local_ray, on.triangle)
        }?;
        Some(self.surface_hit(origin, direction, on.entry, local))
    }

    /// The world-space hit of a ray at `local`, a hit on top-level entry `entry`.
    #[inline(always)]
    fn surface_hit(&self, origin: Vec3A, direction: Vec3A, entry: u32, local: LocalHit) -> SurfaceHit {
        let (index, geometric_normal, shading, (triangle, barycentric)) = if entry & TopLevel::MERGED != 0 {
            let group = &self.merged[(entry & !TopLevel::MERGED) as usize];
            let (geometric, shading) = group.objects.bvh.normals(&local);
            let part = group.objects.triangle_part[local.triangle as usize];
            let in_part = group.objects.triangle_in_part(part, local.triangle, local.barycentric);
            (group.part_instance[part as usize], geometric, shading, in_part)
        } else {
            let instance = &self.instances[entry as usize];
            let (geometric, shading) = instance.blas.unnormalised_normals(&local);
            let geometric_normal = (instance.normal_to_world * geometric).normalize_or(Vec3A::Y);
            let in_mesh = (local.triangle, local.barycentric);
            (entry, geometric_normal, instance.normal_to_world * shading, in_mesh)
        };
        let mut shading_normal = shading.normalize_or(geometric_normal);
        if shading_normal.dot(geometric_normal) <= 0.0 {
            shading_normal = geometric_normal;
        }
        SurfaceHit {
            t: local.t,
            position: origin + direction * local.t,
            geometric_normal,
            shading_normal,
            instance: index,
            triangle,
            barycentric,
        }
    }

    /// True when anything lies along `origin + t * direction` for `t` in `[0, t_max]`.
    pub fn occluded(&self, origin: Vec3A, direction: Vec3A, t_max: f32) -> bool {
        let Some(tlas) = self.tlas.as_ref() else {
            return false;
        };
        let world_ray = traversal_ray(origin, direction, 0.0, t_max);
        tlas.bvh.any_hit(&world_ray, |first, count| {
            tlas.leaf(first, count).iter().any(|&entry| {
                if entry & TopLevel::MERGED != 0 {
                    return self.merged[(entry & !TopLevel::MERGED) as usize]
                        .objects
                        .bvh
                        .occluded(world_ray);
                }
                let instance = &self.instances[entry as usize];
                instance
                    .blas
                    .occluded(instance.ray_in_frame(&world_ray, (origin, direction), t_max))
            })
        })
    }

    /// [`Self::occluded`] for up to [`MAX_PACKET_RAYS`] rays `(origin, direction)`
    /// traced together, each within `[0, t_max]`: bit `i` of the result is set when
    /// something lies along ray `i`.
    pub fn occluded_packet(&self, rays: &[(Vec3A, Vec3A)], t_max: f32) -> u32 {
        assert!(
            rays.len() <= MAX_PACKET_RAYS,
            "a packet holds at most {MAX_PACKET_RAYS} rays"
        );
        let Some(tlas) = self.tlas.as_ref() else {
            return 0;
        };
        let all = (1u32 << rays.len()) - 1;
        PACKET_RAYS.with_borrow_mut(|PacketRays { world, local }| {
            let world = &mut world[..rays.len()];
            world_rays(rays, t_max, world);
            tlas.bvh.any_hit_packet(world, all, |first, count, mask| {
                let mut blocked = 0;
                for &entry in tlas.leaf(first, count) {
                    let open = mask & !blocked;
                    if open == 0 {
                        break;
                    }
                    blocked |= if entry & TopLevel::MERGED != 0 {
                        self.merged[(entry & !TopLevel::MERGED) as usize]
                            .objects
                            .bvh
                            .occluded_packet(world, open)
                    } else {
                        let instance = &self.instances[entry as usize];
                        let local = &mut local[..rays.len()];
                        let local = instance.rays_in_frame((rays, world), open, t_max, local);
                        instance.blas.occluded_packet(local, open)
                    };
                }
                blocked
            })
        })
    }

    /// How many instances this frame stand in merged groups (static objects whose
    /// bounds overlap, flattened into one BVH; see `merged_objects.rs`).
    pub fn merged_instance_count(&self) -> usize {
        self.merged.iter().map(|group| group.part_instance.len()).sum()
    }

    /// The material of a hit: a base-colour texture and vertex colours scale a diffuse
    /// albedo and a metal's reflectance where they are hit. `footprint` is the width
    /// (m, in the world) of the surface the hit's pixel sees, which picks the
    /// texture's mip level; 0 reads the full-size image.
    #[inline]
    pub fn material(&self, hit: &SurfaceHit, footprint: f32) -> Material {
        let instance = &self.instances[hit.instance as usize];
        let Some(scale) = &instance.base_color_scale else {
            return instance.material;
        };
        let footprint = footprint * scale.local_per_world;
        let factor = || scale.at(hit.triangle, hit.barycentric, footprint);
        match instance.material {
            Material::Diffuse { albedo } => Material::Diffuse {
                albedo: albedo * factor(),
            },
            Material::Metal { reflectance } => Material::Metal {
                reflectance: reflectance * factor(),
            },
            dielectric @ Material::Dielectric { .. } => dielectric,
        }
    }
}
