//! A light's selected samples summed into one table per frame. Wyman, Hansen and
//! Shirley (2004, sec. 5.1 step 1) choose the light samples once per frame and blend
//! their lookups at every hit (step 2). The blend weights do not change within the
//! frame, so summing the tables once instead turns each hit's reads of every selected
//! sample into the reads of one table: three samples for a geodesic blend, 36
//! coefficient tables for order-5 harmonics.
//!
//! Samples under different rotations read different cells, so they are summed per
//! rotation: an axial blend's two samples share one, an area light's cone has one per
//! direction of its pattern (19 tables of 3 samples each). Dense tables (32-bit or
//! 8-bit cells) and multi-resolution bricks (decoded a row of cells at a time) are
//! summed, and interpolating wavelets (each selected sample decoded whole, coarse to
//! fine, first), only while the sum reads at most [`MAX_BLEND_READS`] cells and writes
//! at most [`MAX_BLENDED_CELLS`]. At 360x360 the hits of one emitter read about 10^5 x 6
//! to 8 cells per sample, so a larger table costs more to sum than its hits would
//! save. Bricks and wavelets are summed even where no two samples share a rotation
//! (one sample, or the aligned mode), because every read of theirs decodes. Their sum
//! is a dense table: the frame reads 12 bytes per cell of it, for a 64^3 grid 3 MB per
//! rotation, while the volume keeps its compact form. A sum whose every cell is grey
//! (clear glass, grey metal) keeps one channel: 4 bytes per cell. Harmonic shells,
//! which decode a cell at a time, and tables past the limits are blended at the hits
//! as before.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{Quat, Vec3};
use rayon::prelude::*;

use super::cell_table::{add_weighted_of, weighted_sum_of};
use super::emitter::SelectedSamples;
use super::layout::CellWeights;
use super::volume::CausticVolume;

/// The most cell reads (cells x selected samples) a frame spends summing one light's
/// samples of one emitter: a 64^3 grid's 16 samples, or 204 tables of 32 x 642 shells.
const MAX_BLEND_READS: usize = 1 << 22;

/// The most cells (rotations x cells per table) the sums of one light's selection of
/// one emitter hold: 12 MB of values, as much again of vectors.
const MAX_BLENDED_CELLS: usize = 1 << 20;

/// Cells one parallel task sums. The sum of every cell runs over the samples in the
/// selection's order, whichever thread takes it, so the result is the same for any
/// thread count.
const CELLS_PER_TASK: usize = 4096;

/// Per cell, the weighted sum of the samples' values: three channels, or one where
/// every cell's three are equal, as clear glass and grey metal scale white light
/// equally. A grey sum takes a third of the memory, and a hit reads it with a third of
/// the loads and products.
#[derive(Debug)]
pub enum BlendedValues {
    Colour(Vec<[f32; 3]>),
    Grey(Vec<f32>),
}

impl BlendedValues {
    /// The sums `values`, kept as one channel when every cell is grey.
    fn new(values: Vec<[f32; 3]>) -> Self {
        if values.iter().all(|&[r, g, b]| r == g && g == b) {
            Self::Grey(values.iter().map(|v| v[0]).collect())
        } else {
            Self::Colour(values)
        }
    }

    /// The sums of `weights`'s cells, blended. A grey sum gives each channel what the
    /// three-channel sum would: the same products added in the same order.
    #[inline(always)]
    pub fn weighted_sum(&self, weights: &CellWeights) -> Vec3 {
        match self {
            Self::Colour(values) => weighted_sum_of(values, weights),
            Self::Grey(values) => Vec3::splat(
                weights
                    .iter()
                    .fold(0.0, |sum, (cell, weight)| sum + values[cell as usize] * weight),
            ),
        }
    }
}

/// The samples of one selection that share a rotation, summed with their weights.
#[derive(Debug)]
pub struct BlendedGroup {
    /// The rotation applied to `D_p` before the lookup, as in [`super::WeightedSample`].
    pub rotation: Quat,
    /// Per cell, the weighted sum of the samples' values.
    pub values: BlendedValues,
    /// Per cell, the weighted sum of the samples' vectors (directional storage), else
    /// empty.
    pub vectors: Vec<[f32; 3]>,
}

