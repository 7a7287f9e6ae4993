//! Whitted-style transport: Lambertian direct light from every directional light with
//! shadow rays; perfect mirror reflection for metals; Fresnel-weighted reflection and
//! refraction for dielectrics (Snell, total internal reflection, Beer absorption);
//! plus what surfaces emit, and texture filtering by ray cones (each ray's width at a
//! hit picks the texture's mip level).
//!
//! This is the "ray tracer renders normally" part of Wyman, Hansen and Shirley 2004,
//! sec. 5: shadows of specular objects come from the shadow rays (every object is
//! opaque to them); the light those objects focus, the caustic, comes from the baked
//! caustic volumes looked up at diffuse hits.
//!
//! The Fresnel tree of a block of camera rays is followed breadth first, one
//! generation of rays at a time, and every generation's rays and shadow rays are
//! traced in packets: the rays of neighbouring pixels stay together through the same
//! glass, as the camera rays do. A ray that leaves a convex object toward the front
//! of the triangle it starts on cannot hit that object again, and skips it; a ray
//! that goes into one hits it once, where it leaves, and stops at that hit.

use std::f32::consts::FRAC_1_PI;

use arrayvec::ArrayVec;
use glam::{Vec3, Vec3A};

use super::Integrator;
use crate::optics::{beer_transmittance, fresnel_dielectric, orient_normals, reflect, refract};
use crate::render::{CausticPhotonMap, MAX_PACKET_RAYS, RaysOnConvex, RenderScene, SurfaceHit};
use crate::scene::Material;

/// Branches whose weight falls below this are not traced: deterministic pruning of
/// the Fresnel tree, invisible at 8-bit output.
const MIN_PATH_WEIGHT: f32 = 1e-3;

/// Direct light plus specular reflection and refraction up to a depth limit, plus the
/// caustic at diffuse hits: from the baked volumes, or from a photon map (the
/// reference).
#[derive(Clone, Copy)]
pub struct WhittedIntegrator<'a> {
    /// Longest chain of specular bounces followed.
    pub max_depth: u32,
    /// Radiance of rays that leave the scene.
    pub background: Vec3,
    /// Where caustics come from: `None` for the baked volumes of the scene's emitters.
    pub photon_map: Option<&'a CausticPhotonMap>,
    /// Angle (radians) between neighbouring camera rays: each ray carries a cone that
    /// widens by this much per metre travelled, whose width at a hit picks the
    /// texture's mip level (ray cones; specular bounces keep the width and the
    /// spread, ignoring the surface's curvature). 0 reads full-size textures.
    pub pixel_spread: f32,
    /// Shown every packet of rays after the camera rays' as it is traced (the glass and
    /// metal paths, for ray benchmarks: `game bench rays`); `None` to render.
    pub ray_recorder: Option<&'a SegmentRecorder<'a>>,
}

/// What [`WhittedIntegrator::ray_recorder`] is shown: a packet's `(origin, direction)`
/// and the convex instances its rays start on, as
/// [`RenderScene::intersect_packet_from_convex`] is given them.
pub type SegmentRecorder<'a> = dyn Fn(&[(Vec3A, Vec3A)], &[RaysOnConvex]) + Sync + 'a;

impl std::fmt::Debug for WhittedIntegrator<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WhittedIntegrator")
            .field("max_depth", &self.max_depth)
            .field("background", &self.background)
            .field("photon_map", &self.photon_map)
            .field("pixel_spread", &self.pixel_spread)
            .field("ray_recorder", &self.ray_recorder.map(|_| "set"))
            .finish()
    }
}

/// A ray of a wavefront: where it goes, the pixel it adds to, and the factor its
/// radiance is added with (the Fresnel, mirror and Beer factors of the specular
/// bounces before it).
#[derive(Clone, Copy, Debug)]
struct PathRay {
    origin: Vec3A,
    direction: Vec3A,
    /// Factor (per channel) of this ray's radiance in its pixel's.
    throughput: Vec3,
    /// The scalar the Fresnel tree is pruned by.
    weight: f32,
    /// Specular bounces before this ray.
    depth: u32,
    /// Index of the camera ray (in the packet) it descends from.
    pixel: u32,
    /// Width (m) of the ray's cone at its origin.
    cone_width: f32,
    /// The convex instance the ray starts on, if it does (see
    /// [`RenderScene::intersect_packet_from_convex`]).
    convex_start: Option<ConvexStart>,
}

