//! The caustic emitter: a specular entity's baked volume and how it is read (Wyman,
//! Hansen and Shirley 2004, sec. 5), and the light-sample selection that runs once
//! per frame per emitter (sec. 5.1 step 1), independent of the pixel.

use std::collections::HashMap;
use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::{Quat, Vec3A};
use rayon::prelude::*;

use super::adaptive::DecodedSample;
use super::geodesic::GeodesicSphere;
use super::harmonics;
use super::light_samples::{LightSampleSet, SamplePlacement};
use super::lookup::PreparedEmitter;
use super::pre_blend::BlendedSamples;
use super::volume::{CausticVolume, ComponentCoordinates};
use crate::render::RenderScene;
use crate::scene::{FrameClock, GlobalTransform};

/// How the light samples around the light direction are combined (sec. 5.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LightInterpolation {
    /// The nearest sample: cheapest, pops when the light crosses sample boundaries.
    Nearest,
    /// Barycentric blend of the three samples around the light: no popping, ghosting.
    #[default]
    Blend,
    /// Blend with each sample's lookup point rotated by the angle between the light
    /// and the sample (about their cross product): less ghosting on smooth objects.
    Aligned,
}

/// What happens to points outside the sampled region.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OutsidePolicy {
    /// Use the outermost samples.
    Clamp,
    /// Fade to zero over `margin` times the region radius beyond it.
    Fade {
        /// Width of the fade, as a fraction of the region radius.
        margin: f32,
    },
}

/// Makes a specular entity add its baked caustic to the diffuse surfaces around it.
#[derive(Component, Clone, Debug)]
#[require(LightSampleSelection)]
pub struct CausticEmitter {
    /// The baked volume, in the entity's local frame.
    pub volume: Arc<CausticVolume>,
    /// How light samples are combined.
    pub interpolation: LightInterpolation,
    /// Points outside the sampled region.
    pub outside: OutsidePolicy,
    /// Whether the emitter contributes.
    pub enabled: bool,
    /// Index over the light samples for the selection (built once).
    index: Arc<SampleIndex>,
}

/// Finds light samples near a direction.
#[derive(Debug)]
struct SampleIndex {
    kind: SampleKind,
    /// Every sample's direction, for the aligned rotations.
    directions: Vec<Vec3A>,
}

#[derive(Debug)]
enum SampleKind {
    /// The tables are spherical harmonic coefficients of this order.
    Harmonics(u32),
    Geodesic(GeodesicSphere, SamplePlacement),
    Sphere,
    /// Polar angles, and the rotation taking +Y to the axis.
    Axial(u32, Quat),
}

impl CausticEmitter {
    /// An emitter reading `volume` with the default blend and a fade of 10% of R.
    pub fn new(volume: Arc<CausticVolume>) -> Self {
        let set = volume.header().light_samples;
        let kind = match (volume.harmonics_order(), set) {
            (Some(order), _) => SampleKind::Harmonics(order),
            (None, LightSampleSet::Geodesic { level, placement }) => {
                SampleKind::Geodesic(GeodesicSphere::new(level), placement)
            }
            (None, LightSampleSet::Sphere) => SampleKind::Sphere,
            (None, LightSampleSet::Axial { count, .. }) => SampleKind::Axial(count.max(2), set.axis_frame()),
        };
        let index = Arc::new(SampleIndex {
            kind,
            directions: set.directions(),
        });
        Self {
            volume,
            interpolation: LightInterpolation::default(),
            outside: OutsidePolicy::Fade { margin: 0.1 },
            enabled: true,
            index,
        }
    }
}

/// One light sample to read: index, weight, and the rotation applied to the lookup
/// point (identity unless symmetry or alignment rotates it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightedSample {
    /// Light sample index.
    pub sample: u32,
    /// Blend weight.
    pub weight: f32,
    /// Rotation applied to `D_p` (object frame) before the lookup.
    pub rotation: Quat,
}

/// The samples chosen for one light this frame (up to three).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SelectedSamples {
    /// The samples, weights summing to 1 (for harmonics: the coefficient tables,
    /// weighted by the basis at the light direction).
    pub samples: Vec<WeightedSample>,
}

/// The emitter's light-sample choice for every directional light of the frame, in the
/// order of [`RenderScene::lights`]. Written by [`select_light_samples`] once per frame.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct LightSampleSelection {
    /// Per light.
    pub per_light: Vec<SelectedSamples>,
    /// The frame it was computed for.
    pub frame: u64,
    /// How many times it has been computed.
    pub updates: u64,
}

