//! Whitted-style transport: Lambertian direct light from every directional light with
//! shadow rays; perfect mirror reflection for metals; Fresnel-weighted reflection and
//! refraction for dielectrics (Snell, total internal reflection, Beer absorption).
//!
//! This is the "ray tracer renders normally" part of Wyman, Hansen and Shirley 2004,
//! sec. 5: shadows of specular objects come from the shadow rays (every object is
//! opaque to them); the light those objects focus, the caustic, comes from the baked
//! caustic volumes looked up at diffuse hits.

use std::f32::consts::FRAC_1_PI;

use glam::{Vec3, Vec3A};

use super::Integrator;
use crate::optics::{beer_transmittance, fresnel_dielectric, orient_normals, reflect, refract};
use crate::render::{CausticPhotonMap, RenderScene, SurfaceHit};
use crate::scene::Material;

/// Branches whose weight falls below this are not traced: deterministic pruning of
/// the Fresnel tree, invisible at 8-bit output.
const MIN_PATH_WEIGHT: f32 = 1e-3;

/// Direct light plus specular reflection and refraction up to a depth limit, plus the
/// caustic at diffuse hits: from the baked volumes, or from a photon map (the
/// reference).
#[derive(Clone, Copy, Debug)]
pub struct WhittedIntegrator<'a> {
    /// Longest chain of specular bounces followed.
    pub max_depth: u32,
    /// Radiance of rays that leave the scene.
    pub background: Vec3,
    /// Where caustics come from: `None` for the baked volumes of the scene's emitters.
    pub photon_map: Option<&'a CausticPhotonMap>,
}

impl WhittedIntegrator<'_> {
    fn trace(&self, scene: &RenderScene, origin: Vec3A, direction: Vec3A, depth: u32, weight: f32) -> Vec3 {
        self.shade(
            scene,
            direction,
            scene.intersect(origin, direction, f32::INFINITY),
            depth,
            weight,
        )
    }

    /// The radiance along a ray arriving from `direction` at its first hit `hit`.
    fn shade(&self, scene: &RenderScene, direction: Vec3A, hit: Option<SurfaceHit>, depth: u32, weight: f32) -> Vec3 {
        let Some(hit) = hit else {
            return self.background;
        };
        let eps = scene.ray_epsilon;
        // Normals facing the side the ray arrives from.
        let (front, geometric, shading) = orient_normals(direction, hit.geometric_normal, hit.shading_normal);
        match scene.material(&hit) {
            Material::Diffuse { albedo } => {
                let caustic = match self.photon_map {
                    Some(map) => map.irradiance(hit.position, shading),
                    None => caustic_irradiance(scene, &hit, shading),
                };
                let irradiance = direct_irradiance(scene, &hit, geometric, shading) + caustic;
                albedo * FRAC_1_PI * irradiance
            }
            Material::Metal { reflectance } => {
                if depth >= self.max_depth || weight < MIN_PATH_WEIGHT {
                    return Vec3::ZERO;
                }
                let reflected = reflect(direction, shading);
                let reflected = if reflected.dot(geometric) > 0.0 {
                    reflected
                } else {
                    reflect(direction, geometric)
                };
                let weight = weight * reflectance.max_element();
                reflectance * self.trace(scene, hit.position + geometric * eps, reflected, depth + 1, weight)
            }
            Material::Dielectric { ior, absorption } => {
                if depth >= self.max_depth || weight < MIN_PATH_WEIGHT {
                    return Vec3::ZERO;
                }
                let eta = if front { 1.0 / ior } else { ior };
                let cos_i = (-direction).dot(shading).max(0.0);
                let fresnel = fresnel_dielectric(cos_i, eta);
                let mut radiance = Vec3::ZERO;
                if fresnel * weight >= MIN_PATH_WEIGHT {
                    let reflected = reflect(direction, shading);
                    radiance += fresnel
                        * self.trace(
                            scene,
                            hit.position + geometric * eps,
                            reflected,
                            depth + 1,
                            weight * fresnel,
                        );
                }
                let transmitted = 1.0 - fresnel;
                if transmitted * weight >= MIN_PATH_WEIGHT
                    && let Some(refracted) = refract(direction, shading, eta)
                {
                    let origin = hit.position - geometric * eps;
                    radiance += transmitted * self.trace(scene, origin, refracted, depth + 1, weight * transmitted);
                }
                // A ray arriving at the back of a surface travelled inside the medium.
                if front {
                    radiance
                } else {
                    radiance * beer_transmittance(absorption, hit.t)
                }
            }
        }
    }
}

/// Irradiance (W/m^2) from all directional lights at a diffuse hit, with shadow rays.
fn direct_irradiance(scene: &RenderScene, hit: &SurfaceHit, geometric: Vec3A, shading: Vec3A) -> Vec3 {
    let origin = hit.position + geometric * scene.ray_epsilon;
    scene
        .lights
        .iter()
        .filter_map(|light| {
            let to_light = light.direction_to_light;
            let cos = shading.dot(to_light);
            let lit_side = geometric.dot(to_light) > 0.0;
            (cos > 0.0 && lit_side && !scene.occluded(origin, to_light, f32::INFINITY)).then(|| light.irradiance * cos)
        })
        .sum()
}

/// Irradiance (W/m^2) the baked caustics of every emitter add at a diffuse hit, from
/// every light (paper sec. 5: the table lookup replaces tracing light through glass).
/// Only the emitters whose region may contain the hit are asked.
fn caustic_irradiance(scene: &RenderScene, hit: &SurfaceHit, shading: Vec3A) -> Vec3 {
    scene
        .caustic_regions
        .candidates(hit.position)
        .map(|index| &scene.caustics[index as usize])
        .flat_map(|emitter| {
            scene
                .lights
                .iter()
                .enumerate()
                .map(move |(index, light)| emitter.irradiance(index, hit.position, shading, light.irradiance))
        })
        .sum()
}

impl Integrator for WhittedIntegrator<'_> {
    fn radiance_from_hit(&self, scene: &RenderScene, direction: Vec3A, hit: Option<SurfaceHit>) -> Vec3 {
        self.shade(scene, direction, hit, 0, 1.0)
    }
}
