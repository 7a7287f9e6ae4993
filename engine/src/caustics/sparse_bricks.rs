//! Multi-resolution storage of a grid volume (paper sec. 4.3 and fig. 11, its
//! "multi-resolution" data). The grid's cells are grouped in 4 x 4 x 4 bricks. Per
//! light sample, a brick whose values vary by more than twice the tolerance keeps its 64
//! values; every other brick keeps one constant, the middle of its range, written into
//! its 4-byte slot as three signed 10-bit square-root codes against the sample's peak
//! (`c |c| peak / 511^2`). Every cell of a constant brick reads back within
//! `tolerance * peak + peak (sqrt(|v| / peak) / 511 + 1 / (2 * 511^2))` of its dense value
//! (`peak`: the sample's largest |channel|), a full brick's within its own rounding
//! below. Most of a caustic volume is dark or smooth (a glass ball's reflections light
//! it dimly throughout), and such a brick costs its 4-byte slot instead of 768 bytes.
//!
//! A full brick's cells are 32-bit floats, or (block compression, beyond the paper)
//! 8-bit square-root codes against the brick's own peak `P`: `code^2 P / 255^2`, or for
//! the signed vectors of directional storage `c |c| P / 127^2`. A cell then reads back
//! within `tolerance * peak` plus the rounding, `P (sqrt(|v| / P) / L + 1 / (2 L^2))`
//! with `L` = 255 (vectors: 127), at a quarter of the memory.
//!
//! Three levels: regions of 4^3 bricks (16^3 cells), bricks, cells. A region none of
//! whose bricks is full and whose range is within twice the tolerance keeps one constant
//! in its 4-byte entry; any other region points at a block of 64 brick slots. A lookup
//! reads at most the region entry, a brick slot and a cell. Refining below the baked
//! grid's cell size (issue 5's focal-spot refinement) is not done: the finest level is
//! the bake's grid.

use glam::Vec3;

use super::cell_table::CellStorage;
use super::layout::CellWeights;

/// The finest grid bricks take (cells per axis); full tables stop at 256.
pub(crate) const MAX_BRICK_RESOLUTION: u32 = 512;
/// Cells along a brick's edge.
pub(crate) const BRICK_EDGE: u32 = 4;
/// Cells in a brick.
pub(crate) const BRICK_CELLS: usize = 64;
/// The largest tolerance (a fraction of the peak) a bake may grow to for its budget.
pub(crate) const MAX_TOLERANCE: f32 = 0.5;
/// Bricks along a region's edge (a region is 16^3 cells), and bricks in a region.
const REGION_EDGE: u32 = 4;
const REGION_BRICKS: usize = 64;
/// Set in a slot that holds a constant rather than the number of a full brick.
const CONSTANT: u32 = 1 << 31;
/// Largest magnitude of a constant's 10-bit code, and the offset that stores it unsigned.
const CONSTANT_LEVELS: f32 = 511.0;
const CONSTANT_OFFSET: u32 = 512;
/// The slot of a brick that is zero throughout.
const ZERO_SLOT: u32 = CONSTANT | CONSTANT_OFFSET | (CONSTANT_OFFSET << 10) | (CONSTANT_OFFSET << 20);

/// The slot of constant `value` against the sample's `peak`.
fn constant_slot(value: Vec3, peak: f32) -> u32 {
    let code = |x: f32| {
        let magnitude = if peak > 0.0 { (x.abs() / peak).sqrt() } else { 0.0 };
        let c = (CONSTANT_LEVELS * magnitude).round().min(CONSTANT_LEVELS).copysign(x) as i32;
        (c + CONSTANT_OFFSET as i32) as u32
    };
    CONSTANT | code(value.x) | (code(value.y) << 10) | (code(value.z) << 20)
}

/// The value of a constant slot against the sample's `peak`.
#[inline(always)]
fn constant_value(slot: u32, peak: f32) -> Vec3 {
    let field = |shift: u32| ((slot >> shift) & 1023) as f32 - CONSTANT_OFFSET as f32;
    let c = Vec3::new(field(0), field(10), field(20));
    c * c.abs() * (peak / (CONSTANT_LEVELS * CONSTANT_LEVELS))
}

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
    /// Per region of 4^3 bricks: `CONSTANT |` its constant's codes, or the number of
    /// its block of 64 brick slots.
    regions: Vec<u32>,
    /// Blocks of 64 brick slots: the number of a full brick, or `CONSTANT |` its
    /// constant's codes.
    slots: Vec<u32>,
    /// The largest |channel| of the sample, which the constants' codes scale.
    peak: f32,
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

