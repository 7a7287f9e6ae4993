//! Multi-resolution storage of a grid volume (paper sec. 4.3 and fig. 11, its
//! "multi-resolution" data). The grid's cells are grouped in 4 x 4 x 4 bricks. Per
//! light sample, a brick whose values vary by more than twice the tolerance keeps its 64
//! values; every other brick keeps one constant, the middle of its range, so that every
//! cell reads back within `tolerance * peak` of its dense value (`peak`: the sample's
//! brightest channel). Most of a caustic volume is dark or smooth, and such a brick costs
//! a 4-byte slot (plus 12 bytes when its constant is not zero) instead of 768 bytes.
//!
//! Two levels, constant bricks and full bricks, rather than the paper's deeper
//! hierarchy: the full bricks are where the caustic is, and a deeper tree would save
//! only on the slots (1/16 byte per cell). Refining below the baked grid's cell size
//! (issue 5's focal-spot refinement) is not done: the finest level is the bake's grid.

use glam::Vec3;

use super::cell_table::CellStorage;
use super::layout::CellWeights;

/// Cells along a brick's edge.
pub(crate) const BRICK_EDGE: u32 = 4;
/// Cells in a brick.
pub(crate) const BRICK_CELLS: usize = 64;
/// Set in a slot that names a constant rather than a full brick.
const CONSTANT: u32 = 1 << 31;
/// The slot of a brick that is zero throughout (constant 0 is always zero).
const ZERO_SLOT: u32 = CONSTANT;

/// Exact division of any `u32` by a fixed divisor with one 64 x 64-bit multiply
/// (Lemire, Kaser and Kurz 2019, "Faster remainder by direct computation"): the grid's
/// cell index is split into coordinates per read without a hardware division.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Divisor {
    multiplier: u64,
    divisor: u32,
}

impl Divisor {
    /// `divisor` must be at least 2.
    fn new(divisor: u32) -> Self {
        Self {
            multiplier: u64::MAX / u64::from(divisor.max(2)) + 1,
            divisor: divisor.max(2),
        }
    }

    /// `(n / divisor, n % divisor)`.
    #[inline(always)]
    fn divide(self, n: u32) -> (u32, u32) {
        let quotient = ((u128::from(self.multiplier) * u128::from(n)) >> 64) as u32;
        (quotient, n - quotient * self.divisor)
    }
}

/// One light sample's bricks, before they are put together with the others.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct SparseSample {
    /// Per brick: the number of a full brick, or `CONSTANT |` the number of a constant.
    slots: Vec<u32>,
    /// Constant values; the first is zero.
    constants: Vec<[f32; 3]>,
    /// Full bricks, 64 values each.
    full: Vec<[f32; 3]>,
}

/// The cells of brick `(bx, by, bz)` (zero beyond the grid, whose size need not be a
/// multiple of 4: those cells are never read) and the range of the cells inside it.
fn gather(values: &[[f32; 3]], n: usize, brick: [usize; 3], cells: &mut [[f32; 3]; BRICK_CELLS]) -> (Vec3, Vec3) {
    let (mut low, mut high) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for (within, value) in cells.iter_mut().enumerate() {
        let (x, y, z) = (
            brick[0] * 4 + (within & 3),
            brick[1] * 4 + ((within >> 2) & 3),
            brick[2] * 4 + (within >> 4),
        );
        *value = if x < n && y < n && z < n {
            let v = values[x + n * (y + n * z)];
            low = low.min(Vec3::from(v));
            high = high.max(Vec3::from(v));
            v
        } else {
            [0.0; 3]
        };
    }
    (low, high)
}

/// Every brick of a `resolution^3` grid, x fastest.
fn bricks(resolution: u32) -> impl Iterator<Item = [usize; 3]> {
    let per_axis = resolution.div_ceil(BRICK_EDGE) as usize;
    (0..per_axis.pow(3)).map(move |b| [b % per_axis, (b / per_axis) % per_axis, b / (per_axis * per_axis)])
}

