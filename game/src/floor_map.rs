//! The caustic on the receiver under the object, point by point against the photon
//! map, for `game quality`: the issue's goal ("relative error on the caustic region
//! for a glass ball on a floor") measured where the light lands, whatever a camera sees
//! of it. With the light from above, a ball on the floor hides its own focal disc from
//! the scene's camera, and the view's caustic region is then mostly the faint light the
//! ball scatters across the floor.
//!
//! The points are a square grid around the object, each the first diffuse surface
//! straight down from above (through glass and metal), with that surface's normal.

use std::path::Path;

use anyhow::{Context, Result};
use engine::caustics::BakedEmitter;
use engine::import::SceneDescription;
use engine::prelude::*;
use engine::render::{CausticPhotonMap, PhotonMapSettings};
use engine::scene::Material;
use glam::{Vec3, Vec3A};

use crate::cli::QualityArgs;
use crate::quality::measured_scene;

/// Points per side of the map.
pub const STEPS: usize = 400;
/// Reference values below this share of the lights' irradiance lie outside the caustic
/// region: light that adds less than 5% to a surface facing the sun. (A share of the
/// peak, as in the system tests, keeps only a few points around a sharp focus.)
const REGION_SHARE: f32 = 0.05;
/// Specular surfaces a downward ray may pass before it gives up.
const MAX_PASSES: usize = 16;

/// The receiver points and the photon map's caustic irradiance there.
pub struct FloorMap {
    /// World position and unit normal (facing up) of each point.
    points: Vec<(Vec3A, Vec3A)>,
    /// Where each point lies in the `STEPS x STEPS` grid (row-major).
    cells: Vec<usize>,
    /// Reference irradiance (W/m^2, channel mean) at each point.
    reference: Vec<f32>,
    /// Points where the reference exceeds [`REGION_SHARE`] of the lights' irradiance.
    region: Vec<usize>,
}

/// A representation's score on the map.
#[derive(Clone, Copy, Debug)]
pub struct FloorScore {
    /// `sum |E - E_ref| / sum E_ref` over the region.
    pub error: f64,
    /// `sum E / sum E_ref` over the whole map.
    pub energy: f64,
}

impl FloorMap {
    /// Places the points under `emitters`' first object (a square as wide as its
    /// volume) and evaluates the photon-map reference there, with the view's lights.
    pub fn reference(args: &QualityArgs, description: &SceneDescription, emitters: &[BakedEmitter]) -> Result<Self> {
        let first = emitters.first().context("the scene has no glass or metal object")?;
        let object = description.objects[first.objects[0]].world;
        let centre = object.transform_point3a(first.volume.centre());
        let scale = [object.matrix3.x_axis, object.matrix3.y_axis, object.matrix3.z_axis]
            .map(|axis| axis.length())
            .into_iter()
            .fold(0.0, f32::max);
        let half = first.volume.layout().radius() * scale;
        let runtime = measured_scene(args, description, &[], 16)?;
        let scene = runtime.world.resource::<RenderScene>();
        let (cells, points): (Vec<usize>, Vec<_>) = receiver_points(scene, centre, half).into_iter().unzip();
        anyhow::ensure!(!points.is_empty(), "no diffuse surface under the object");
        let map = CausticPhotonMap::build(
            scene,
            &PhotonMapSettings {
                photons_per_light: args.view.photons,
                radius: args.view.photon_radius,
                max_bounces: 8,
            },
        );
        let reference: Vec<f32> = points
            .iter()
            .map(|&(p, n)| map.irradiance(p, n).element_sum() / 3.0)
            .collect();
        let sunlight: f32 = scene.lights.iter().map(|l| l.irradiance.element_sum() / 3.0).sum();
        let region = (0..reference.len())
            .filter(|&i| reference[i] > REGION_SHARE * sunlight)
            .collect();
        Ok(Self {
            points,
            cells,
            reference,
            region,
        })
    }

    /// Scores the caustic of `emitters` (blend interpolation) on the map; also returns
    /// its irradiance at each point.
    pub fn score(
        &self,
        args: &QualityArgs,
        description: &SceneDescription,
        emitters: &[BakedEmitter],
    ) -> Result<(FloorScore, Vec<f32>)> {
        let runtime = measured_scene(args, description, emitters, 16)?;
        let scene = runtime.world.resource::<RenderScene>();
        let baked: Vec<f32> = self
            .points
            .iter()
            .map(|&(p, n)| {
                let mut sum = Vec3::ZERO;
                for emitter in &scene.caustics {
                    for (index, light) in scene.lights.iter().enumerate() {
                        sum += emitter.irradiance(index, p, n, light.irradiance);
                    }
                }
                sum.element_sum() / 3.0
            })
            .collect();
        let sum = |values: &mut dyn Iterator<Item = f32>| values.map(f64::from).sum::<f64>().max(f64::MIN_POSITIVE);
        let score = FloorScore {
            error: sum(&mut self.region.iter().map(|&i| (baked[i] - self.reference[i]).abs()))
                / sum(&mut self.region.iter().map(|&i| self.reference[i])),
            energy: sum(&mut baked.iter().copied()) / sum(&mut self.reference.iter().copied()),
        };
        Ok((score, baked))
    }

