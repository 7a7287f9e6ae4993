//! One light sample of an adaptive volume as it is stored, in memory and in the file.
//! A cell holds the fluence (one channel for grey light, three for coloured) and the
//! luminance-weighted vector irradiance, per unit light irradiance.
//!
//! Level 0 keeps 16-bit floats per channel: it holds the faint light far from the
//! focus as well as the bright. A brick keeps 8-bit codes against its own peak (the
//! largest fluence channel of its cells): the fluence as square-root codes (the code
//! whose square is nearest to `255^2 v / peak`, within 0.4% of the peak at the peak
//! and 4% of a value a hundredth of it), and the vector as the signed ratio of each
//! component to the cell's decoded fluence mean, `127 m / F` (the vector irradiance is
//! never longer than the fluence). A brick of 4^3 grey cells takes 264 bytes.

use glam::{IVec3, Vec3};
use half::f16;

use super::Light;
use super::cells::{Cells, Field};
use super::layout::{AdaptiveLayout, AdaptiveShape, Refinement};
use crate::caustics::cell_table::square_root_code;

/// Fluence channels a cell keeps: one for grey light, else three.
fn colours(grey: bool) -> usize {
    if grey { 1 } else { 3 }
}

/// 16-bit channels a level-0 cell keeps: the fluence's, then the vector's three.
fn coarse_width(grey: bool) -> usize {
    colours(grey) + 3
}

/// Bytes a brick of `shape` takes in memory: its parent, its peak and its codes.
pub(crate) fn brick_bytes(shape: &AdaptiveShape, grey: bool) -> usize {
    8 + shape.brick_cells() * coarse_width(grey)
}

/// Bytes the level-0 cells of `shape` take.
pub(crate) fn coarse_bytes(shape: &AdaptiveShape, grey: bool) -> usize {
    shape.coarse_cells() * coarse_width(grey) * 2
}

/// One refined level's bricks: a peak each and their cells' codes.
#[derive(Clone, Debug, Default, PartialEq)]
struct BrickCodes {
    peaks: Vec<f32>,
    /// Per brick, `r^3` cells of `colours` fluence codes then three vector codes.
    codes: Vec<u8>,
}

/// One light sample: level-0 cells, the cells it splits, and their bricks.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AdaptiveSample {
    /// `C^3 * (colours + 3)` f16 bit patterns, cell-major; empty for a sample not baked
    /// yet, which reads as no light.
    coarse: Vec<u16>,
    refinement: Refinement,
    /// Per level 1 to depth.
    bricks: Vec<BrickCodes>,
}

/// An f32 as the nearest finite f16 (beyond f16's range: its largest finite value).
fn to_half(v: f32) -> u16 {
    let clamped = if v.is_finite() { v.clamp(-65504.0, 65504.0) } else { 0.0 };
    f16::from_f32(clamped).to_bits()
}

fn from_half(bits: u16) -> f32 {
    f16::from_bits(bits).to_f32()
}

/// `1 / 255^2`: a squared code's share of the peak.
const INVERSE_FULL_SQUARE: f32 = 1.0 / 65025.0;

/// The light of one brick cell's codes (`colours` fluence codes, then three vector
/// codes) against the brick's `peak`.
fn decode_cell(codes: &[u8], peak: f32, grey: bool) -> Light {
    let fluence = |c: u8| peak * f32::from(c) * f32::from(c) * INVERSE_FULL_SQUARE;
    let colour = if grey {
        Vec3::splat(fluence(codes[0]))
    } else {
        Vec3::new(fluence(codes[0]), fluence(codes[1]), fluence(codes[2]))
    };
    let mean = colour.element_sum() / 3.0;
    let ratio = |c: u8| f32::from(c as i8) / 127.0;
    let k = colours(grey);
    let vector = Vec3::new(ratio(codes[k]), ratio(codes[k + 1]), ratio(codes[k + 2])) * mean;
    Light { colour, vector }
}

/// Codes of one cell against `peak`, appended to `out`.
fn encode_cell(light: Light, peak: f32, grey: bool, out: &mut Vec<u8>) {
    let code = |v: f32| {
        if peak > 0.0 {
            square_root_code(v / peak, 255.0) as u8
        } else {
            0
        }
    };
    let fluence = if grey {
        vec![code(light.colour.x)]
    } else {
        light.colour.to_array().map(code).to_vec()
    };
    let decoded = decode_cell(&[fluence.clone(), vec![0; 3]].concat(), peak, grey);
    let mean = decoded.colour.element_sum() / 3.0;
    out.extend(&fluence);
    for component in light.vector.to_array() {
        let ratio = if mean > 0.0 { component / mean } else { 0.0 };
        out.push((ratio * 127.0).round().clamp(-127.0, 127.0) as i8 as u8);
    }
}