/// One light's selection of one emitter, summed.
#[derive(Debug)]
pub struct BlendedSamples {
    /// What the sums were made from: while neither changes, the next frame reuses them.
    volume: Arc<CausticVolume>,
    selection: SelectedSamples,
    groups: Vec<BlendedGroup>,
}

impl BlendedSamples {
    /// Sums `selection`'s samples of `volume`, or `None` when the hits should blend them
    /// instead: no two samples share a rotation (and the tables are not multi-resolution,
    /// whose every read decodes), the tables do not
    /// [sum in bulk](CausticVolume::sums_in_bulk), the sums
    /// would pass [`MAX_BLEND_READS`] or [`MAX_BLENDED_CELLS`], or a sample is out of
    /// range.
    pub fn new(volume: &Arc<CausticVolume>, selection: &SelectedSamples) -> Option<Self> {
        let cells = volume.layout().cell_count();
        let mut rotations: Vec<Quat> = Vec::new();
        for sample in &selection.samples {
            if !rotations.contains(&sample.rotation) {
                rotations.push(sample.rotation);
            }
        }
        // Bricks and wavelets pay even for one sample per rotation: their reads decode.
        let pays = selection.samples.len() > rotations.len() || volume.is_multiresolution();
        let affordable = cells.saturating_mul(selection.samples.len()) <= MAX_BLEND_READS
            && cells.saturating_mul(rotations.len()) <= MAX_BLENDED_CELLS;
        let in_range = selection
            .samples
            .iter()
            .all(|s| (s.sample as usize) < volume.table_count());
        if !pays || !affordable || !in_range || !volume.sums_in_bulk() {
            return None;
        }
        let directional = volume.is_directional();
        // Wavelets decode a whole sample at once, coarse to fine: the selected samples
        // are decoded first, in parallel, then summed as dense tables are.
        let mut distinct: Vec<usize> = selection.samples.iter().map(|s| s.sample as usize).collect();
        distinct.sort_unstable();
        distinct.dedup();
        let decoded: HashMap<usize, (Vec<[f32; 3]>, Vec<[f32; 3]>)> = distinct
            .par_iter()
            .filter_map(|&sample| volume.decoded_sample(sample).map(|tables| (sample, tables)))
            .collect();
        let groups = rotations
            .into_iter()
            .map(|rotation| {
                let members: Vec<(usize, f32)> = selection
                    .samples
                    .iter()
                    .filter(|s| s.rotation == rotation)
                    .map(|s| (s.sample as usize, s.weight))
                    .collect();
                let sum_into = |task: usize, values: &mut [[f32; 3]], vectors: &mut [[f32; 3]]| {
                    let first = task * CELLS_PER_TASK;
                    for &(sample, weight) in &members {
                        match decoded.get(&sample) {
                            Some((sample_values, sample_vectors)) => {
                                add_weighted_of(values, &sample_values[first..], weight);
                                // Without directions both are empty.
                                add_weighted_of(vectors, sample_vectors.get(first..).unwrap_or_default(), weight);
                            }
                            None => volume.add_weighted_sample(sample, weight, first, values, vectors),
                        }
                    }
                };
                let mut values = vec![[0.0; 3]; cells];
                let mut vectors = Vec::new();
                if directional {
                    vectors = vec![[0.0; 3]; cells];
                    values
                        .par_chunks_mut(CELLS_PER_TASK)
                        .zip(vectors.par_chunks_mut(CELLS_PER_TASK))
                        .enumerate()
                        .for_each(|(task, (values, vectors))| sum_into(task, values, vectors));
                } else {
                    values
                        .par_chunks_mut(CELLS_PER_TASK)
                        .enumerate()
                        .for_each(|(task, values)| sum_into(task, values, &mut []));
                }
                BlendedGroup {
                    rotation,
                    values: BlendedValues::new(values),
                    vectors,
                }
            })
            .collect();
        Some(Self {
            volume: volume.clone(),
            selection: selection.clone(),
            groups,
        })
    }