/// How a ray starts on a convex instance.
#[derive(Clone, Copy, Debug)]
enum ConvexStart {
    /// Toward the front of its triangle: it cannot hit the instance again.
    Leaving(u32),
    /// Toward the back: its one hit on the instance is where it leaves.
    Inside(u32),
}

/// A diffuse hit waiting for its shadow rays.
#[derive(Clone, Copy, Debug)]
struct DiffuseHit {
    /// Where its shadow rays start (off the surface).
    origin: Vec3A,
    /// Normals facing the side the ray arrived from.
    geometric: Vec3A,
    shading: Vec3A,
    /// Factor of the irradiance in the pixel's radiance: `albedo / pi` times the
    /// path's throughput.
    factor: Vec3,
    pixel: u32,
}

/// A thread's wavefront buffers, kept between calls.
#[derive(Default)]
struct Wavefront {
    rays: Vec<PathRay>,
    reflected: Vec<PathRay>,
    refracted: Vec<PathRay>,
    diffuse: Vec<DiffuseHit>,
}

thread_local! {
    static WAVEFRONT: std::cell::RefCell<Wavefront> = std::cell::RefCell::default();
}

impl WhittedIntegrator<'_> {
    /// Follows the Fresnel tree of a packet of camera rays breadth first: every
    /// generation of rays is traced in packets of up to [`MAX_PACKET_RAYS`], the
    /// reflected rays of the generation before together and then the refracted ones,
    /// so rays that left neighbouring pixels through the same surface travel together.
    /// The camera rays' first hits are `first_hits` where the pixel loop found them.
    fn trace_wavefront(
        &self,
        scene: &RenderScene,
        (rays, mut first_hits): (&[(Vec3A, Vec3A)], Option<&[Option<SurfaceHit>]>),
        radiance: &mut [Vec3],
        wave: &mut Wavefront,
    ) {
        radiance.fill(Vec3::ZERO);
        wave.rays.clear();
        wave.rays
            .extend(rays.iter().enumerate().map(|(pixel, &(origin, direction))| PathRay {
                origin,
                direction,
                throughput: Vec3::ONE,
                weight: 1.0,
                depth: 0,
                pixel: pixel as u32,
                cone_width: 0.0,
                convex_start: None,
            }));
        let mut hits = [None; MAX_PACKET_RAYS];
        // Filled in place for each packet (collected into a new one, it was copied).
        let mut segments = ArrayVec::<(Vec3A, Vec3A), MAX_PACKET_RAYS>::new();
        // The convex instances a packet's rays start on, each with the masks of its
        // rays: mostly none, or the one glass they all came out of or went into.
        let mut convex = ArrayVec::<RaysOnConvex, MAX_PACKET_RAYS>::new();
        while !wave.rays.is_empty() {
            // This generation's rays; `shade` fills the next one's.
            let generation = std::mem::take(&mut wave.rays);
            for packet in generation.chunks(MAX_PACKET_RAYS) {
                segments.clear();
                segments.extend(packet.iter().map(|ray| (ray.origin, ray.direction)));
                convex.clear();
                for (index, start) in packet
                    .iter()
                    .enumerate()
                    .filter_map(|(i, ray)| Some((i, ray.convex_start?)))
                {
                    let (ConvexStart::Leaving(instance) | ConvexStart::Inside(instance)) = start;
                    let on_it = match convex.iter().position(|on_it| on_it.instance == instance) {
                        Some(at) => &mut convex[at],
                        None => {
                            convex.push(RaysOnConvex {
                                instance,
                                ..RaysOnConvex::default()
                            });
                            convex.last_mut().expect("just pushed")
                        }
                    };
                    match start {
                        ConvexStart::Leaving(_) => on_it.leaving |= 1 << index,
                        ConvexStart::Inside(_) => on_it.inside |= 1 << index,
                    }
                }
                let hits = &mut hits[..packet.len()];
                match first_hits.take() {
                    // The camera rays' hits, when the pixel loop found them (one packet:
                    // the camera rays are at most one).
                    Some(known) if known.len() == packet.len() => hits.copy_from_slice(known),
                    _ => {
                        if let Some(record) = self.ray_recorder
                            && packet.first().is_some_and(|ray| ray.depth > 0)
                        {
                            record(&segments, &convex);
                        }
                        scene.intersect_packet_from_convex(&segments, &convex, hits);
                    }
                }
                for (ray, hit) in packet.iter().zip(hits.iter()) {
                    radiance[ray.pixel as usize] += ray.throughput * self.shade(scene, ray, *hit, wave);
                }
            }
            add_direct_light(scene, &wave.diffuse, radiance);
            wave.diffuse.clear();
            // Keep the buffer (and its capacity) for the next generation.
            wave.rays = generation;
            wave.rays.clear();
            wave.rays.append(&mut wave.reflected);
            wave.rays.append(&mut wave.refracted);
        }
    }

    /// The radiance a ray finds at its first hit `hit` without following it further:
    /// the background, or what the surface emits plus the caustic a diffuse surface
    /// reflects. The hit's direct light waits in `wave.diffuse` for its shadow rays;
    /// the specular rays it spawns go to `wave.reflected` and `wave.refracted`.
    fn shade(&self, scene: &RenderScene, ray: &PathRay, hit: Option<SurfaceHit>, wave: &mut Wavefront) -> Vec3 {
        let Some(hit) = hit else {
            return self.background;
        };
        scene.instances[hit.instance as usize].emission + self.scatter(scene, ray, hit, wave)
    }

    /// [`Self::shade`] at a hit, without the emission: the caustic of a diffuse
    /// surface (zero for the others), and the rays and shadow rays the hit spawns.
    fn scatter(&self, scene: &RenderScene, ray: &PathRay, hit: SurfaceHit, wave: &mut Wavefront) -> Vec3 {
        let eps = scene.ray_epsilon;
        let direction = ray.direction;
        // Normals facing the side the ray arrives from.
        let (front, geometric, shading) = orient_normals(direction, hit.geometric_normal, hit.shading_normal);
        let cone_width = ray.cone_width + self.pixel_spread * hit.t;
        // A ray out of a convex object's front (its geometric normal faces out) cannot
        // come back to it; a ray into it leaves it at its next hit on it.
        let convex = scene.instances[hit.instance as usize].blas.convex;
        let spawn = |origin: Vec3A, direction: Vec3A, factor: Vec3, weight: f32| PathRay {
            origin,
            direction,
            throughput: ray.throughput * factor,
            weight,
            depth: ray.depth + 1,
            pixel: ray.pixel,
            cone_width,
            convex_start: convex_start(convex, &hit, origin, direction),
        };
        // The cone's footprint stretches as the surface turns away from the ray.
        let footprint = cone_width / (-direction).dot(geometric).max(1e-3);
        match scene.material(&hit, footprint) {
            Material::Diffuse { albedo } => {
                let caustic = match self.photon_map {
                    Some(map) => map.irradiance(hit.position, shading),
                    None => caustic_irradiance(scene, &hit, shading),
                };
                let reflected = albedo * FRAC_1_PI;
                wave.diffuse.push(DiffuseHit {
                    origin: hit.position + geometric * eps,
                    geometric,
                    shading,
                    factor: ray.throughput * reflected,
                    pixel: ray.pixel,
                });
                reflected * caustic
            }
            Material::Metal { reflectance } => {
                if ray.depth < self.max_depth && ray.weight >= MIN_PATH_WEIGHT {
                    let mirrored = reflect(direction, shading);
                    let mirrored = if mirrored.dot(geometric) > 0.0 {
                        mirrored
                    } else {
                        reflect(direction, geometric)
                    };
                    let weight = ray.weight * reflectance.max_element();
                    wave.reflected
                        .push(spawn(hit.position + geometric * eps, mirrored, reflectance, weight));
                }
                Vec3::ZERO
            }
            Material::Dielectric { ior, absorption } => {
                if ray.depth >= self.max_depth || ray.weight < MIN_PATH_WEIGHT {
                    return Vec3::ZERO;
                }
                let eta = if front { 1.0 / ior } else { ior };
                let cos_i = (-direction).dot(shading).max(0.0);
                let fresnel = fresnel_dielectric(cos_i, eta);
                // A ray arriving at the back of a surface travelled inside the medium.
                let medium = if front {
                    Vec3::ONE
                } else {
                    beer_transmittance(absorption, hit.t)
                };
                if fresnel * ray.weight >= MIN_PATH_WEIGHT {
                    let mirrored = reflect(direction, shading);
                    let origin = hit.position + geometric * eps;
                    wave.reflected
                        .push(spawn(origin, mirrored, medium * fresnel, ray.weight * fresnel));
                }
                let transmitted = 1.0 - fresnel;
                if transmitted * ray.weight >= MIN_PATH_WEIGHT
                    && let Some(bent) = refract(direction, shading, eta)
                {
                    let origin = hit.position - geometric * eps;
                    wave.refracted
                        .push(spawn(origin, bent, medium * transmitted, ray.weight * transmitted));
                }
                Vec3::ZERO
            }
        }
    }
}