impl SparseSample {
    /// The bricks of one light sample's dense grid values (`resolution^3`, x fastest).
    pub fn from_dense(resolution: u32, values: &[[f32; 3]], tolerance: f32) -> Self {
        Self::with_full_bricks(resolution, values, &Self::varying_bricks(resolution, values, tolerance))
    }

    /// Which bricks vary by more than twice `tolerance` times the sample's peak.
    pub fn varying_bricks(resolution: u32, values: &[[f32; 3]], tolerance: f32) -> Vec<bool> {
        let peak = values.iter().flatten().fold(0.0f32, |m, &v| m.max(v.abs()));
        let mut cells = [[0.0f32; 3]; BRICK_CELLS];
        bricks(resolution)
            .map(|brick| {
                let (low, high) = gather(values, resolution as usize, brick, &mut cells);
                (high - low).max_element() > 2.0 * tolerance * peak
            })
            .collect()
    }

    /// The bricks of `values` that keep all their cells where `full` says so, and the
    /// middle of their range elsewhere.
    pub fn with_full_bricks(resolution: u32, values: &[[f32; 3]], full: &[bool]) -> Self {
        let mut sample = Self {
            slots: Vec::with_capacity(full.len()),
            constants: vec![[0.0; 3]],
            full: Vec::new(),
        };
        let mut cells = [[0.0f32; 3]; BRICK_CELLS];
        for (brick, &keep) in bricks(resolution).zip(full) {
            let (low, high) = gather(values, resolution as usize, brick, &mut cells);
            let slot = if keep {
                sample.full.extend_from_slice(&cells);
                (sample.full.len() / BRICK_CELLS - 1) as u32
            } else if high.max_element() == 0.0 && low.min_element() == 0.0 {
                ZERO_SLOT
            } else {
                sample.constants.push(((low + high) * 0.5).to_array());
                CONSTANT | (sample.constants.len() - 1) as u32
            };
            sample.slots.push(slot);
        }
        sample
    }

    /// Bricks of one sample's values and vectors (directional storage) that keep their
    /// cells together: a brick is full in both where either varies beyond the tolerance
    /// of its own peak, so a cell's light and direction come from the same level.
    pub fn pair_from_dense(resolution: u32, values: &[[f32; 3]], vectors: &[[f32; 3]], tolerance: f32) -> (Self, Self) {
        let full: Vec<bool> = Self::varying_bricks(resolution, values, tolerance)
            .into_iter()
            .zip(Self::varying_bricks(resolution, vectors, tolerance))
            .map(|(a, b)| a || b)
            .collect();
        (
            Self::with_full_bricks(resolution, values, &full),
            Self::with_full_bricks(resolution, vectors, &full),
        )
    }
}

/// A grid volume's values for all light samples in constant and full bricks.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SparseBricks {
    resolution: u32,
    cells_per_axis: Divisor,
    bricks_per_axis: u32,
    /// Largest error of a cell, as a fraction of its sample's peak.
    tolerance: f32,
    /// `samples * bricks` slots, sample-major.
    slots: Vec<u32>,
    /// Constant values of all samples; the first is zero.
    constants: Vec<[f32; 3]>,
    /// Full bricks of all samples, 64 values each (x fastest within the brick).
    full: Vec<[f32; 3]>,
}

impl SparseBricks {
    /// Bricks per light sample of a grid of `resolution^3` cells.
    pub fn bricks_per_sample(resolution: u32) -> usize {
        (resolution.div_ceil(BRICK_EDGE) as usize).pow(3)
    }

    /// Puts per-sample bricks together, in light-sample order. A default
    /// [`SparseSample`] stands for a sample not baked yet (zero throughout).
    pub fn from_samples(resolution: u32, tolerance: f32, samples: Vec<SparseSample>) -> Self {
        let bricks = Self::bricks_per_sample(resolution);
        let mut table = Self {
            resolution,
            cells_per_axis: Divisor::new(resolution),
            bricks_per_axis: resolution.div_ceil(BRICK_EDGE),
            tolerance,
            slots: Vec::with_capacity(samples.len() * bricks),
            constants: vec![[0.0; 3]],
            full: Vec::new(),
        };
        for sample in samples {
            if sample.slots.len() != bricks {
                table.slots.extend(std::iter::repeat_n(ZERO_SLOT, bricks));
                continue;
            }
            let (constant_base, full_base) = (
                table.constants.len() as u32 - 1,
                (table.full.len() / BRICK_CELLS) as u32,
            );
            table.slots.extend(sample.slots.iter().map(|&slot| match slot {
                ZERO_SLOT => ZERO_SLOT,
                s if s & CONSTANT != 0 => s + constant_base,
                s => s + full_base,
            }));
            table.constants.extend_from_slice(&sample.constants[1..]);
            table.full.extend_from_slice(&sample.full);
        }
        table
    }