/// The rotation about the object's +Y axis that takes `to_light`'s azimuth to 0 (the
/// XY plane, +X side), where axial samples lie.
fn azimuth_rotation(to_light: Vec3A) -> Quat {
    Quat::from_rotation_y(to_light.z.atan2(to_light.x))
}

/// The rotation about the axis `frame * Y` that takes `to_light` into the plane of the
/// axis and `frame * X`, on the side of `frame * X`: where axial samples lie.
fn axial_rotation(frame: Quat, to_light: Vec3A) -> Quat {
    if frame == Quat::IDENTITY {
        return azimuth_rotation(to_light);
    }
    frame * azimuth_rotation(frame.inverse() * to_light) * frame.inverse()
}

/// Unit-disk points of equal area (centre, a ring of 6, a ring of 12) for averaging
/// over a light's cone: (radius as a fraction of the cone's, azimuth).
fn cone_pattern() -> impl Iterator<Item = (f32, f32)> {
    let ring = |count: u32, radius: f32, offset: f32| {
        (0..count).map(move |k| (radius, std::f32::consts::TAU * (k as f32 + offset) / count as f32))
    };
    // Ring radii at the middle (by area) of the bands [0, 1/19], [1/19, 7/19], [7/19, 1].
    std::iter::once((0.0, 0.0))
        .chain(ring(6, (4.0f32 / 19.0).sqrt(), 0.0))
        .chain(ring(12, (13.0f32 / 19.0).sqrt(), 0.5))
}

impl SampleIndex {
    /// Every coefficient table of harmonics of `order`, weighted by its basis function
    /// at `to_light` times `factor(coefficient)` (whatever the interpolation mode: the
    /// fit is smooth over light directions).
    fn harmonics(order: u32, to_light: Vec3A, factor: impl Fn(usize) -> f32) -> SelectedSamples {
        let samples = harmonics::basis(order, to_light)
            .into_iter()
            .enumerate()
            .map(|(k, y)| WeightedSample {
                sample: k as u32,
                weight: y * factor(k),
                rotation: Quat::IDENTITY,
            })
            .collect();
        SelectedSamples { samples }
    }

    /// The samples for a light arriving from a cone of half-angle `angular_radius`
    /// about `to_light`: the caustic of a light with a size is the mean of its
    /// directions' caustics, and each direction's is taken as the axis's turned with
    /// it (the aligned assumption, exact for a sphere). So the axis's selection is
    /// repeated for 19 directions spread evenly over the cone, each with the rotation
    /// from that direction onto the axis: 19 rotations per lookup, whatever the layout.
    fn select_cone(
        &self,
        to_light: Vec3A,
        angular_radius: f32,
        mode: LightInterpolation,
        volume: &CausticVolume,
    ) -> SelectedSamples {
        if let SampleKind::Harmonics(order) = self.kind {
            // The mean over a uniform cap, exactly: each band scaled (Funk-Hecke).
            let factors = harmonics::cap_factors(order, angular_radius);
            return Self::harmonics(order, to_light, |k| factors[harmonics::band(k) as usize]);
        }
        let axis = self.select(to_light, mode, volume);
        let (tangent, bitangent) = to_light.any_orthonormal_pair();
        let directions: Vec<Vec3A> = cone_pattern()
            .map(|(radius, azimuth)| {
                let angle = radius * angular_radius;
                let side = tangent * azimuth.cos() + bitangent * azimuth.sin();
                (to_light * angle.cos() + side * angle.sin()).normalize()
            })
            .collect();
        let share = 1.0 / directions.len() as f32;
        let samples = directions
            .iter()
            .flat_map(|&direction| {
                // C_direction(D) = C_axis(Q D), with Q taking the direction onto the axis.
                let onto_axis = Quat::from_rotation_arc(direction.into(), to_light.into());
                axis.samples.iter().map(move |s| WeightedSample {
                    sample: s.sample,
                    weight: s.weight * share,
                    rotation: s.rotation * onto_axis,
                })
            })
            .collect();
        SelectedSamples { samples }
    }