/// The bake's cells of one light sample, read by level.
pub(crate) struct BakedCells<'a> {
    pub layout: &'a AdaptiveLayout,
    pub values: &'a [[f32; 3]],
    pub vectors: &'a [[f32; 3]],
}

impl Cells for BakedCells<'_> {
    fn cell(&self, level: u32, index: usize) -> Light {
        let at = self.layout.starts()[level as usize] + index;
        Light {
            colour: Vec3::from(self.values.get(at).copied().unwrap_or_default()),
            vector: Vec3::from(self.vectors.get(at).copied().unwrap_or_default()),
        }
    }
}

/// A stored sample's cells.
pub(crate) struct StoredCells<'a> {
    sample: &'a AdaptiveSample,
    shape: &'a AdaptiveShape,
    grey: bool,
}

impl Cells for StoredCells<'_> {
    fn cell(&self, level: u32, index: usize) -> Light {
        let grey = self.grey;
        if level == 0 {
            let width = coarse_width(grey);
            return match self.sample.coarse.get(index * width..(index + 1) * width) {
                Some(cell) => {
                    let channel = |i: usize| from_half(cell[i]);
                    let colour = if grey {
                        Vec3::splat(channel(0))
                    } else {
                        Vec3::new(channel(0), channel(1), channel(2))
                    };
                    let k = colours(grey);
                    Light {
                        colour,
                        vector: Vec3::new(channel(k), channel(k + 1), channel(k + 2)),
                    }
                }
                None => Light::default(),
            };
        }
        let Some(level_codes) = self.sample.bricks.get(level as usize - 1) else {
            return Light::default();
        };
        let width = coarse_width(grey);
        let brick = index / self.shape.brick_cells();
        match (
            level_codes.peaks.get(brick),
            level_codes.codes.get(index * width..(index + 1) * width),
        ) {
            (Some(&peak), Some(codes)) => decode_cell(codes, peak, grey),
            _ => Light::default(),
        }
    }
}

impl AdaptiveSample {
    /// A sample from its bake: the layout and its cells' values and vectors.
    pub(crate) fn from_baked(baked: &BakedCells, grey: bool) -> Self {
        let layout = baked.layout;
        let shape = &layout.shape;
        let mut coarse = Vec::with_capacity(shape.coarse_cells() * coarse_width(grey));
        for index in 0..shape.coarse_cells() {
            let light = baked.cell(0, index);
            if grey {
                coarse.push(to_half(light.colour.x));
            } else {
                coarse.extend(light.colour.to_array().map(to_half));
            }
            coarse.extend(light.vector.to_array().map(to_half));
        }
        let per_brick = shape.brick_cells();
        let bricks = (1..=layout.refinement.depth())
            .map(|level| {
                let count = layout.refinement.parents(level).len();
                let mut level_codes = BrickCodes {
                    peaks: Vec::with_capacity(count),
                    codes: Vec::with_capacity(count * per_brick * coarse_width(grey)),
                };
                for brick in 0..count {
                    let cells: Vec<Light> = (0..per_brick)
                        .map(|local| baked.cell(level, brick * per_brick + local))
                        .collect();
                    let peak = cells
                        .iter()
                        .map(|light| light.colour.max_element())
                        .fold(0.0f32, f32::max);
                    let peak = if peak.is_finite() { peak } else { 0.0 };
                    level_codes.peaks.push(peak);
                    for light in cells {
                        encode_cell(light, peak, grey, &mut level_codes.codes);
                    }
                }
                level_codes
            })
            .collect();
        Self {
            coarse,
            refinement: layout.refinement.clone(),
            bricks,
        }
    }

    /// The cells the sample splits.
    pub fn refinement(&self) -> &Refinement {
        &self.refinement
    }

    /// Whether the sample holds baked light.
    pub fn is_baked(&self) -> bool {
        !self.coarse.is_empty()
    }

    /// Bytes the sample takes in memory.
    pub fn memory_bytes(&self) -> usize {
        2 * self.coarse.len()
            + self
                .bricks
                .iter()
                .map(|level| level.codes.len() + 8 * level.peaks.len())
                .sum::<usize>()
    }

    /// Reads the sample's cells with `f`.
    pub(crate) fn with_field<T>(
        &self,
        shape: &AdaptiveShape,
        grey: bool,
        f: impl FnOnce(&Field<'_, StoredCells<'_>>) -> T,
    ) -> T {
        let cells = StoredCells {
            sample: self,
            shape,
            grey,
        };
        f(&Field {
            shape,
            refinement: &self.refinement,
            cells: &cells,
        })
    }

