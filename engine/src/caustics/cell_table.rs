//! A volume's RGB cell values as they sit in memory (paper sec. 4.3: the table is what
//! costs memory), behind one trait, [`CellStorage`], that answers the two questions the
//! renderer asks: one cell's value, and a weighted sum of cells. Three forms: 32-bit
//! floats; the file's 8-bit square-root codes kept as they are, with each light sample's
//! peak (a quarter of the memory, decoded per read by a conversion and two multiplies,
//! `code^2 * peak / 255^2`); and the multi-resolution bricks of `sparse_bricks.rs`.

use std::borrow::Cow;

use glam::Vec3;

use super::layout::CellWeights;
use super::sparse_bricks::SparseBricks;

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

/// The square of an 8-bit code, as a float.
#[inline(always)]
fn squared(code: [u8; 3]) -> Vec3 {
    let v = Vec3::new(f32::from(code[0]), f32::from(code[1]), f32::from(code[2]));
    v * v
}

/// `1 / 255^2`: a squared code's share of the peak.
const INVERSE_FULL_SQUARE: f32 = 1.0 / 65025.0;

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
}

impl CellStorage for CellTable {
    fn cell_count(&self) -> usize {
        match self {
            Self::F32(values) => values.len(),
            Self::Companded { codes, .. } => codes.len(),
            Self::Bricks(bricks) => bricks.cell_count(),
        }
    }

    fn memory_bytes(&self) -> usize {
        match self {
            Self::F32(values) => values.len() * 12,
            Self::Companded { codes, peaks, .. } => codes.len() * 3 + peaks.len() * 4,
            Self::Bricks(bricks) => bricks.memory_bytes(),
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
        }
    }

    #[inline]
    fn weighted_sum(&self, sample: usize, first: usize, weights: &CellWeights) -> Vec3 {
        match self {
            Self::F32(values) => weights
                .iter()
                .map(|(cell, w)| Vec3::from(values[first + cell as usize]) * w)
                .sum(),
            Self::Companded { codes, peaks, .. } => {
                let sum: Vec3 = weights
                    .iter()
                    .map(|(cell, w)| squared(codes[first + cell as usize]) * w)
                    .sum();
                sum * (peaks[sample] * INVERSE_FULL_SQUARE)
            }
            Self::Bricks(bricks) => bricks.weighted_sum(sample, first, weights),
        }
    }
}

impl CellTable {
    /// The values of `count` cells from `first`, as floats (borrowed when they are).
    pub fn range(&self, first: usize, count: usize) -> Cow<'_, [[f32; 3]]> {
        match self {
            Self::F32(values) => Cow::Borrowed(&values[first..first + count]),
            Self::Companded { .. } | Self::Bricks(_) => {
                Cow::Owned((first..first + count).map(|i| self.value(i)).collect())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