    /// The samples for a light toward `to_light` (unit, object frame), among those
    /// `volume` has baked: while a progressive bake runs, unbaked samples drop out of
    /// the blend, and when none of the chosen ones is baked the nearest baked sample
    /// stands in, rotated onto the light so its caustic points the right way.
    fn select(&self, to_light: Vec3A, mode: LightInterpolation, volume: &CausticVolume) -> SelectedSamples {
        if let SampleKind::Harmonics(order) = self.kind {
            return Self::harmonics(order, to_light, |_| 1.0);
        }
        let directions = &self.directions;
        let aligned = |sample: u32, weight: f32, pre: Quat| {
            let rotated = pre * to_light;
            let rotation = match mode {
                LightInterpolation::Aligned => {
                    Quat::from_rotation_arc(rotated.into(), directions[sample as usize].into()) * pre
                }
                _ => pre,
            };
            WeightedSample {
                sample,
                weight,
                rotation,
            }
        };
        let samples = match &self.kind {
            SampleKind::Sphere => vec![WeightedSample {
                sample: 0,
                weight: 1.0,
                rotation: Quat::from_rotation_arc(to_light.into(), glam::Vec3::Y),
            }],
            SampleKind::Geodesic(sphere, placement) => match (mode, placement) {
                (LightInterpolation::Nearest, SamplePlacement::Vertices) => {
                    vec![aligned(sphere.nearest_vertex(to_light), 1.0, Quat::IDENTITY)]
                }
                (_, SamplePlacement::FaceCentres) => {
                    vec![aligned(sphere.nearest_face_centre(to_light), 1.0, Quat::IDENTITY)]
                }
                (_, SamplePlacement::Vertices) => {
                    let triangle = sphere.containing_triangle(to_light);
                    (0..3)
                        .map(|k| aligned(triangle.vertices[k], triangle.weights[k], Quat::IDENTITY))
                        .collect()
                }
            },
            SampleKind::Harmonics(_) => Vec::new(),
            SampleKind::Axial(count, frame) => {
                let pre = axial_rotation(*frame, to_light);
                let step = std::f32::consts::PI / (*count - 1) as f32;
                let along_axis = (frame.inverse() * to_light).y;
                let position = along_axis.clamp(-1.0, 1.0).acos() / step;
                let lower = (position.floor() as u32).min(*count - 2);
                let t = (position - lower as f32).clamp(0.0, 1.0);
                match mode {
                    LightInterpolation::Nearest => vec![aligned(position.round() as u32, 1.0, pre)],
                    _ => vec![aligned(lower, 1.0 - t, pre), aligned(lower + 1, t, pre)],
                }
            }
        };
        let chosen = samples.iter().filter(|s| s.weight > 0.0).count();
        let mut samples: Vec<WeightedSample> = samples
            .into_iter()
            .filter(|s| s.weight > 0.0 && volume.is_baked(s.sample as usize))
            .collect();
        let complete = samples.len() == chosen;
        if samples.is_empty() && volume.baked_count() > 0 {
            let pre = match self.kind {
                SampleKind::Axial(_, frame) => axial_rotation(frame, to_light),
                _ => Quat::IDENTITY,
            };
            let rotated = pre * to_light;
            let stand_in = (0..directions.len())
                .filter(|&s| volume.is_baked(s))
                .max_by(|&a, &b| directions[a].dot(rotated).total_cmp(&directions[b].dot(rotated)));
            if let Some(sample) = stand_in {
                samples.push(WeightedSample {
                    sample: sample as u32,
                    weight: 1.0,
                    rotation: Quat::from_rotation_arc(rotated.into(), directions[sample].into()) * pre,
                });
            }
        }
        if !complete {
            let total: f32 = samples.iter().map(|s| s.weight).sum();
            for s in &mut samples {
                s.weight /= total;
            }
        }
        SelectedSamples { samples }
    }
}

/// A selection of light samples as weights on the tables of a component basis: each
/// sample's weight spread over the basis by its coordinates, summed per table among
/// the samples that share a rotation (all of them, for geodesic samples).
fn onto_components(selection: &SelectedSamples, components: &ComponentCoordinates) -> SelectedSamples {
    let tables = components.count as usize + 1;
    let mut per_rotation: Vec<(Quat, Vec<f32>)> = Vec::new();
    for s in &selection.samples {
        let start = s.sample as usize * tables;
        let Some(coordinates) = components.coordinates.get(start..start + tables) else {
            continue;
        };
        let index = match per_rotation.iter().position(|(rotation, _)| *rotation == s.rotation) {
            Some(index) => index,
            None => {
                per_rotation.push((s.rotation, vec![0.0; tables]));
                per_rotation.len() - 1
            }
        };
        for (sum, c) in per_rotation[index].1.iter_mut().zip(coordinates) {
            *sum += s.weight * c;
        }
    }
    let samples = per_rotation
        .into_iter()
        .flat_map(|(rotation, weights)| {
            weights
                .into_iter()
                .enumerate()
                .map(move |(table, weight)| WeightedSample {
                    sample: table as u32,
                    weight,
                    rotation,
                })
        })
        .collect();
    SelectedSamples { samples }
}