/// How a ray spawned at `hit` from `origin` (the hit point moved off the surface)
/// along `direction` starts on the hit's instance, when it is `convex`: leaving it
/// when it starts in front of the triangle (on the side the outward geometric normal
/// faces) and goes away from it, inside it when it starts behind and goes further
/// back. A ray that starts on one side and crosses to the other, as a shading normal
/// can send it, crosses the triangle at once and is traced as any other.
fn convex_start(convex: bool, hit: &SurfaceHit, origin: Vec3A, direction: Vec3A) -> Option<ConvexStart> {
    if !convex {
        return None;
    }
    let outward = hit.geometric_normal;
    let (starts, goes) = ((origin - hit.position).dot(outward), direction.dot(outward));
    if starts > 0.0 && goes > 0.0 {
        Some(ConvexStart::Leaving(hit.instance))
    } else if starts < 0.0 && goes < 0.0 {
        Some(ConvexStart::Inside(hit.instance))
    } else {
        None
    }
}

/// Adds the direct light of every directional light to the pixels of `hits`: the
/// Lambertian irradiance where the light reaches the surface, with shadow rays traced
/// in packets of up to [`MAX_PACKET_RAYS`] hits.
fn add_direct_light(scene: &RenderScene, hits: &[DiffuseHit], radiance: &mut [Vec3]) {
    for light in &scene.lights {
        let to_light = light.direction_to_light;
        let facing = hits.iter().filter_map(|hit| {
            let cos = hit.shading.dot(to_light);
            let lit_side = hit.geometric.dot(to_light) > 0.0;
            (cos > 0.0 && lit_side).then_some((hit, cos))
        });
        let mut packet = ArrayVec::<(&DiffuseHit, f32), MAX_PACKET_RAYS>::new();
        let mut flush = |packet: &mut ArrayVec<(&DiffuseHit, f32), MAX_PACKET_RAYS>| {
            let rays: ArrayVec<(Vec3A, Vec3A), MAX_PACKET_RAYS> =
                packet.iter().map(|(hit, _)| (hit.origin, to_light)).collect();
            let blocked = scene.occluded_packet(&rays, f32::INFINITY);
            for (index, (hit, cos)) in packet.drain(..).enumerate() {
                if blocked & (1 << index) == 0 {
                    radiance[hit.pixel as usize] += hit.factor * (light.irradiance * cos);
                }
            }
        };
        for entry in facing {
            packet.push(entry);
            if packet.is_full() {
                flush(&mut packet);
            }
        }
        if !packet.is_empty() {
            flush(&mut packet);
        }
    }
}

