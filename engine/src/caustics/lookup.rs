//! The per-hit caustic lookup (Wyman, Hansen and Shirley 2004, sec. 5.1 step 2 and
//! 5.2): at a diffuse point `p`, `D_p = p - c` in the emitter's frame, the selected
//! samples are read (each at its rotated `D_p`) and blended, and the cosine correction
//! `max(0, N_p . -D_p / |D_p|)` turns the stored centre-facing irradiance into the
//! receiver's. Selections whose samples were summed for the frame
//! ([`super::pre_blend`]) read one table per rotation instead of every sample, and
//! adaptive volumes read each selected sample as the frame decoded it
//! ([`super::adaptive::DecodedSample`]).

use std::sync::Arc;

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};

use super::adaptive::DecodedSample;
use super::cell_table::weighted_sum_of;
use super::emitter::{CausticEmitter, OutsidePolicy, SelectedSamples};
use super::layout::{CellWeights, VolumeLayout};
use super::pre_blend::BlendedSamples;
use super::volume::CausticVolume;

/// An emitter as the pixel loop sees it this frame.
#[derive(Clone, Debug)]
pub struct PreparedEmitter {
    volume: Arc<CausticVolume>,
    /// The volume's centre, layout radius and directional storage, read at every hit:
    /// copied here once per frame from behind the volume's pointer.
    centre: Vec3A,
    radius: f32,
    directional: bool,
    local_from_world: Affine3A,
    /// World normals to the object frame (inverse transpose of the inverse).
    normal_to_local: Mat3A,
    /// How fast the light fades beyond the region: the reciprocal of the fade's width
    /// (m), or 0 for the clamp policy, which does not fade.
    fade_per_metre: f32,
    /// World-space sphere beyond which the emitter adds nothing (for culling).
    world_centre: Vec3A,
    world_reach_squared: f32,
    /// Selected samples per light, in [`crate::render::RenderScene::lights`] order.
    selections: Vec<SelectedSamples>,
    /// Per light, the selection summed for the frame, where it was.
    blends: Vec<Option<Arc<BlendedSamples>>>,
    /// Per light, each selected sample of an adaptive volume as the frame decoded it
    /// (in the selection's order), else empty.
    decoded: Vec<Vec<Arc<DecodedSample>>>,
}

/// The cells and weights of `inside` (in the region, of size `size` in the layout's
/// norm, in the unit direction `unit`) read under `rotation`. A rotation keeps a shell
/// point's radius; a grid point's max norm it changes, so the point is clamped again.
#[inline(always)]
fn rotated_weights(
    (layout, radius): (&VolumeLayout, f32),
    (inside, size, unit): (Vec3A, f32, Vec3A),
    rotation: Quat,
) -> Option<CellWeights> {
    let rotate = |v: Vec3A| {
        if rotation == Quat::IDENTITY {
            v
        } else {
            Vec3A::from(rotation * Vec3::from(v))
        }
    };
    match layout {
        VolumeLayout::Shells(shells) => shells.interpolation_toward(rotate(unit), size),
        VolumeLayout::Grid(grid) if rotation == Quat::IDENTITY => grid.interpolation(inside),
        VolumeLayout::Grid(grid) => {
            let rotated = rotate(inside);
            grid.interpolation(clamp_sized(radius, rotated, rotated.abs().max_element()).0)
        }
    }
}

/// Moves a point outside the region of a layout of radius `radius` onto its boundary,
/// given its size in the layout's own norm (max norm for the grid cube): returns it,
/// its size and how far outside it was (0 inside).
#[inline]
fn clamp_sized(radius: f32, d: Vec3A, size: f32) -> (Vec3A, f32, f32) {
    let limit = radius * 0.999;
    if size <= limit {
        (d, size, 0.0)
    } else {
        (d * (limit / size), limit, size - limit)
    }
}

impl PreparedEmitter {
    /// Prepares `emitter` placed at `world_from_local` with this frame's selections and,
    /// per light, their sums where they were made.
    pub(crate) fn new(
        emitter: &CausticEmitter,
        world_from_local: Affine3A,
        selections: Vec<SelectedSamples>,
        blends: Vec<Option<Arc<BlendedSamples>>>,
        decoded: Vec<Vec<Arc<DecodedSample>>>,
    ) -> Self {
        let volume = emitter.volume.clone();
        let scale = world_from_local
            .matrix3
            .x_axis
            .length()
            .max(world_from_local.matrix3.y_axis.length())
            .max(world_from_local.matrix3.z_axis.length());
        // The region's farthest point from the centre: R for shells, the cube's corner
        // sqrt(3) R for the grid; the fade reaches `margin` R beyond it.
        let extent = match volume.layout() {
            VolumeLayout::Grid(_) => 3f32.sqrt(),
            VolumeLayout::Shells(_) => 1.0,
        };
        let (centre, radius) = (volume.centre(), volume.layout().radius());
        let reach = match emitter.outside {
            OutsidePolicy::Clamp => f32::INFINITY,
            OutsidePolicy::Fade { margin } => radius * (extent + margin) * scale,
        };
        Self {
            centre,
            radius,
            directional: volume.is_directional(),
            local_from_world: world_from_local.inverse(),
            normal_to_local: world_from_local.matrix3.transpose(),
            world_centre: world_from_local.transform_point3a(centre),
            world_reach_squared: reach * reach,
            fade_per_metre: match emitter.outside {
                OutsidePolicy::Clamp => 0.0,
                OutsidePolicy::Fade { margin } => (margin * radius).max(1e-6).recip(),
            },
            selections,
            blends,
            decoded,
            volume,
        }
    }