/// One emitter's adaptive light samples as the frames decoded them, for the volume
/// they came from.
#[derive(Default)]
pub struct DecodedSamples {
    volume: Option<Arc<CausticVolume>>,
    samples: HashMap<u32, Arc<DecodedSample>>,
}

impl DecodedSamples {
    /// The decoded form of every sample of `selections` of `volume` (an adaptive one),
    /// per light in the selections' order: the ones this cache holds for the same
    /// volume are kept, the others decoded (in parallel). Returns the new cache, which
    /// holds just this frame's samples, and the per-light lists.
    fn for_frame(
        self,
        volume: &Arc<CausticVolume>,
        selections: &[SelectedSamples],
    ) -> (Self, Vec<Vec<Arc<DecodedSample>>>) {
        let Some(grid) = volume.adaptive() else {
            return (Self::default(), Vec::new());
        };
        let mut previous = match &self.volume {
            Some(v) if Arc::ptr_eq(v, volume) => self.samples,
            _ => HashMap::new(),
        };
        let mut wanted: Vec<u32> = selections
            .iter()
            .flat_map(|selection| selection.samples.iter().map(|s| s.sample))
            .collect();
        wanted.sort_unstable();
        wanted.dedup();
        let missing: Vec<u32> = wanted.iter().copied().filter(|s| !previous.contains_key(s)).collect();
        let made: Vec<(u32, Arc<DecodedSample>)> = missing
            .par_iter()
            .filter_map(|&s| grid.decoded(s as usize).map(|decoded| (s, Arc::new(decoded))))
            .collect();
        previous.extend(made);
        let samples: HashMap<u32, Arc<DecodedSample>> = wanted
            .iter()
            .filter_map(|s| Some((*s, previous.get(s)?.clone())))
            .collect();
        let per_light = selections
            .iter()
            .map(|selection| {
                selection
                    .samples
                    .iter()
                    .filter_map(|s| samples.get(&s.sample).cloned())
                    .collect()
            })
            .collect();
        let cache = Self {
            volume: Some(volume.clone()),
            samples,
        };
        (cache, per_light)
    }
}

