//! A volume's RGB cell values as they sit in memory (paper sec. 4.3: the table is what
//! costs memory), behind one trait, [`CellStorage`], that answers the two questions the
//! renderer asks: one cell's value, and a weighted sum of cells. Five forms: 32-bit
//! floats; the file's 8-bit square-root codes kept as they are, with each light sample's
//! peak (a quarter of the memory, decoded per read by a conversion and two multiplies,
//! `code^2 * peak / 255^2`); the multi-resolution bricks of `sparse_bricks.rs`; the
//! interpolating wavelets of `wavelets.rs`; and the per-shell harmonics of
//! `shell_harmonics.rs`.

use std::borrow::Cow;

use glam::Vec3;

use super::layout::CellWeights;
use super::shell_harmonics::ShellHarmonics;
use super::sparse_bricks::SparseBricks;
use super::wavelets::Wavelets;

/// What every in-memory form of a volume's values answers.
pub(crate) trait CellStorage {
    /// Number of cells over all samples.
    fn cell_count(&self) -> usize;

    /// Bytes the values take in memory.
    fn memory_bytes(&self) -> usize;

    /// The value of cell `index` (over all samples).
    fn value(&self, index: usize) -> [f32; 3];

    /// `sum of w * value` over `weights`' cells of light sample `sample` (whose cells
    /// start at `first`).
    fn weighted_sum(&self, sample: usize, first: usize, weights: &CellWeights) -> Vec3;
}

/// Adds `weight` times `cells` to `sums`, cell by cell.
pub(crate) fn add_weighted_of(sums: &mut [[f32; 3]], cells: &[[f32; 3]], weight: f32) {
    for (sum, cell) in sums.iter_mut().zip(cells) {
        *sum = (Vec3::from(*sum) + Vec3::from(*cell) * weight).to_array();
    }
}

/// The square of an 8-bit code, as a float.
#[inline(always)]
fn squared(code: [u8; 3]) -> Vec3 {
    let v = Vec3::new(f32::from(code[0]), f32::from(code[1]), f32::from(code[2]));
    v * v
}

/// `sum of w * value` over `weights`' cells of a table of 32-bit cells.
#[inline(always)]
pub(crate) fn weighted_sum_of(values: &[[f32; 3]], weights: &CellWeights) -> Vec3 {
    weights
        .iter()
        .map(|(cell, w)| Vec3::from(values[cell as usize]) * w)
        .sum()
}

/// `1 / 255^2`: a squared code's share of the peak.
const INVERSE_FULL_SQUARE: f32 = 1.0 / 65025.0;

/// The square-root code `c` in `0..=levels` whose square `c^2 / levels^2` is nearest to
/// `ratio` (a value over its peak, clamped to 0 to 1). Rounding the square root itself
/// would favour the upper code, as the midpoint of two codes' squares lies above the
/// square of their mid code: a bias of +50% of the value in the lowest code and +10% in
/// the next, which faint light far below its sample's peak fills.
pub(crate) fn square_root_code(ratio: f32, levels: f32) -> f32 {
    // NaN and negative ratios take code 0.
    let ratio = if ratio > 0.0 { ratio.min(1.0) } else { 0.0 };
    let scaled = ratio * levels * levels;
    let low = scaled.sqrt().floor().min(levels);
    let high = (low + 1.0).min(levels);
    if scaled - low * low <= high * high - scaled {
        low
    } else {
        high
    }
}

/// The values of `samples * cells` cells, sample-major, per unit light irradiance.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum CellTable {
    /// 12 bytes per cell.
    F32(Vec<[f32; 3]>),
    /// 3 bytes per cell: value = peak of its sample * (code / 255)^2 per channel.
    Companded {
        codes: Vec<[u8; 3]>,
        /// One per light sample, finite and >= 0.
        peaks: Vec<f32>,
        /// Cells per light sample.
        cells: usize,
    },
    /// Constant and full 4^3 bricks of a grid (multi-resolution).
    Bricks(SparseBricks),
    /// Interpolating wavelets of a grid (multi-resolution).
    Wavelets(Wavelets),
    /// Per light sample and shell, spherical harmonics over the shell's directions.
    ShellHarmonics(ShellHarmonics),
}

impl CellStorage for CellTable {
    fn cell_count(&self) -> usize {
        match self {
            Self::F32(values) => values.len(),
            Self::Companded { codes, .. } => codes.len(),
            Self::Bricks(bricks) => bricks.cell_count(),
            Self::Wavelets(wavelets) => wavelets.cell_count(),
            Self::ShellHarmonics(harmonics) => harmonics.cell_count(),
        }
    }

    fn memory_bytes(&self) -> usize {
        match self {
            Self::F32(values) => values.len() * 12,
            Self::Companded { codes, peaks, .. } => codes.len() * 3 + peaks.len() * 4,
            Self::Bricks(bricks) => bricks.memory_bytes(),
            Self::Wavelets(wavelets) => wavelets.memory_bytes(),
            Self::ShellHarmonics(harmonics) => harmonics.memory_bytes(),
        }
    }

    #[inline]
    fn value(&self, index: usize) -> [f32; 3] {
        match self {
            Self::F32(values) => values[index],
            Self::Companded { codes, peaks, cells } => {
                let peak = peaks[index / (*cells).max(1)];
                (squared(codes[index]) * (peak * INVERSE_FULL_SQUARE)).to_array()
            }
            Self::Bricks(bricks) => bricks.value(index),
            Self::Wavelets(wavelets) => wavelets.value(index),
            Self::ShellHarmonics(harmonics) => harmonics.value(index),
        }
    }