    /// The light at `d` (relative to the centre, inside the cube). The slow read, for
    /// tools and tests; the frame reads [`super::frame::DecodedSample`].
    pub fn light_at(&self, shape: &AdaptiveShape, grey: bool, d: glam::Vec3A) -> Light {
        if !self.is_baked() {
            return Light::default();
        }
        self.with_field(shape, grey, |field| field.light_at(d))
    }

    /// Appends the sample to a volume file: a baked flag and the depth (u32 each); the
    /// level-0 cells (u16 each, if baked); then per level its brick count (u32), their
    /// parents (u32 each), their peaks (f32 each) and their codes.
    pub(crate) fn push(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&u32::from(self.is_baked()).to_le_bytes());
        out.extend_from_slice(&self.refinement.depth().to_le_bytes());
        for bits in &self.coarse {
            out.extend_from_slice(&bits.to_le_bytes());
        }
        for (l, level) in self.bricks.iter().enumerate() {
            let parents = self.refinement.parents(l as u32 + 1);
            out.extend_from_slice(&(parents.len() as u32).to_le_bytes());
            for parent in parents {
                out.extend_from_slice(&parent.to_le_bytes());
            }
            for peak in &level.peaks {
                out.extend_from_slice(&peak.to_le_bytes());
            }
            out.extend_from_slice(&level.codes);
        }
    }

    /// Reads a sample of `shape` written by [`Self::push`] from the start of `bytes`;
    /// returns it and the bytes read. Refuses a depth beyond the shape's, bricks whose
    /// parents are out of order, beyond the grid or not split at the level above, sizes
    /// that do not fit, and channels or peaks that are not finite and >= 0.
    pub(crate) fn read(bytes: &[u8], shape: &AdaptiveShape, grey: bool) -> Result<(Self, usize), String> {
        let mut at = 0usize;
        let mut take = |n: usize| -> Result<&[u8], String> {
            let slice = bytes
                .get(at..at.saturating_add(n))
                .ok_or_else(|| format!("an adaptive sample is cut short at byte {at}"))?;
            at += n;
            Ok(slice)
        };
        let word = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let baked = word(take(4)?);
        let depth = word(take(4)?);
        if baked > 1 || depth > shape.levels || (baked == 0 && depth > 0) {
            return Err(format!(
                "an adaptive sample of depth {depth} (the volume has {} levels), baked flag {baked}",
                shape.levels
            ));
        }
        let width = coarse_width(grey);
        let coarse_len = if baked == 1 { shape.coarse_cells() * width } else { 0 };
        let coarse: Vec<u16> = take(coarse_len * 2)?
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        if coarse.iter().any(|&b| !from_half(b).is_finite()) {
            return Err("an adaptive sample holds a channel that is not finite".into());
        }
        let mut parents = Vec::new();
        let mut bricks = Vec::new();
        for level in 1..=depth {
            let count = word(take(4)?) as usize;
            let limit = shape.cells_per_axis(level - 1).pow(3) as usize;
            if count > limit {
                return Err(format!("{count} bricks at level {level} of an adaptive sample"));
            }
            let level_parents: Vec<u32> = take(count * 4)?.chunks_exact(4).map(word).collect();
            let peaks: Vec<f32> = take(count * 4)?
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if peaks.iter().any(|p| !p.is_finite() || *p < 0.0) {
                return Err("an adaptive brick's peak is not finite and >= 0".into());
            }
            let codes = take(count * shape.brick_cells() * width)?.to_vec();
            parents.push(level_parents);
            bricks.push(BrickCodes { peaks, codes });
        }
        let refinement = Refinement::new(shape, &parents);
        let kept = (1..=depth).all(|level| refinement.parents(level) == parents[level as usize - 1].as_slice());
        if refinement.depth() != depth || !kept {
            return Err(
                "an adaptive sample's bricks are out of order, beyond the grid or not under split cells".into(),
            );
        }
        Ok((
            Self {
                coarse,
                refinement,
                bricks,
            },
            at,
        ))
    }
}