    /// Whether these sums are those of `selection` of `volume`.
    pub fn is_for(&self, volume: &Arc<CausticVolume>, selection: &SelectedSamples) -> bool {
        Arc::ptr_eq(&self.volume, volume) && self.selection == *selection
    }

    /// The sums, one per rotation.
    pub fn groups(&self) -> &[BlendedGroup] {
        &self.groups
    }
}

#[cfg(test)]
mod tests {
    use glam::{Affine3A, Vec3, Vec3A};

    use super::*;
    use crate::caustics::LightSampleSet;
    use crate::caustics::emitter::{CausticEmitter, WeightedSample};
    use crate::caustics::lookup::PreparedEmitter;
    use crate::caustics::settings::{DepositQuantity, ValueEncoding};
    use crate::caustics::volume::{LayoutDescription, VolumeHeader};

    /// Three axial samples on a 6^3 grid of uneven values (and vectors when
    /// `directional`), around (0, 1, 0).
    fn volume(directional: bool) -> Arc<CausticVolume> {
        let header = VolumeHeader {
            centre: [0.0, 1.0, 0.0],
            bounding_radius: 1.0,
            layout: LayoutDescription::Grid {
                resolution: 6,
                half_extent: 3.0,
            },
            light_samples: LightSampleSet::Axial { count: 3, axis: None },
            quantity: if directional {
                DepositQuantity::Directional
            } else {
                DepositQuantity::FacingCentre
            },
            photons_per_sample: 1000,
            max_bounces: 4,
            harmonics: None,
            components: None,
            shell_harmonics: None,
        };
        let cells = 3 * 216;
        let wave = |i: usize, k: f32| ((i as f32 * k).sin() + 1.1).abs();
        let values: Vec<[f32; 3]> = (0..cells)
            .map(|i| [wave(i, 0.37), wave(i, 0.71), wave(i, 1.3)])
            .collect();
        let volume = if directional {
            let vectors = values.iter().map(|v| [0.3 * v[0], -0.5 * v[1], 0.2 * v[2]]).collect();
            CausticVolume::with_vectors(header, values, vectors)
        } else {
            CausticVolume::new(header, values)
        };
        Arc::new(volume.expect("consistent"))
    }

    /// Three axial samples on two shells of level-1 directions, around (0, 1, 0).
    fn shells() -> CausticVolume {
        let layout = LayoutDescription::Shells {
            radii: vec![1.0, 2.0],
            direction_level: 1,
        };
        let cells = 3 * layout.build().expect("valid shells").cell_count();
        let header = VolumeHeader {
            layout,
            ..volume(false).header().clone()
        };
        let values = (0..cells).map(|i| [1.0 + (i % 7) as f32, 1.0, 0.5]).collect();
        CausticVolume::new(header, values).expect("consistent")
    }

    /// Two samples under one rotation and one under another.
    fn selection() -> SelectedSamples {
        let turned = Quat::from_rotation_y(0.7);
        SelectedSamples {
            samples: [(0, 0.2, Quat::IDENTITY), (1, 0.3, turned), (2, 0.5, Quat::IDENTITY)]
                .map(|(sample, weight, rotation)| WeightedSample {
                    sample,
                    weight,
                    rotation,
                })
                .to_vec(),
        }
    }

    /// The largest relative difference between the lookups of `volume` with and
    /// without its selection summed, over points of the grid's region.
    fn largest_difference(volume: &Arc<CausticVolume>, blend: Arc<BlendedSamples>) -> f32 {
        let emitter = CausticEmitter::new(volume.clone());
        let at_hits = PreparedEmitter::new(&emitter, Affine3A::IDENTITY, vec![selection()], vec![None], Vec::new());
        let summed = PreparedEmitter::new(
            &emitter,
            Affine3A::IDENTITY,
            vec![selection()],
            vec![Some(blend)],
            Vec::new(),
        );
        let mut largest = 0.0f32;
        for i in 0..2000 {
            let t = i as f32;
            let p = Vec3A::new(
                (t * 0.37).sin() * 2.5,
                1.0 + (t * 0.53).cos() * 2.5,
                (t * 0.91).sin() * 2.5,
            );
            let normal = Vec3A::new((t * 0.2).cos(), 1.0, (t * 0.3).sin()).normalize();
            let a = at_hits.irradiance(0, p, normal, Vec3::ONE);
            let b = summed.irradiance(0, p, normal, Vec3::ONE);
            largest = largest.max((a - b).abs().max_element() / a.abs().max_element().max(1e-3));
        }
        largest
    }

