//! The reference the baked caustics are judged against: a Jensen-style caustic photon
//! map (Jensen 1996). Photons leave each directional light over a disk covering every
//! specular object, follow the same optics as the bake through the whole scene (paths
//! light -> specular+ -> diffuse only), and are stored where they land on a diffuse
//! surface. Radiance comes from a fixed-radius density estimate over a hash grid.
//!
//! Photons are traced in parallel but stored in emission order, so the map, and every
//! image made with it, is the same for any thread count.

use std::collections::HashMap;

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb;
use rayon::prelude::*;

use super::RenderScene;
use crate::caustics::{concentric_disk, hash, unit_float};
use crate::optics::{beer_transmittance, orient_normals, reflect, scatter_dielectric};
use crate::scene::Material;

/// Photons per parallel work item.
const PHOTONS_PER_CHUNK: u64 = 4096;

/// How the photon map is built and read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotonMapSettings {
    /// Photons shot from each light.
    pub photons_per_light: u64,
    /// Radius (m) of the density estimate.
    pub radius: f32,
    /// Longest specular chain followed.
    pub max_bounces: u32,
}

/// A photon stored on a diffuse surface.
#[derive(Clone, Copy, Debug)]
struct StoredPhoton {
    position: Vec3A,
    /// Direction the photon was travelling.
    travel: Vec3A,
    /// Power (W per channel).
    power: Vec3,
}

/// Caustic photons on diffuse surfaces, indexed by a grid of `radius`-sized cells.
#[derive(Debug, Default)]
pub struct CausticPhotonMap {
    photons: Vec<StoredPhoton>,
    cells: HashMap<[i32; 3], Vec<u32>>,
    radius: f32,
}

fn cell_of(p: Vec3A, size: f32) -> [i32; 3] {
    (p / size).floor().as_ivec3().to_array()
}

impl CausticPhotonMap {
    /// Shoots and stores the caustic photons of every light of `scene`.
    pub fn build(scene: &RenderScene, settings: &PhotonMapSettings) -> Self {
        let radius = settings.radius.max(1e-6);
        let specular: Vec<&Aabb> = scene
            .instances
            .iter()
            .filter(|i| i.material.is_specular())
            .map(|i| &i.world_bounds)
            .collect();
        let mut map = Self {
            radius,
            ..Self::default()
        };
        if specular.is_empty() || settings.photons_per_light == 0 {
            return map;
        }
        let targets = specular.iter().fold(Aabb::empty(), |acc, b| acc.union(b));
        let all = scene
            .instances
            .iter()
            .fold(Aabb::empty(), |acc, i| acc.union(&i.world_bounds));
        let centre = targets.center();
        let target_radius = targets.diagonal().length() * 0.5;
        // Start outside the whole scene so occluders between the light and the objects count.
        let start_distance = all.diagonal().length() + target_radius;
        let per_axis = (settings.photons_per_light as f64).sqrt().ceil() as u32;
        let photons = u64::from(per_axis).pow(2);
        for (light_index, light) in scene.lights.iter().enumerate() {
            let axis = light.direction_to_light;
            let cos_max = light.angular_radius.cos();
            let power = light.irradiance * (std::f32::consts::PI * target_radius * target_radius / photons as f32);
            let chunks: Vec<Vec<StoredPhoton>> = (0..photons.div_ceil(PHOTONS_PER_CHUNK))
                .into_par_iter()
                .map(|chunk| {
                    let mut stored = Vec::new();
                    let first = chunk * PHOTONS_PER_CHUNK;
                    for photon in first..(first + PHOTONS_PER_CHUNK).min(photons) {
                        let (row, column) = (
                            (photon / u64::from(per_axis)) as u32,
                            (photon % u64::from(per_axis)) as u32,
                        );
                        let jitter = hash(light_index as u32, photon as u32, 0x9E37_79B9);
                        let u = (column as f32 + unit_float(jitter)) / per_axis as f32;
                        let v = (row as f32 + unit_float(hash(jitter, 3, 4))) / per_axis as f32;
                        let (x, y) = concentric_disk(u, v);
                        // A light with a size: each photon a direction uniform in its cone.
                        let to_light = if light.angular_radius > 0.0 {
                            let cos_theta = 1.0 - unit_float(hash(jitter, 5, 6)) * (1.0 - cos_max);
                            let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
                            let phi = std::f32::consts::TAU * unit_float(hash(jitter, 7, 8));
                            let (t, b) = axis.any_orthonormal_pair();
                            (axis * cos_theta + (t * phi.cos() + b * phi.sin()) * sin_theta).normalize()
                        } else {
                            axis
                        };
                        let (tangent, bitangent) = to_light.any_orthonormal_pair();
                        let origin = centre + to_light * start_distance + (tangent * x + bitangent * y) * target_radius;
                        let seed = (light_index as u32) << 24 ^ photon as u32;
                        if let Some(p) = trace_photon(scene, origin, -to_light, power, seed, settings.max_bounces) {
                            stored.push(p);
                        }
                    }
                    stored
                })
                .collect();
            map.photons.extend(chunks.into_iter().flatten());
        }
        for (index, photon) in map.photons.iter().enumerate() {
            map.cells
                .entry(cell_of(photon.position, radius))
                .or_default()
                .push(index as u32);
        }
        tracing::info!(
            "caustic photon map: {} of {} photons per light stored, radius {radius} m",
            map.photons.len(),
            photons
        );
        map
    }