    #[inline]
    fn weighted_sum(&self, sample: usize, first: usize, weights: &CellWeights) -> Vec3 {
        match self {
            Self::F32(values) => weighted_sum_of(&values[first..], weights),
            Self::Companded { codes, peaks, .. } => {
                let sum: Vec3 = weights
                    .iter()
                    .map(|(cell, w)| squared(codes[first + cell as usize]) * w)
                    .sum();
                sum * (peaks[sample] * INVERSE_FULL_SQUARE)
            }
            Self::Bricks(bricks) => bricks.weighted_sum(sample, first, weights),
            Self::Wavelets(wavelets) => wavelets.weighted_sum(sample, weights),
            Self::ShellHarmonics(harmonics) => harmonics.weighted_sum(sample, first, weights),
        }
    }
}

impl CellTable {
    /// Whether a frame may sum this form's samples: [`Self::add_weighted`] reads the
    /// dense tables of 32-bit floats and of 8-bit codes, and the bricks, a row of cells
    /// at a time; wavelets are [decoded](Self::decoded_sample) a whole sample at a time.
    /// Harmonic shells decode a cell at a time and are summed at the hits instead.
    pub fn sums_in_bulk(&self) -> bool {
        matches!(
            self,
            Self::F32(_) | Self::Companded { .. } | Self::Bricks(_) | Self::Wavelets(_)
        )
    }

    /// Every cell of light sample `sample`, for the forms that decode a whole sample
    /// at once (wavelets), else `None`.
    pub fn decoded_sample(&self, sample: usize) -> Option<Vec<[f32; 3]>> {
        match self {
            Self::Wavelets(wavelets) => Some(wavelets.decoded_sample(sample)),
            _ => None,
        }
    }

    /// Adds `weight` times the cells of light sample `sample` (of `cells` cells), from
    /// its cell `first_cell` on, to `out` (one entry per cell). Wavelets and harmonic
    /// shells add nothing.
    pub fn add_weighted(&self, sample: usize, cells: usize, first_cell: usize, weight: f32, out: &mut [[f32; 3]]) {
        let start = sample * cells + first_cell;
        let end = start + out.len();
        match self {
            Self::F32(values) => add_weighted_of(out, &values[start..end], weight),
            Self::Companded { codes, peaks, .. } => {
                let scale = weight * peaks[sample] * INVERSE_FULL_SQUARE;
                for (sum, code) in out.iter_mut().zip(&codes[start..end]) {
                    *sum = (Vec3::from(*sum) + squared(*code) * scale).to_array();
                }
            }
            Self::Bricks(bricks) => bricks.add_weighted(sample, first_cell, weight, out),
            Self::Wavelets(_) | Self::ShellHarmonics(_) => {}
        }
    }

    /// The values of `count` cells from `first`, as floats (borrowed when they are).
    pub fn range(&self, first: usize, count: usize) -> Cow<'_, [[f32; 3]]> {
        match self {
            Self::F32(values) => Cow::Borrowed(&values[first..first + count]),
            Self::Companded { .. } | Self::Bricks(_) | Self::Wavelets(_) | Self::ShellHarmonics(_) => {
                Cow::Owned((first..first + count).map(|i| self.value(i)).collect())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_nearest_square_and_unbiased_in_faint_light() {
        for levels in [127.0f32, 255.0, 511.0] {
            let decoded = |code: f32| code * code / (levels * levels);
            // Over a uniform sweep of the faintest four codes, the decoded mean is the
            // mean value (rounding the square root gave +12% here).
            let steps = 40_000;
            let top = 16.0 / (levels * levels);
            let (mut sum, mut back) = (0.0f64, 0.0f64);
            for i in 0..steps {
                let ratio = top * (i as f32 + 0.5) / steps as f32;
                let code = square_root_code(ratio, levels);
                assert!((0.0..=levels).contains(&code) && code.fract() == 0.0);
                for neighbour in [code - 1.0, code + 1.0] {
                    if (0.0..=levels).contains(&neighbour) {
                        assert!((decoded(code) - ratio).abs() <= (decoded(neighbour) - ratio).abs() + 1e-9);
                    }
                }
                sum += f64::from(ratio);
                back += f64::from(decoded(code));
            }
            assert!((back / sum - 1.0).abs() < 0.005, "{levels} levels: {}", back / sum);
        }
        assert_eq!(square_root_code(f32::NAN, 255.0), 0.0);
        assert_eq!(square_root_code(-1.0, 255.0), 0.0);
        assert_eq!(square_root_code(2.0, 255.0), 255.0);
    }

    #[test]
    fn codes_decode_to_the_peak_times_their_square() {
        let table = CellTable::Companded {
            codes: vec![[255, 0, 128], [51, 255, 1]],
            peaks: vec![2.0, 0.5],
            cells: 1,
        };
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6 * y.abs().max(1e-3));
        assert!(close(table.value(0), [2.0, 0.0, 2.0 * (128.0f32 / 255.0).powi(2)]));
        assert!(close(table.value(1), [0.5 * 0.04, 0.5, 0.5 / 65025.0]));
        let weights = CellWeights {
            cells: [0; 8],
            weights: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            len: 1,
        };
        assert_eq!(table.weighted_sum(1, 1, &weights), Vec3::from(table.value(1)));
        assert_eq!(table.memory_bytes(), 6 + 8);
        assert_eq!(table.range(0, 2).len(), 2);
    }
}