    /// A table from its stored parts; checks that every slot names a stored value.
    pub fn from_parts(
        resolution: u32,
        tolerance: f32,
        slots: Vec<u32>,
        constants: Vec<[f32; 3]>,
        full: Vec<[f32; 3]>,
    ) -> Result<Self, String> {
        if !(2..=256).contains(&resolution) {
            return Err(format!("a sparse grid of {resolution} cells per axis"));
        }
        if !(tolerance.is_finite() && (0.0..=0.5).contains(&tolerance)) {
            return Err(format!("sparse tolerance {tolerance} outside 0 to 0.5"));
        }
        if !slots.len().is_multiple_of(Self::bricks_per_sample(resolution)) || !full.len().is_multiple_of(BRICK_CELLS) {
            return Err("the sparse slots or full bricks are cut short".into());
        }
        if constants.first() != Some(&[0.0; 3]) {
            return Err("the first sparse constant is not zero".into());
        }
        let full_bricks = full.len() / BRICK_CELLS;
        if let Some(bad) = slots.iter().find(|&&slot| {
            if slot & CONSTANT != 0 {
                (slot & !CONSTANT) as usize >= constants.len()
            } else {
                slot as usize >= full_bricks
            }
        }) {
            return Err(format!("sparse slot {bad:#x} names no stored value"));
        }
        if constants.iter().chain(&full).flatten().any(|v| !v.is_finite()) {
            return Err("a sparse value is not finite".into());
        }
        Ok(Self {
            resolution,
            cells_per_axis: Divisor::new(resolution),
            bricks_per_axis: resolution.div_ceil(BRICK_EDGE),
            tolerance,
            slots,
            constants,
            full,
        })
    }

    /// The stored parts: tolerance, slots, constants, full bricks.
    pub fn parts(&self) -> (f32, &[u32], &[[f32; 3]], &[[f32; 3]]) {
        (self.tolerance, &self.slots, &self.constants, &self.full)
    }

    /// Cells per axis of the grid.
    pub fn resolution(&self) -> u32 {
        self.resolution
    }

    /// Number of full bricks over all samples.
    pub fn full_brick_count(&self) -> usize {
        self.full.len() / BRICK_CELLS
    }

    /// The value of grid cell `cell` of light sample `sample`.
    #[inline(always)]
    fn read(&self, sample: usize, cell: u32) -> Vec3 {
        let (rest, x) = self.cells_per_axis.divide(cell);
        let (z, y) = self.cells_per_axis.divide(rest);
        let b = self.bricks_per_axis;
        let brick = (x >> 2) + b * ((y >> 2) + b * (z >> 2));
        let slot = self.slots[sample * (b * b * b) as usize + brick as usize];
        if slot & CONSTANT != 0 {
            Vec3::from(self.constants[(slot & !CONSTANT) as usize])
        } else {
            let within = (x & 3) | ((y & 3) << 2) | ((z & 3) << 4);
            Vec3::from(self.full[slot as usize * BRICK_CELLS + within as usize])
        }
    }

    fn cells_per_sample(&self) -> usize {
        (self.resolution as usize).pow(3)
    }
}

impl CellStorage for SparseBricks {
    fn cell_count(&self) -> usize {
        self.slots.len() / Self::bricks_per_sample(self.resolution) * self.cells_per_sample()
    }

    fn memory_bytes(&self) -> usize {
        self.slots.len() * 4 + (self.constants.len() + self.full.len()) * 12
    }