    #[test]
    fn summed_samples_read_what_the_hits_would_blend() {
        for directional in [false, true] {
            let plain = volume(directional);
            let coded = Arc::new(CausticVolume::decode(&plain.encode(ValueEncoding::U8)).expect("decodes"));
            let bricks = |tolerance: f32, encoding: ValueEncoding| {
                Arc::new(plain.to_multiresolution(tolerance, encoding).expect("a grid"))
            };
            // Full bricks only, then smooth blocks too, as floats and as 8-bit codes.
            let (full, smooth, smooth_codes) = (
                bricks(0.0, ValueEncoding::F32),
                bricks(0.2, ValueEncoding::F32),
                bricks(0.2, ValueEncoding::U8),
            );
            let wavelets = Arc::new(plain.to_wavelets(0.01).expect("a grid"));
            for volume in [plain, coded, full, smooth, smooth_codes, wavelets] {
                let blend = BlendedSamples::new(&volume, &selection()).expect("all but harmonic shells are summed");
                assert_eq!(blend.groups().len(), 2, "one sum per rotation");
                assert!(blend.is_for(&volume, &selection()));
                let difference = largest_difference(&volume, Arc::new(blend));
                // Float rounding only: the sums run in another order.
                assert!(difference < 1e-4, "directional {directional}: {difference}");
            }
        }
    }

    #[test]
    fn grey_sums_keep_one_channel_and_read_what_the_hits_would_blend() {
        let colour = volume(false);
        let values = (0..3 * 216)
            .map(|i| [((i as f32 * 0.37).sin() + 1.1).abs(); 3])
            .collect();
        let grey = Arc::new(CausticVolume::new(colour.header().clone(), values).expect("consistent"));
        let blend = BlendedSamples::new(&grey, &selection()).expect("summed");
        assert!(
            blend
                .groups()
                .iter()
                .all(|g| matches!(g.values, BlendedValues::Grey(_))),
            "grey cells keep one channel"
        );
        let coloured = BlendedSamples::new(&colour, &selection()).expect("summed");
        assert!(
            coloured
                .groups()
                .iter()
                .all(|g| matches!(g.values, BlendedValues::Colour(_))),
            "coloured cells keep three"
        );
        let difference = largest_difference(&grey, Arc::new(blend));
        assert!(difference < 1e-4, "{difference}");
    }

    #[test]
    fn what_would_not_pay_is_left_to_the_hits() {
        let volume = volume(false);
        let single = SelectedSamples {
            samples: vec![selection().samples[0]],
        };
        assert!(
            BlendedSamples::new(&volume, &single).is_none(),
            "one sample: nothing to sum"
        );
        let bricks = Arc::new(volume.to_multiresolution(0.0, ValueEncoding::F32).expect("a grid"));
        assert!(
            BlendedSamples::new(&bricks, &single).is_some(),
            "one sample of bricks is decoded once"
        );
        let shell_harmonics = Arc::new(shells().to_shell_harmonics(2).expect("shells"));
        assert!(
            BlendedSamples::new(&shell_harmonics, &selection()).is_none(),
            "harmonic shells decode per cell"
        );
        let mut beyond = selection();
        beyond.samples[0].sample = 3;
        assert!(BlendedSamples::new(&volume, &beyond).is_none(), "sample out of range");
        let blend = BlendedSamples::new(&volume, &selection()).expect("summed");
        let mut other = selection();
        other.samples[0].weight = 0.25;
        assert!(!blend.is_for(&volume, &other), "another selection");
        assert!(!blend.is_for(&self::volume(false), &selection()), "another volume");
    }
}