/// Regions (of 4^3 bricks) along each axis of a `resolution^3` grid.
fn regions_per_axis(resolution: u32) -> u32 {
    resolution.div_ceil(BRICK_EDGE * REGION_EDGE)
}

impl SparseSample {
    /// The bricks of one light sample's dense grid values (`resolution^3`, x fastest).
    pub fn from_dense(resolution: u32, values: &[[f32; 3]], tolerance: f32) -> Self {
        let full = Self::varying_bricks(resolution, values, tolerance);
        Self::with_full_bricks(resolution, values, &full, tolerance)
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
    /// middle of their range elsewhere; a region of 4^3 bricks none of which is full
    /// and whose range is within twice `tolerance` times the peak keeps one constant.
    pub fn with_full_bricks(resolution: u32, values: &[[f32; 3]], full: &[bool], tolerance: f32) -> Self {
        let peak = values.iter().flatten().fold(0.0f32, |m, &v| m.max(v.abs()));
        let mut sample = Self {
            regions: Vec::new(),
            slots: Vec::new(),
            peak,
            full: Vec::new(),
        };
        let mut cells = [[0.0f32; 3]; BRICK_CELLS];
        let mut brick_slots = Vec::with_capacity(full.len());
        let mut ranges = Vec::with_capacity(full.len());
        for (brick, &keep) in bricks(resolution).zip(full) {
            let (low, high) = gather(values, resolution as usize, brick, &mut cells);
            brick_slots.push(if keep {
                sample.full.extend_from_slice(&cells);
                (sample.full.len() / BRICK_CELLS - 1) as u32
            } else {
                constant_slot((low + high) * 0.5, peak)
            });
            ranges.push((low, high));
        }
        let bricks_axis = resolution.div_ceil(BRICK_EDGE) as usize;
        let regions_axis = regions_per_axis(resolution) as usize;
        for region in 0..regions_axis.pow(3) {
            let origin = [
                region % regions_axis * 4,
                region / regions_axis % regions_axis * 4,
                region / (regions_axis * regions_axis) * 4,
            ];
            // The region's 64 bricks (None beyond the grid), x fastest.
            let members: Vec<Option<usize>> = (0..REGION_BRICKS)
                .map(|k| {
                    let b = [origin[0] + (k & 3), origin[1] + ((k >> 2) & 3), origin[2] + (k >> 4)];
                    (b.iter().all(|&c| c < bricks_axis)).then(|| b[0] + bricks_axis * (b[1] + bricks_axis * b[2]))
                })
                .collect();
            let (mut low, mut high) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            let mut any_full = false;
            for &b in members.iter().flatten() {
                any_full |= full[b];
                low = low.min(ranges[b].0);
                high = high.max(ranges[b].1);
            }
            if !any_full && (high - low).max_element() <= 2.0 * tolerance * peak {
                sample.regions.push(constant_slot((low + high) * 0.5, peak));
            } else {
                sample.regions.push((sample.slots.len() / REGION_BRICKS) as u32);
                sample
                    .slots
                    .extend(members.iter().map(|b| b.map_or(ZERO_SLOT, |b| brick_slots[b])));
            }
        }
        sample
    }

    /// Bytes the sample's bricks take in memory (`eight_bit`: full bricks as codes).
    pub fn memory_bytes(&self, eight_bit: bool) -> usize {
        let per_brick = if eight_bit {
            4 + BRICK_CELLS * 3
        } else {
            BRICK_CELLS * 12
        };
        (self.regions.len() + self.slots.len() + 1) * 4 + self.full.len() / BRICK_CELLS * per_brick
    }

    /// Bricks of one sample's values (and, for directional storage, vectors) at
    /// `tolerance`, or, when that does not fit `budget` bytes, at the smallest larger
    /// tolerance that does (found by bisection to within 10%; at most 0.5). Returns the
    /// bricks and the tolerance they keep.
    pub fn within_budget(
        resolution: u32,
        values: &[[f32; 3]],
        vectors: Option<&[[f32; 3]]>,
        tolerance: f32,
        budget: Option<usize>,
        eight_bit: bool,
    ) -> (Self, Option<Self>, f32) {
        let build = |tolerance: f32| match vectors {
            Some(vectors) => {
                let (values, vectors) = Self::pair_from_dense(resolution, values, vectors, tolerance);
                (values, Some(vectors))
            }
            None => (Self::from_dense(resolution, values, tolerance), None),
        };
        let fits = |bricks: &(Self, Option<Self>)| {
            let bytes = bricks.0.memory_bytes(eight_bit) + bricks.1.as_ref().map_or(0, |v| v.memory_bytes(eight_bit));
            budget.is_none_or(|budget| bytes <= budget)
        };
        let first = build(tolerance);
        if fits(&first) {
            return (first.0, first.1, tolerance);
        }
        // Grow fourfold until it fits, then bisect (geometrically) between the last
        // tolerance that did not fit and the first that did.
        let (mut low, mut high) = (tolerance.max(1e-6), tolerance.max(1e-6));
        let mut fitting = loop {
            high = (high * 4.0).min(MAX_TOLERANCE);
            let bricks = build(high);
            if fits(&bricks) || high >= MAX_TOLERANCE {
                break bricks;
            }
            low = high;
        };
        while high > low * 1.1 {
            let middle = (low * high).sqrt();
            let bricks = build(middle);
            if fits(&bricks) {
                (high, fitting) = (middle, bricks);
            } else {
                low = middle;
            }
        }
        (fitting.0, fitting.1, high)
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
            Self::with_full_bricks(resolution, values, &full, tolerance),
            Self::with_full_bricks(resolution, vectors, &full, tolerance),
        )
    }
}