    /// The world-space sphere (centre, radius) outside which the emitter adds nothing,
    /// or `None` when it reaches everywhere (the clamp policy).
    pub fn region(&self) -> Option<(Vec3A, f32)> {
        self.world_reach_squared
            .is_finite()
            .then(|| (self.world_centre, self.world_reach_squared.sqrt()))
    }

    /// Caustic irradiance (W/m^2 per channel) at world point `p` on a surface with
    /// world normal `normal`, from light `light` of irradiance `light_irradiance`.
    #[inline]
    pub fn irradiance(&self, light: usize, p: Vec3A, normal: Vec3A, light_irradiance: Vec3) -> Vec3 {
        if (p - self.world_centre).length_squared() > self.world_reach_squared {
            return Vec3::ZERO;
        }
        let Some(selection) = self.selections.get(light) else {
            return Vec3::ZERO;
        };
        let d = self.local_from_world.transform_point3a(p) - self.centre;
        let distance_squared = d.length_squared();
        if distance_squared.is_nan() || distance_squared <= 0.0 {
            return Vec3::ZERO;
        }
        // Square roots and divisions are most of a lookup's arithmetic: one each for
        // the point's distance and for the normal's length.
        let inverse_distance = distance_squared.sqrt().recip();
        let local_normal = self.normal_to_local * normal;
        let normal_squared = local_normal.length_squared();
        let local_normal = if normal_squared > 0.0 && normal_squared.is_finite() {
            local_normal * normal_squared.sqrt().recip()
        } else {
            Vec3A::ZERO
        };
        // The paper's correction: the stored light is taken to come from the centre.
        // Directional volumes know where it comes from and need no such guess.
        let directional = self.directional;
        let cosine = -local_normal.dot(d) * inverse_distance;
        if cosine <= 0.0 && !directional {
            return Vec3::ZERO;
        }
        let layout = self.volume.layout();
        let size = match layout {
            VolumeLayout::Grid(_) => d.abs().max_element(),
            VolumeLayout::Shells(_) => distance_squared * inverse_distance,
        };
        let (inside, inside_size, excess) = clamp_sized(self.radius, d, size);
        let point = (inside, inside_size, d * inverse_distance);
        let fade = (1.0 - excess * self.fade_per_metre).max(0.0);
        if fade <= 0.0 {
            return Vec3::ZERO;
        }
        let mut value = Vec3::ZERO;
        let mut towards_light = Vec3::ZERO;
        if let Some(decoded) = self.decoded.get(light).filter(|decoded| !decoded.is_empty()) {
            for (s, sample) in selection.samples.iter().zip(decoded) {
                let point = if s.rotation == Quat::IDENTITY {
                    inside
                } else {
                    // A rotation changes the max norm: clamp into the cube again.
                    let rotated = Vec3A::from(s.rotation * Vec3::from(inside));
                    clamp_sized(self.radius, rotated, rotated.abs().max_element()).0
                };
                let Some((packed, colour)) = sample.read(point) else {
                    continue;
                };
                value += colour.unwrap_or(Vec3::splat(packed.x)) * s.weight;
                let vector = Vec3::new(packed.y, packed.z, packed.w);
                // Stored in the sample's frame: back to the object's.
                towards_light += if s.rotation == Quat::IDENTITY {
                    vector
                } else {
                    s.rotation.inverse() * vector
                } * s.weight;
            }
        } else if let Some(Some(blend)) = self.blends.get(light) {
            for group in blend.groups() {
                let Some(weights) = rotated_weights((layout, self.radius), point, group.rotation) else {
                    continue;
                };
                value += group.values.weighted_sum(&weights);
                if directional {
                    // Stored in the samples' frame: back to the object's.
                    towards_light += group.rotation.inverse() * weighted_sum_of(&group.vectors, &weights);
                }
            }
        } else {
            // Samples under the same rotation (all of a geodesic blend, both of an axial
            // blend) read the same cells: find the cells and weights once.
            let mut cells: Option<(Quat, CellWeights)> = None;
            for s in &selection.samples {
                if cells.as_ref().is_none_or(|(rotation, _)| *rotation != s.rotation) {
                    cells =
                        rotated_weights((layout, self.radius), point, s.rotation).map(|weights| (s.rotation, weights));
                }
                let Some((_, weights)) = &cells else {
                    continue;
                };
                value += self.volume.weighted_sum(s.sample as usize, weights) * s.weight;
                if directional && let Some(vector) = self.volume.weighted_vector_sum(s.sample as usize, weights) {
                    // Stored in the sample's frame: back to the object's.
                    towards_light += (s.rotation.inverse() * vector) * s.weight;
                }
            }
        }
        // A harmonic fit can ring below zero where the light is dark.
        let value = value.max(Vec3::ZERO);
        if directional {
            let luminance = value.element_sum() / 3.0;
            if luminance <= 0.0 {
                return Vec3::ZERO;
            }
            // The vector irradiance is at most the fluence's luminance; where the light
            // is faint, the two tables' separate rounding can break that.
            let facing = (Vec3::from(local_normal).dot(towards_light) / luminance).clamp(0.0, 1.0);
            return value * (facing * fade) * light_irradiance;
        }
        value * (cosine * fade) * light_irradiance
    }
}