    /// Writes the reference, `baked` and their difference side by side as a PNG,
    /// cropped to the caustic region: the square root of the irradiance over the
    /// region's 99th percentile (a focus saturates), the difference as a heat map at
    /// twice that scale.
    pub fn write_image(&self, path: &Path, baked: &[f32]) -> Result<()> {
        let mut levels: Vec<f32> = self.region.iter().map(|&i| self.reference[i]).collect();
        levels.sort_by(f32::total_cmp);
        let peak = levels
            .get(levels.len() * 99 / 100)
            .copied()
            .unwrap_or(0.0)
            .max(f32::MIN_POSITIVE);
        let (mut lo, mut hi) = ([STEPS; 2], [0; 2]);
        for &i in &self.region {
            let at = [self.cells[i] / STEPS, self.cells[i] % STEPS];
            for axis in 0..2 {
                lo[axis] = lo[axis].min(at[axis]);
                hi[axis] = hi[axis].max(at[axis]);
            }
        }
        anyhow::ensure!(lo[0] <= hi[0], "the reference has no caustic on the floor");
        // A square crop around that box with a 15% margin, inside the map.
        let middle = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2];
        let side = ((hi[0] - lo[0]).max(hi[1] - lo[1]) * 23 / 20 + 2).min(STEPS);
        let start = middle.map(|m| m.saturating_sub(side / 2).min(STEPS - side));
        let zoom = (240 / side).max(1);
        let panel = (side * zoom) as u32;
        const GAP: u32 = 4;
        let width = 3 * panel + 4 * GAP;
        let height = panel + 2 * GAP;
        let mut canvas = vec![24u8; (width * height * 3) as usize];
        let mut grid = vec![None; STEPS * STEPS];
        for (i, &cell) in self.cells.iter().enumerate() {
            grid[cell] = Some(i);
        }
        for y in 0..panel {
            for x in 0..panel {
                let (i, j) = (start[0] + (x as usize) / zoom, start[1] + (y as usize) / zoom);
                let Some(point) = grid[i * STEPS + j] else { continue };
                let shade = |v: f32| {
                    let level = ((v / peak).max(0.0).sqrt() * 255.0 + 0.5).min(255.0) as u8;
                    [level; 3]
                };
                let difference = 2.0 * (baked[point] - self.reference[point]).abs() / peak;
                let colours = [
                    shade(self.reference[point]),
                    shade(baked[point]),
                    crate::strip::heat_colour(difference.sqrt()),
                ];
                for (column, colour) in colours.into_iter().enumerate() {
                    let px = GAP + column as u32 * (panel + GAP) + x;
                    let at = (((GAP + y) * width + px) * 3) as usize;
                    canvas[at..at + 3].copy_from_slice(&colour);
                }
            }
        }
        crate::strip::write_rgb8(path, width, height, &canvas)
    }

    /// Points in the caustic region.
    pub fn region_len(&self) -> usize {
        self.region.len()
    }

    /// Side of the map's square (m).
    pub fn side(&self) -> f32 {
        let (lo, hi) = self
            .points
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (p, _)| {
                (lo.min(p.x), hi.max(p.x))
            });
        (hi - lo) * STEPS as f32 / (STEPS as f32 - 1.0)
    }
}

/// A `STEPS x STEPS` grid over the square of half side `half` around `centre` (x, z),
/// each point the first diffuse surface straight down, with its upward normal.
fn receiver_points(scene: &RenderScene, centre: Vec3A, half: f32) -> Vec<(usize, (Vec3A, Vec3A))> {
    let spacing = 2.0 * half / STEPS as f32;
    let top = centre.y + 1e3 * half.max(1.0);
    (0..STEPS * STEPS)
        .filter_map(|k| {
            let (i, j) = (k / STEPS, k % STEPS);
            let x = centre.x - half + (i as f32 + 0.5) * spacing;
            let z = centre.z - half + (j as f32 + 0.5) * spacing;
            let mut origin = Vec3A::new(x, top, z);
            for _ in 0..MAX_PASSES {
                let hit = scene.intersect(origin, -Vec3A::Y, f32::INFINITY)?;
                if let Material::Diffuse { .. } = scene.material(&hit, 0.0) {
                    let normal = hit.shading_normal;
                    return Some((k, (hit.position, if normal.y < 0.0 { -normal } else { normal })));
                }
                origin = hit.position - Vec3A::Y * scene.ray_epsilon;
            }
            None
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use engine::geometry::shapes;
    use engine::scene::MeshStore;

    use super::*;

    /// A glass ball over a floor at y = 0.5: every point lands on the floor, under the
    /// ball too (through the glass), facing up, on a regular grid.
    #[test]
    fn receiver_points_pass_through_glass_to_the_floor() {
        let mut runtime = Runtime::new(RenderSettings {
            width: 8,
            height: 8,
            ..RenderSettings::default()
        });
        let mut place = |mesh, material, transform: Transform| {
            let id = runtime.world.resource_mut::<MeshStore>().add(mesh);
            runtime.world.spawn((transform, MeshRef(id), material));
        };
        place(
            shapes::floor("floor", 10.0),
            Material::Diffuse {
                albedo: Vec3::splat(0.8),
            },
            Transform::from_translation(Vec3::Y * 0.5),
        );
        place(
            shapes::icosphere("ball", 1.0, 3),
            Material::Dielectric {
                ior: 1.5,
                absorption: Vec3::ZERO,
            },
            Transform::from_translation(Vec3::Y * 1.6),
        );
        runtime.run_frame();
        let scene = runtime.world.resource::<RenderScene>();
        let points = receiver_points(scene, Vec3A::new(0.0, 1.6, 0.0), 2.0);
        assert_eq!(points.len(), STEPS * STEPS);
        let spacing = 4.0 / STEPS as f32;
        for (k, (cell, (position, normal))) in points.into_iter().enumerate() {
            assert_eq!(cell, k);
            assert!((position.y - 0.5).abs() < 1e-4, "point {k} at {position}");
            assert!(normal.dot(Vec3A::Y) > 0.999, "point {k} normal {normal}");
            let expected_x = -2.0 + ((k / STEPS) as f32 + 0.5) * spacing;
            assert!((position.x - expected_x).abs() < 1e-4);
        }
    }
}