/// The cells of the full bricks, 64 per brick (x fastest within the brick).
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum BrickCells {
    /// 12 bytes per cell.
    F32(Vec<[f32; 3]>),
    /// 3 bytes per cell and 4 per brick.
    Codes {
        /// Per full brick, its largest |value| (finite, >= 0).
        peaks: Vec<f32>,
        /// Per cell, square-root codes against its brick's peak.
        codes: Vec<[u8; 3]>,
        /// Two's complement codes of signed values (vectors), else unsigned.
        signed: bool,
    },
}

/// `1 / 255^2` and `1 / 127^2`: a squared code's share of the peak.
const UNSIGNED_SCALE: f32 = 1.0 / 65025.0;
const SIGNED_SCALE: f32 = 1.0 / 16129.0;

impl BrickCells {
    /// Number of cells.
    pub fn len(&self) -> usize {
        match self {
            Self::F32(cells) => cells.len(),
            Self::Codes { codes, .. } => codes.len(),
        }
    }

    /// Bytes in memory.
    fn memory_bytes(&self) -> usize {
        match self {
            Self::F32(cells) => cells.len() * 12,
            Self::Codes { peaks, codes, .. } => peaks.len() * 4 + codes.len() * 3,
        }
    }

    /// Cell `index`.
    #[inline(always)]
    fn get(&self, index: usize) -> Vec3 {
        match self {
            Self::F32(cells) => Vec3::from(cells[index]),
            Self::Codes { peaks, codes, signed } => {
                let peak = peaks[index / BRICK_CELLS];
                let code = codes[index];
                if *signed {
                    let c = Vec3::new(
                        f32::from(code[0] as i8),
                        f32::from(code[1] as i8),
                        f32::from(code[2] as i8),
                    );
                    c * c.abs() * (peak * SIGNED_SCALE)
                } else {
                    let c = Vec3::new(f32::from(code[0]), f32::from(code[1]), f32::from(code[2]));
                    c * c * (peak * UNSIGNED_SCALE)
                }
            }
        }
    }