/// The global coordinates at `level` of cell `index` (the level's own numbering) of
/// `refinement`.
pub(crate) fn global_coordinates(shape: &AdaptiveShape, refinement: &Refinement, level: u32, index: usize) -> IVec3 {
    if level == 0 {
        return shape.unpack(0, index as u32);
    }
    let brick = index / shape.brick_cells();
    let parent = shape.unpack(level - 1, refinement.parents(level)[brick]);
    parent * shape.refinement as i32 + shape.unlocal(index % shape.brick_cells())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    fn shape() -> AdaptiveShape {
        AdaptiveShape {
            coarse: 4,
            refinement: 2,
            levels: 2,
            half_extent: 1.0,
        }
    }

    /// A sample splitting coarse cell (1, 1, 1) and, inside it, level-1 cell (2, 3, 2),
    /// with light that changes from cell to cell.
    fn sample(grey: bool) -> (AdaptiveLayout, Vec<[f32; 3]>, AdaptiveSample) {
        let shape = shape();
        let refinement = Refinement::new(
            &shape,
            &[
                vec![shape.pack(0, IVec3::ONE)],
                vec![shape.pack(1, IVec3::new(2, 3, 2))],
            ],
        );
        let layout = AdaptiveLayout::new(shape, refinement);
        let values: Vec<[f32; 3]> = (0..layout.cell_count())
            .map(|c| {
                let v = 1.0 + (c % 7) as f32;
                if grey { [v; 3] } else { [v, 2.0 * v, 0.5] }
            })
            .collect();
        let vectors: Vec<[f32; 3]> = values.iter().map(|v| [0.3 * v[0], -0.5 * v[1], 0.1 * v[2]]).collect();
        let baked = BakedCells {
            layout: &layout,
            values: &values,
            vectors: &vectors,
        };
        let sample = AdaptiveSample::from_baked(&baked, grey);
        (layout, values, sample)
    }

    #[test]
    fn codes_keep_cells_within_their_stated_error_and_round_trip() {
        for grey in [true, false] {
            let (layout, values, sample) = sample(grey);
            let shape = layout.shape;
            assert_eq!(sample.refinement().depth(), 2);
            sample.with_field(&shape, grey, |field| {
                for (index, value) in values.iter().enumerate().skip(shape.coarse_cells()) {
                    let level = if index < layout.starts()[2] { 1 } else { 2 };
                    let own = index - layout.starts()[level as usize];
                    let light = field.cells.cell(level, own);
                    let peak = values[layout.starts()[level as usize]..layout.starts()[level as usize + 1]]
                        .iter()
                        .flatten()
                        .fold(0.0f32, |m, &v| m.max(v));
                    for (got, want) in light.colour.to_array().into_iter().zip(*value) {
                        let bound = peak * (2.0 * (want / peak).sqrt() + 1.0 / 510.0) / 510.0;
                        assert!((got - want).abs() <= bound * 1.01, "grey {grey}: {got} vs {want}");
                    }
                }
            });
            // A point at a level-2 cell's centre reads that cell.
            let g = IVec3::new(4, 6, 4);
            let centre = shape.centre(2, g);
            let index = layout.refinement.cell_index(&shape, 2, g).expect("split");
            let expected = sample.with_field(&shape, grey, |field| field.cells.cell(2, index));
            let at = sample.light_at(&shape, grey, centre);
            assert!((at.colour - expected.colour).abs().max_element() < 1e-4);
            let mut bytes = Vec::new();
            sample.push(&mut bytes);
            bytes.extend_from_slice(b"tail");
            let (back, read) = AdaptiveSample::read(&bytes, &shape, grey).expect("reads");
            assert_eq!(back, sample);
            assert_eq!(read, bytes.len() - 4);
            assert_eq!(global_coordinates(&shape, sample.refinement(), 2, index), g);
        }
    }

    #[test]
    fn bad_samples_are_refused() {
        let (layout, _, sample) = sample(true);
        let shape = layout.shape;
        let mut bytes = Vec::new();
        sample.push(&mut bytes);
        assert!(
            AdaptiveSample::read(&bytes[..bytes.len() - 1], &shape, true).is_err(),
            "short"
        );
        let mut deep = bytes.clone();
        deep[4..8].copy_from_slice(&7u32.to_le_bytes());
        assert!(
            AdaptiveSample::read(&deep, &shape, true).is_err(),
            "depth beyond the shape"
        );
        // The first level's count, then its one parent.
        let first = 8 + shape.coarse_cells() * 4 * 2;
        let mut beyond = bytes.clone();
        beyond[first + 4..first + 8].copy_from_slice(&1000u32.to_le_bytes());
        assert!(
            AdaptiveSample::read(&beyond, &shape, true).is_err(),
            "parent beyond the grid"
        );
        let mut many = bytes.clone();
        many[first..first + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(AdaptiveSample::read(&many, &shape, true).is_err(), "brick count");
        let mut infinite = bytes.clone();
        infinite[8..10].copy_from_slice(&f16::INFINITY.to_bits().to_le_bytes());
        assert!(AdaptiveSample::read(&infinite, &shape, true).is_err(), "not finite");
        let empty = AdaptiveSample::default();
        let mut bytes = Vec::new();
        empty.push(&mut bytes);
        let (back, _) = AdaptiveSample::read(&bytes, &shape, true).expect("an unbaked sample reads");
        assert!(!back.is_baked());
        assert_eq!(back.light_at(&shape, true, Vec3A::ZERO), Light::default());
    }
}