/// Irradiance (W/m^2) the baked caustics of every emitter add at a diffuse hit, from
/// every light (paper sec. 5: the table lookup replaces tracing light through glass).
/// Only the emitters whose region may contain the hit are asked.
fn caustic_irradiance(scene: &RenderScene, hit: &SurfaceHit, shading: Vec3A) -> Vec3 {
    let mut irradiance = Vec3::ZERO;
    for &index in scene.caustic_regions.candidates(hit.position) {
        let emitter = &scene.caustics[index as usize];
        for (light_index, light) in scene.lights.iter().enumerate() {
            irradiance += emitter.irradiance(light_index, hit.position, shading, light.irradiance);
        }
    }
    irradiance
}

impl Integrator for WhittedIntegrator<'_> {
    fn radiance_packet(&self, scene: &RenderScene, rays: &[(Vec3A, Vec3A)], radiance: &mut [Vec3]) {
        WAVEFRONT.with_borrow_mut(|wave| self.trace_wavefront(scene, (rays, None), radiance, wave));
    }

    fn radiance_packet_from_hits(
        &self,
        scene: &RenderScene,
        rays: &[(Vec3A, Vec3A)],
        hits: &[Option<SurfaceHit>],
        radiance: &mut [Vec3],
    ) {
        WAVEFRONT.with_borrow_mut(|wave| self.trace_wavefront(scene, (rays, Some(hits)), radiance, wave));
    }
}