    /// The same cells as 8-bit codes (signed for values of either sign).
    fn to_codes(&self, signed: bool) -> Self {
        let cells: Vec<Vec3> = (0..self.len()).map(|i| self.get(i)).collect();
        let peaks: Vec<f32> = cells
            .chunks(BRICK_CELLS)
            .map(|brick| brick.iter().fold(0.0f32, |m, v| m.max(v.abs().max_element())))
            .collect();
        let levels = if signed { 127.0 } else { 255.0 };
        let codes = cells
            .chunks(BRICK_CELLS)
            .zip(&peaks)
            .flat_map(|(brick, &peak)| {
                brick.iter().map(move |v| {
                    v.to_array().map(|x| {
                        let magnitude = if peak > 0.0 { (x.abs() / peak).sqrt() } else { 0.0 };
                        let code = (levels * magnitude).round().min(levels);
                        if signed {
                            (code.copysign(x) as i8) as u8
                        } else {
                            code as u8
                        }
                    })
                })
            })
            .collect();
        Self::Codes { peaks, codes, signed }
    }
}

/// A grid volume's values for all light samples in constant and full bricks.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SparseBricks {
    resolution: u32,
    cells_per_axis: Divisor,
    regions_per_axis: u32,
    /// Largest error of a cell, as a fraction of its sample's peak.
    tolerance: f32,
    /// `samples * regions` entries, sample-major: a constant, or a block of slots.
    regions: Vec<u32>,
    /// Blocks of 64 brick slots (x fastest within the region).
    slots: Vec<u32>,
    /// Per sample, the peak its constants' codes scale (finite, >= 0).
    peaks: Vec<f32>,
    /// Full bricks of all samples.
    full: BrickCells,
}

impl SparseBricks {
    /// Regions per light sample of a grid of `resolution^3` cells.
    pub fn regions_per_sample(resolution: u32) -> usize {
        (regions_per_axis(resolution) as usize).pow(3)
    }

    /// Puts per-sample bricks together, in light-sample order. A default
    /// [`SparseSample`] stands for a sample not baked yet (zero throughout).
    pub fn from_samples(resolution: u32, tolerance: f32, samples: Vec<SparseSample>) -> Self {
        let regions = Self::regions_per_sample(resolution);
        let mut table = Self {
            resolution,
            cells_per_axis: Divisor::new(resolution),
            regions_per_axis: regions_per_axis(resolution),
            tolerance,
            regions: Vec::with_capacity(samples.len() * regions),
            slots: Vec::new(),
            peaks: Vec::with_capacity(samples.len()),
            full: BrickCells::F32(Vec::new()),
        };
        let mut full = Vec::new();
        // Block and brick numbers are per sample: offset them by what came before.
        let renumber = |entry: u32, base: usize| {
            if entry & CONSTANT != 0 {
                entry
            } else {
                entry + base as u32
            }
        };
        for sample in samples {
            if sample.regions.len() != regions {
                table.regions.extend(std::iter::repeat_n(ZERO_SLOT, regions));
                table.peaks.push(0.0);
                continue;
            }
            let (block_base, full_base) = (table.slots.len() / REGION_BRICKS, full.len() / BRICK_CELLS);
            table
                .regions
                .extend(sample.regions.iter().map(|&r| renumber(r, block_base)));
            table.slots.extend(sample.slots.iter().map(|&s| renumber(s, full_base)));
            table.peaks.push(sample.peak);
            full.extend_from_slice(&sample.full);
        }
        table.full = BrickCells::F32(full);
        table
    }

    /// The same bricks with their cells in 8-bit codes against each brick's peak
    /// (`signed` for vectors).
    pub fn with_codes(mut self, signed: bool) -> Self {
        self.full = self.full.to_codes(signed);
        self
    }