    /// Number of stored photons.
    pub fn len(&self) -> usize {
        self.photons.len()
    }

    /// True when no photon was stored.
    pub fn is_empty(&self) -> bool {
        self.photons.is_empty()
    }

    /// Caustic irradiance (W/m^2) at `p` on a surface facing `normal`: the power of the
    /// photons within the radius that arrived on the normal's side, over `pi r^2`.
    pub fn irradiance(&self, p: Vec3A, normal: Vec3A) -> Vec3 {
        let [cx, cy, cz] = cell_of(p, self.radius);
        let r2 = self.radius * self.radius;
        let mut sum = Vec3::ZERO;
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(indices) = self.cells.get(&[cx + dx, cy + dy, cz + dz]) else {
                        continue;
                    };
                    for &i in indices {
                        let photon = &self.photons[i as usize];
                        if (photon.position - p).length_squared() <= r2 && photon.travel.dot(normal) < 0.0 {
                            sum += photon.power;
                        }
                    }
                }
            }
        }
        sum / (std::f32::consts::PI * r2)
    }
}

/// Follows one photon; returns it where it lands on a diffuse surface after at least
/// one specular event (a caustic photon), else `None`.
fn trace_photon(
    scene: &RenderScene,
    mut origin: Vec3A,
    mut direction: Vec3A,
    mut power: Vec3,
    seed: u32,
    max_bounces: u32,
) -> Option<StoredPhoton> {
    let eps = scene.ray_epsilon;
    for bounce in 0..=max_bounces {
        let hit = scene.intersect(origin, direction, f32::INFINITY)?;
        let (front, geometric, normal) = orient_normals(direction, hit.geometric_normal, hit.shading_normal);
        match scene.material(&hit, 0.0) {
            Material::Diffuse { .. } => {
                return (bounce > 0).then_some(StoredPhoton {
                    position: hit.position,
                    travel: direction,
                    power,
                });
            }
            Material::Metal { reflectance } => {
                direction = reflect(direction, normal);
                power *= reflectance;
                origin = hit.position + geometric * eps;
            }
            Material::Dielectric { ior, absorption } => {
                if !front {
                    power *= beer_transmittance(absorption, hit.t);
                }
                let eta = if front { 1.0 / ior } else { ior };
                let roulette = unit_float(hash(seed, bounce, 0x5bd1_e995));
                let (scattered, reflected) = scatter_dielectric(direction, normal, eta, roulette);
                direction = scattered;
                origin = if reflected {
                    hit.position + geometric * eps
                } else {
                    hit.position - geometric * eps
                };
            }
        }
    }
    None
}