/// Chooses, once per frame, each emitter's light samples for every light: the light's
/// direction goes into the emitter's frame (objects turn, so the light direction is
/// relative to them), then to the nearest sample, the surrounding triangle, or the
/// aligned triangle. Writes the selection component and the prepared emitters the
/// trace reads; emitters with a non-finite or singular transform are left out. Each
/// selection's samples are summed into one table where that pays
/// (`pre_blend.rs`), and the sums are kept while selection and volume stay.
pub fn select_light_samples(
    clock: Res<FrameClock>,
    settings: Res<crate::scene::RenderSettings>,
    mut scene: ResMut<RenderScene>,
    mut emitters: Query<(Entity, &GlobalTransform, &CausticEmitter, &mut LightSampleSelection)>,
    mut previous_blends: Local<HashMap<Entity, Vec<Option<Arc<BlendedSamples>>>>>,
    mut previous_decoded: Local<HashMap<Entity, DecodedSamples>>,
) {
    let mut prepared = Vec::new();
    let mut blends_made = HashMap::new();
    let mut decoded_made = HashMap::new();
    let mut sorted: Vec<_> = emitters.iter_mut().collect();
    sorted.sort_by_key(|(entity, ..)| *entity);
    for (entity, global, emitter, mut selection) in sorted {
        let world_from_local = global.0;
        if !world_from_local.is_finite() || world_from_local.matrix3.determinant().abs() < 1e-12 {
            continue;
        }
        let local_from_world = world_from_local.inverse();
        let per_light: Vec<SelectedSamples> = scene
            .lights
            .iter()
            .map(|light| {
                let to_light = (local_from_world.matrix3 * light.direction_to_light).normalize_or(Vec3A::Y);
                let selection = if light.angular_radius > 0.0 {
                    emitter
                        .index
                        .select_cone(to_light, light.angular_radius, emitter.interpolation, &emitter.volume)
                } else {
                    emitter.index.select(to_light, emitter.interpolation, &emitter.volume)
                };
                match emitter.volume.components() {
                    Some(components) => onto_components(&selection, components),
                    None => selection,
                }
            })
            .collect();
        if emitter.enabled && settings.caustics {
            let previous = previous_blends.get(&entity);
            let blends: Vec<Option<Arc<BlendedSamples>>> = per_light
                .iter()
                .enumerate()
                .map(|(light, selection)| {
                    let kept = previous
                        .and_then(|blends| blends.get(light)?.as_ref())
                        .filter(|blend| blend.is_for(&emitter.volume, selection));
                    kept.cloned()
                        .or_else(|| BlendedSamples::new(&emitter.volume, selection).map(Arc::new))
                })
                .collect();
            let cache = previous_decoded.remove(&entity).unwrap_or_default();
            let (cache, decoded) = cache.for_frame(&emitter.volume, &per_light);
            prepared.push(PreparedEmitter::new(
                emitter,
                world_from_local,
                per_light.clone(),
                blends.clone(),
                decoded,
            ));
            blends_made.insert(entity, blends);
            decoded_made.insert(entity, cache);
        }
        selection.per_light = per_light;
        selection.frame = clock.frame;
        selection.updates += 1;
    }
    let regions: Vec<_> = prepared.iter().map(PreparedEmitter::region).collect();
    scene.caustic_regions = super::region_index::EmitterRegions::build(&regions);
    scene.caustics = prepared;
    *previous_blends = blends_made;
    *previous_decoded = decoded_made;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::caustics::settings::DepositQuantity;
    use crate::caustics::volume::{LayoutDescription, VolumeHeader};
    use glam::Vec3;

    /// An axial volume of `count` samples about `axis`, every cell lit.
    fn axial(count: u32, axis: Option<[f32; 3]>) -> Arc<CausticVolume> {
        let header = VolumeHeader {
            centre: [0.0; 3],
            bounding_radius: 1.0,
            layout: LayoutDescription::Grid {
                resolution: 2,
                half_extent: 3.0,
            },
            light_samples: LightSampleSet::Axial { count, axis },
            quantity: DepositQuantity::FacingCentre,
            photons_per_sample: 1000,
            max_bounces: 4,
            harmonics: None,
            components: None,
            shell_harmonics: None,
        };
        let values = vec![[1.0; 3]; count as usize * 8];
        Arc::new(CausticVolume::new(header, values).expect("consistent"))
    }

    /// A body of revolution about a tilted axis selects, for a light turned with the
    /// axis, the samples and weights the upright one selects, under the rotation
    /// conjugated by the tilt: the light, turned by it, lands on the samples' plane.
    #[test]
    fn axial_samples_about_a_tilted_axis_select_as_the_upright_ones() {
        let tilt = Quat::from_rotation_arc(Vec3::Y, Vec3::new(0.6, 0.5, -0.62).normalize());
        let upright = CausticEmitter::new(axial(9, None));
        let tilted = CausticEmitter::new(axial(9, Some((tilt * Vec3::Y).to_array())));
        for mode in [
            LightInterpolation::Nearest,
            LightInterpolation::Blend,
            LightInterpolation::Aligned,
        ] {
            for i in 0..50 {
                let t = i as f32;
                let light = Vec3A::new((t * 0.37).sin(), (t * 0.53).cos(), (t * 0.91).sin()).normalize();
                let a = upright.index.select(light, mode, &upright.volume);
                let b = tilted.index.select(tilt * light, mode, &tilted.volume);
                assert_eq!(a.samples.len(), b.samples.len());
                for (a, b) in a.samples.iter().zip(&b.samples) {
                    assert_eq!(a.sample, b.sample, "{mode:?}: the same sample");
                    assert!((a.weight - b.weight).abs() < 1e-4, "{mode:?}: the same weight");
                    let d = Vec3::new(0.3, -0.8, 0.5);
                    let (upright_read, tilted_read) = (a.rotation * d, b.rotation * (tilt * d));
                    assert!(
                        (tilt * upright_read - tilted_read).length() < 1e-4,
                        "{mode:?}: the tilted read is the upright read, tilted"
                    );
                }
                let sample = b.samples[0].sample as usize;
                let turned = b.samples[0].rotation * (tilt * light);
                let direction = tilted.index.directions[sample];
                let axis = tilt * Vec3A::Y;
                if mode == LightInterpolation::Aligned {
                    // Aligned turns the light onto the sample itself.
                    assert!((turned - direction).length() < 1e-3, "{turned:?} onto {direction:?}");
                    continue;
                }
                assert!(
                    (turned.dot(axis) - (tilt * light).dot(axis)).abs() < 1e-5,
                    "turning about the axis keeps the polar angle"
                );
                if mode == LightInterpolation::Nearest {
                    assert!(turned.dot(direction) > (std::f32::consts::PI / 16.0).cos() - 1e-4);
                }
            }
        }
    }
}