    /// A table from its stored parts; checks that every entry names a stored block or
    /// brick.
    pub fn from_parts(
        resolution: u32,
        tolerance: f32,
        regions: Vec<u32>,
        slots: Vec<u32>,
        peaks: Vec<f32>,
        full: BrickCells,
    ) -> Result<Self, String> {
        if !(2..=MAX_BRICK_RESOLUTION).contains(&resolution) {
            return Err(format!("a sparse grid of {resolution} cells per axis"));
        }
        if !(tolerance.is_finite() && (0.0..=0.5).contains(&tolerance)) {
            return Err(format!("sparse tolerance {tolerance} outside 0 to 0.5"));
        }
        if !slots.len().is_multiple_of(REGION_BRICKS) || !full.len().is_multiple_of(BRICK_CELLS) {
            return Err("the sparse slots or full bricks are cut short".into());
        }
        if peaks.len() * Self::regions_per_sample(resolution) != regions.len() {
            return Err(format!("{} sparse peaks for {} regions", peaks.len(), regions.len()));
        }
        let dangling = |entries: &[u32], stored: usize| {
            entries
                .iter()
                .copied()
                .find(|&e| e & CONSTANT == 0 && e as usize >= stored)
        };
        if let Some(bad) = dangling(&regions, slots.len() / REGION_BRICKS) {
            return Err(format!("sparse region {bad:#x} names no stored block"));
        }
        if let Some(bad) = dangling(&slots, full.len() / BRICK_CELLS) {
            return Err(format!("sparse slot {bad:#x} names no stored brick"));
        }
        let finite = match &full {
            BrickCells::F32(cells) => cells.iter().flatten().all(|v| v.is_finite()),
            BrickCells::Codes { peaks, codes, .. } => {
                peaks.len() * BRICK_CELLS == codes.len() && peaks.iter().all(|p| p.is_finite() && *p >= 0.0)
            }
        };
        if !finite || peaks.iter().any(|p| !p.is_finite() || *p < 0.0) {
            return Err("a sparse value or brick peak is not finite (or the peaks do not match the bricks)".into());
        }
        Ok(Self {
            resolution,
            cells_per_axis: Divisor::new(resolution),
            regions_per_axis: regions_per_axis(resolution),
            tolerance,
            regions,
            slots,
            peaks,
            full,
        })
    }

    /// The stored parts: tolerance, regions, slots, per-sample peaks, full bricks.
    pub fn parts(&self) -> (f32, &[u32], &[u32], &[f32], &BrickCells) {
        (self.tolerance, &self.regions, &self.slots, &self.peaks, &self.full)
    }

    /// Whether the full bricks hold 8-bit codes.
    pub fn has_codes(&self) -> bool {
        matches!(self.full, BrickCells::Codes { .. })
    }

    /// Cells per axis of the grid.
    pub fn resolution(&self) -> u32 {
        self.resolution
    }

    /// Number of full bricks over all samples.
    pub fn full_brick_count(&self) -> usize {
        self.full.len() / BRICK_CELLS
    }

    /// The grid coordinates of cell `cell`.
    #[inline(always)]
    fn coordinates(&self, cell: u32) -> [u32; 3] {
        let (rest, x) = self.cells_per_axis.divide(cell);
        let (z, y) = self.cells_per_axis.divide(rest);
        [x, y, z]
    }

    /// What holds cell `[x, y, z]` of light sample `sample`: a constant (a region's or
    /// a brick's, both `CONSTANT |` codes) or the number of a full brick.
    #[inline(always)]
    fn slot(&self, sample: usize, [x, y, z]: [u32; 3]) -> u32 {
        let r = self.regions_per_axis;
        let region = (x >> 4) + r * ((y >> 4) + r * (z >> 4));
        let entry = self.regions[sample * (r * r * r) as usize + region as usize];
        if entry & CONSTANT != 0 {
            return entry;
        }
        let brick = ((x >> 2) & 3) | (((y >> 2) & 3) << 2) | (((z >> 2) & 3) << 4);
        self.slots[entry as usize * REGION_BRICKS + brick as usize]
    }

    /// The value of cell `[x, y, z]`, held by `slot`, of light sample `sample`.
    #[inline(always)]
    fn value_in(&self, slot: u32, sample: usize, [x, y, z]: [u32; 3]) -> Vec3 {
        if slot & CONSTANT != 0 {
            constant_value(slot, self.peaks[sample])
        } else {
            let within = (x & 3) | ((y & 3) << 2) | ((z & 3) << 4);
            self.full.get(slot as usize * BRICK_CELLS + within as usize)
        }
    }

    /// The value of grid cell `cell` of light sample `sample`.
    #[inline(always)]
    fn read(&self, sample: usize, cell: u32) -> Vec3 {
        let at = self.coordinates(cell);
        self.value_in(self.slot(sample, at), sample, at)
    }

    fn cells_per_sample(&self) -> usize {
        (self.resolution as usize).pow(3)
    }
}

impl CellStorage for SparseBricks {
    fn cell_count(&self) -> usize {
        self.regions.len() / Self::regions_per_sample(self.resolution) * self.cells_per_sample()
    }