    fn value(&self, index: usize) -> [f32; 3] {
        let cells = self.cells_per_sample();
        self.read(index / cells, (index % cells) as u32).to_array()
    }

    #[inline]
    fn weighted_sum(&self, sample: usize, _first: usize, weights: &CellWeights) -> Vec3 {
        weights.iter().map(|(cell, w)| self.read(sample, cell) * w).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_divisor_is_exact() {
        for d in [2u32, 3, 4, 7, 48, 64, 100, 127, 128, 255, 256] {
            let divisor = Divisor::new(d);
            for n in (0..70_000u32).chain([u32::MAX, u32::MAX - 1, 1 << 24, (1 << 24) - 1]) {
                assert_eq!(divisor.divide(n), (n / d, n % d), "{n} / {d}");
            }
        }
    }

    #[test]
    fn every_cell_reads_back_within_the_tolerance() {
        // A smooth blob plus a sharp spot, on a grid that is not a multiple of 4.
        let n = 30u32;
        let values: Vec<[f32; 3]> = (0..n.pow(3))
            .map(|i| {
                let (x, y, z) = ((i % n) as f32, ((i / n) % n) as f32, (i / (n * n)) as f32);
                let blob = (-((x - 12.0).powi(2) + (y - 15.0).powi(2) + (z - 9.0).powi(2)) / 40.0).exp();
                let spot = if (x, y, z) == (20.0, 20.0, 20.0) { 5.0 } else { 0.0 };
                [blob + spot, 0.5 * blob, spot]
            })
            .collect();
        let peak = 5.0f32 + 1.0;
        let mut smallest = usize::MAX;
        for tolerance in [0.0, 0.001, 0.01, 0.1] {
            let table = SparseBricks::from_samples(
                n,
                tolerance,
                vec![SparseSample::default(), SparseSample::from_dense(n, &values, tolerance)],
            );
            let cells = values.len();
            assert_eq!(table.cell_count(), 2 * cells);
            for (i, v) in values.iter().enumerate() {
                let back = table.value(cells + i);
                for c in 0..3 {
                    assert!(
                        (back[c] - v[c]).abs() <= tolerance * peak * 1.0001,
                        "tolerance {tolerance}: {back:?} vs {v:?}"
                    );
                }
                assert_eq!(table.value(i), [0.0; 3], "the unbaked sample reads zero");
            }
            let parts = table.parts();
            let rebuilt = SparseBricks::from_parts(n, parts.0, parts.1.to_vec(), parts.2.to_vec(), parts.3.to_vec())
                .expect("its own parts are valid");
            assert_eq!(rebuilt, table);
            // The unbaked sample costs its slots only; a coarser tolerance costs less.
            if tolerance >= 0.01 {
                assert!(table.memory_bytes() * 2 < cells * 12, "{} bytes", table.memory_bytes());
            }
            assert!(
                table.memory_bytes() <= smallest,
                "{tolerance}: {}",
                table.memory_bytes()
            );
            smallest = table.memory_bytes();
        }
    }

    #[test]
    fn parts_that_name_missing_values_are_refused() {
        let bricks = SparseBricks::bricks_per_sample(8);
        let zero = vec![[0.0; 3]];
        assert!(SparseBricks::from_parts(8, 0.01, vec![ZERO_SLOT; bricks], zero.clone(), Vec::new()).is_ok());
        assert!(SparseBricks::from_parts(8, 0.01, vec![0; bricks], zero.clone(), Vec::new()).is_err());
        assert!(SparseBricks::from_parts(8, 0.01, vec![CONSTANT | 1; bricks], zero.clone(), Vec::new()).is_err());
        assert!(SparseBricks::from_parts(8, 0.01, vec![ZERO_SLOT; bricks - 1], zero.clone(), Vec::new()).is_err());
        assert!(SparseBricks::from_parts(8, 2.0, vec![ZERO_SLOT; bricks], zero, Vec::new()).is_err());
        assert!(SparseBricks::from_parts(8, 0.01, vec![ZERO_SLOT; bricks], vec![[f32::NAN; 3]], Vec::new()).is_err());
    }
}