    fn memory_bytes(&self) -> usize {
        (self.regions.len() + self.slots.len() + self.peaks.len()) * 4 + self.full.memory_bytes()
    }

    fn value(&self, index: usize) -> [f32; 3] {
        let cells = self.cells_per_sample();
        self.read(index / cells, (index % cells) as u32).to_array()
    }

    /// The eight cells of a trilinear read mostly share one or two bricks: each brick's
    /// slot is looked up once.
    #[inline]
    fn weighted_sum(&self, sample: usize, _first: usize, weights: &CellWeights) -> Vec3 {
        let mut sum = Vec3::ZERO;
        let (mut brick, mut slot) = (u32::MAX, 0);
        for (cell, w) in weights.iter() {
            let at = self.coordinates(cell);
            // Bricks per axis are at most 128: 8 bits each make a unique key.
            let key = (at[0] >> 2) | ((at[1] >> 2) << 8) | ((at[2] >> 2) << 16);
            if key != brick {
                (brick, slot) = (key, self.slot(sample, at));
            }
            sum += self.value_in(slot, sample, at) * w;
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_divisor_is_exact() {
        for d in [2u32, 3, 4, 7, 48, 64, 100, 127, 128, 255, 256, 511, 512] {
            let divisor = Divisor::new(d);
            for n in (0..70_000u32).chain([u32::MAX, u32::MAX - 1, 1 << 24, (1 << 24) - 1]) {
                assert_eq!(divisor.divide(n), (n / d, n % d), "{n} / {d}");
            }
        }
    }

    /// The table made again from its stored parts.
    fn rebuilt_from_parts(table: &SparseBricks) -> SparseBricks {
        let (tolerance, regions, slots, peaks, full) = table.parts();
        SparseBricks::from_parts(
            table.resolution(),
            tolerance,
            regions.to_vec(),
            slots.to_vec(),
            peaks.to_vec(),
            full.clone(),
        )
        .expect("its own parts are valid")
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
                    // The constants' 10-bit rounding comes on top of the tolerance.
                    let rounding = peak * ((v[c].abs() / peak).sqrt() / 511.0 + 1.0 / 511.0_f32.powi(2));
                    assert!(
                        (back[c] - v[c]).abs() <= tolerance * peak * 1.0001 + rounding,
                        "tolerance {tolerance}: {back:?} vs {v:?}"
                    );
                }
                assert_eq!(table.value(i), [0.0; 3], "the unbaked sample reads zero");
            }
            let rebuilt = rebuilt_from_parts(&table);
            assert_eq!(rebuilt, table);
            // 8-bit cells: within the tolerance plus the rounding against the brick's peak
            // (at most the sample's), signed codes as close for values of either sign.
            for signed in [false, true] {
                let coded = table.clone().with_codes(signed);
                let levels = if signed { 127.0 } else { 255.0 };
                for (i, v) in values.iter().enumerate() {
                    let (back, exact) = (coded.value(cells + i), table.value(cells + i));
                    for c in 0..3 {
                        let rounding = peak * ((exact[c].abs() / peak).sqrt() / levels + 0.5 / (levels * levels))
                            + peak * ((v[c].abs() / peak).sqrt() / 511.0 + 1.0 / 511.0_f32.powi(2));
                        assert!(
                            (back[c] - v[c]).abs() <= tolerance * peak * 1.0001 + rounding,
                            "8-bit, tolerance {tolerance}: {back:?} vs {v:?}"
                        );
                    }
                }
                assert!(coded.memory_bytes() <= table.memory_bytes());
                let rebuilt = rebuilt_from_parts(&coded);
                assert_eq!(rebuilt, coded);
            }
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
    fn signed_codes_keep_the_sign() {
        let cells: Vec<[f32; 3]> = (0..BRICK_CELLS).map(|i| [i as f32 - 32.0, -0.5, 0.0]).collect();
        let coded = BrickCells::F32(cells.clone()).to_codes(true);
        for (i, v) in cells.iter().enumerate() {
            let back = coded.get(i);
            for c in 0..3 {
                let rounding = 32.0 * ((v[c].abs() / 32.0).sqrt() / 127.0 + 0.5 / (127.0 * 127.0));
                assert!((back[c] - v[c]).abs() <= rounding, "{back} vs {v:?}");
                assert!(back[c] * v[c] >= 0.0, "{back} vs {v:?}");
            }
        }
    }

    #[test]
    fn uniform_regions_cost_one_entry() {
        // A 64^3 grid, dark but for one bright cell: one region holds a block of 64
        // slots and one full brick, the other 63 regions one entry each.
        let n = 64u32;
        let mut values = vec![[1e-4f32; 3]; (n as usize).pow(3)];
        values[5 + 64 * (40 + 64 * 20)] = [1.0, 2.0, 3.0];
        let table = SparseBricks::from_samples(n, 0.001, vec![SparseSample::from_dense(n, &values, 0.001)]);
        let (_, regions, slots, peaks, full) = table.parts();
        assert_eq!((regions.len(), slots.len(), peaks.len(), full.len()), (64, 64, 1, 64));
        assert_eq!(table.memory_bytes(), (64 + 64 + 1) * 4 + 64 * 12);
        assert_eq!(table.value(5 + 64 * (40 + 64 * 20)), [1.0, 2.0, 3.0]);
        let dark = Vec3::from(table.value(0));
        assert!((dark - Vec3::splat(1e-4)).abs().max_element() <= 0.001 * 3.0 + 3.0 * (1e-4f32 / 3.0).sqrt() / 511.0);
    }

    #[test]
    fn constants_in_slots_round_trip_within_their_rounding() {
        let peak = 6.0;
        for value in [[0.0, 0.0, 0.0], [6.0, -6.0, 0.001], [1e-4, 0.3, -2.5]] {
            let back = constant_value(constant_slot(Vec3::from(value), peak), peak);
            for c in 0..3 {
                let rounding = peak * ((value[c].abs() / peak).sqrt() / CONSTANT_LEVELS + 0.5 / (511.0 * 511.0));
                assert!((back[c] - value[c]).abs() <= rounding, "{back} vs {value:?}");
            }
        }
        assert_eq!(constant_slot(Vec3::ZERO, peak), ZERO_SLOT);
        assert_eq!(constant_value(ZERO_SLOT, peak), Vec3::ZERO);
    }

    #[test]
    fn parts_that_name_missing_blocks_or_bricks_are_refused() {
        let regions = SparseBricks::regions_per_sample(40);
        let parts = |regions: Vec<u32>, slots: Vec<u32>, peaks: Vec<f32>, tolerance: f32| {
            SparseBricks::from_parts(40, tolerance, regions, slots, peaks, BrickCells::F32(Vec::new()))
        };
        let block = vec![ZERO_SLOT; REGION_BRICKS];
        assert!(parts(vec![ZERO_SLOT; regions], Vec::new(), vec![1.0], 0.01).is_ok());
        assert!(parts(vec![0; regions], block.clone(), vec![1.0], 0.01).is_ok());
        assert!(
            parts(vec![1; regions], block.clone(), vec![1.0], 0.01).is_err(),
            "no block 1"
        );
        assert!(
            parts(vec![0; regions], vec![0; REGION_BRICKS], vec![1.0], 0.01).is_err(),
            "no full brick 0"
        );
        assert!(
            parts(vec![0; regions], vec![ZERO_SLOT; 10], vec![1.0], 0.01).is_err(),
            "a block cut short"
        );
        assert!(
            parts(vec![ZERO_SLOT; regions - 1], Vec::new(), vec![1.0], 0.01).is_err(),
            "cut short"
        );
        assert!(
            parts(vec![ZERO_SLOT; regions], Vec::new(), vec![1.0, 1.0], 0.01).is_err(),
            "a peak too many"
        );
        assert!(
            parts(vec![ZERO_SLOT; regions], Vec::new(), vec![1.0], 2.0).is_err(),
            "tolerance"
        );
        assert!(
            parts(vec![ZERO_SLOT; regions], Vec::new(), vec![f32::NAN], 0.01).is_err(),
            "NaN peak"
        );
        let coded = BrickCells::Codes {
            peaks: vec![1.0],
            codes: vec![[0; 3]; 10],
            signed: false,
        };
        assert!(SparseBricks::from_parts(40, 0.01, vec![ZERO_SLOT; regions], Vec::new(), vec![1.0], coded).is_err());
    }
}
