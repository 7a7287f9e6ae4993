//! Multi-resolution storage of a grid volume (paper sec. 4.3 and fig. 11, its
//! "multi-resolution" data). The grid's cells are grouped in 4 x 4 x 4 bricks and the
//! bricks in regions of 4 x 4 x 4 bricks (16^3 cells). Per light sample, a region or a
//! brick where the light is smooth keeps only its eight corner nodes and reads its cells
//! by trilinear interpolation between them; a node is the mean of the 2 x 2 x 2 cells
//! around it, so neighbouring blocks share their nodes and the light stays continuous
//! across them (constant blocks show as steps where a faint caustic fades). A block
//! whose nodes are all equal keeps the one value in its 4-byte entry. The region nodes
//! of a sample are one grid, one node per 16 cells along each axis, stored once if any
//! region is smooth. A region that is not smooth keeps 64 brick slots, and, when any of
//! its bricks is smooth, the 5^3 nodes of its bricks (shared by them). Only a brick
//! where neither level fits keeps its 64 cells.
//!
//! Nodes are 10-bit square-root codes against the sample's peak, three to a `u32`
//! (`c |c| peak / 511^2`). A block is kept smooth when every cell of it reads back,
//! with those codes, within `tolerance * peak` of its dense value (`peak`: the sample's
//! largest |channel|); that is the representation's guarantee. Most of a caustic volume
//! is dark or smooth (a glass ball's reflections light it dimly throughout): a smooth
//! region costs its 4-byte entry and a share of the node grid instead of 48 kB.
//!
//! A full brick's cells are 32-bit floats, or (block compression, beyond the paper)
//! 8-bit square-root codes against the brick's own peak `P`: `code^2 P / 255^2`, or for
//! the signed vectors of directional storage `c |c| P / 127^2`. A cell then reads back
//! within the tolerance plus the rounding, `P (sqrt(|v| / P) / L + 1 / (2 L^2))` with
//! `L` = 255 (vectors: 127), at a quarter of the memory.
//!
//! A lookup reads the region entry, at most a brick slot, and a cell or eight nodes.
//! Refining below the baked grid's cell size is not done here: the finest level is the
//! bake's grid (the adaptive grid, `adaptive/`, refines below it).

use glam::Vec3;
use rayon::prelude::*;

use super::budget::smallest_fitting;
use super::cell_table::{CellStorage, square_root_code};
use super::layout::CellWeights;

/// The finest grid bricks take (cells per axis); full tables stop at 256.
pub(crate) const MAX_BRICK_RESOLUTION: u32 = 512;
/// Cells along a brick's edge.
pub(crate) const BRICK_EDGE: u32 = 4;
/// Cells in a brick.
pub(crate) const BRICK_CELLS: usize = 64;
/// Bricks along a region's edge (a region is 16^3 cells), and bricks in a region.
const REGION_EDGE: u32 = 4;
const REGION_BRICKS: usize = 64;
/// Nodes of the bricks of one region, 5 per axis.
const BLOCK_NODES: usize = 125;
/// log2 of the cells along the edge of a brick and of a region.
const BRICK_SHIFT: u32 = 2;
const REGION_SHIFT: u32 = 4;
/// Set in an entry or slot that holds a constant rather than a number.
const CONSTANT: u32 = 1 << 31;
/// Set in an entry or slot that names eight corner nodes (a smooth block).
const LINEAR: u32 = 1 << 30;
/// The number under the flags: of a block of slots, a full brick or a set of nodes.
const INDEX: u32 = LINEAR - 1;
/// Largest magnitude of a node's 10-bit code, and the offset that stores it unsigned.
const CONSTANT_LEVELS: f32 = 511.0;
const CONSTANT_OFFSET: u32 = 512;
/// The slot of a brick that is zero throughout.
const ZERO_SLOT: u32 = CONSTANT | CONSTANT_OFFSET | (CONSTANT_OFFSET << 10) | (CONSTANT_OFFSET << 20);

/// The code of constant `value` against the sample's `peak` (a slot or node).
fn constant_slot(value: Vec3, peak: f32) -> u32 {
    let code = |x: f32| {
        let magnitude = if peak > 0.0 {
            square_root_code(x.abs() / peak, CONSTANT_LEVELS)
        } else {
            0.0
        };
        let c = magnitude.copysign(x) as i32;
        (c + CONSTANT_OFFSET as i32) as u32
    };
    CONSTANT | code(value.x) | (code(value.y) << 10) | (code(value.z) << 20)
}

/// The value of a constant code against the sample's `peak`.
#[inline(always)]
fn constant_value(slot: u32, peak: f32) -> Vec3 {
    let field = |shift: u32| ((slot >> shift) & 1023) as f32 - CONSTANT_OFFSET as f32;
    let c = Vec3::new(field(0), field(10), field(20));
    c * c.abs() * (peak / (CONSTANT_LEVELS * CONSTANT_LEVELS))
}

/// Trilinear interpolation between eight corners (corner `dx | dy << 1 | dz << 2`) at
/// `f` in the unit cube; equal corners give their value exactly.
#[inline(always)]
fn trilinear(corners: &[Vec3; 8], f: Vec3) -> Vec3 {
    let y0 = corners[0]
        .lerp(corners[1], f.x)
        .lerp(corners[2].lerp(corners[3], f.x), f.y);
    let y1 = corners[4]
        .lerp(corners[5], f.x)
        .lerp(corners[6].lerp(corners[7], f.x), f.y);
    y0.lerp(y1, f.z)
}

/// Where the centre of cell `at` lies in its block of `2^shift` cells, in the unit cube.
#[inline(always)]
fn within_block(at: [u32; 3], shift: u32) -> Vec3 {
    let mask = (1 << shift) - 1;
    let scale = 1.0 / (1 << shift) as f32;
    Vec3::new(
        ((at[0] & mask) as f32 + 0.5) * scale,
        ((at[1] & mask) as f32 + 0.5) * scale,
        ((at[2] & mask) as f32 + 0.5) * scale,
    )
}

/// Exact division of any `u32` by a fixed divisor with one 64 x 64-bit multiply
/// (Lemire, Kaser and Kurz 2019, "Faster remainder by direct computation"): the grid's
/// cell index is split into coordinates per read without a hardware division.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Divisor {
    multiplier: u64,
    divisor: u32,
}

impl Divisor {
    /// `divisor` must be at least 2.
    pub(crate) fn new(divisor: u32) -> Self {
        Self {
            multiplier: u64::MAX / u64::from(divisor.max(2)) + 1,
            divisor: divisor.max(2),
        }
    }

    /// `(n / divisor, n % divisor)`.
    #[inline(always)]
    pub(crate) fn divide(self, n: u32) -> (u32, u32) {
        let quotient = ((u128::from(self.multiplier) * u128::from(n)) >> 64) as u32;
        (quotient, n - quotient * self.divisor)
    }
}

/// One light sample's bricks, before they are put together with the others.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct SparseSample {
    /// Per region: `CONSTANT |` its constant's codes, `LINEAR |` where the sample's grid
    /// of region nodes starts in `nodes`, or the number of its block of 64 brick slots.
    regions: Vec<u32>,
    /// Blocks of 64 brick slots: `CONSTANT |` codes, `LINEAR |` where the 5^3 nodes
    /// of the region's bricks start in `nodes`, or the number of a full brick.
    slots: Vec<u32>,
    /// Node codes: the grid of region nodes (`(regions per axis + 1)^3`) if a region is
    /// smooth, and 125 per block with smooth bricks.
    nodes: Vec<u32>,
    /// The largest |channel| of the sample, which the codes scale.
    peak: f32,
    /// Full bricks, 64 values each.
    full: Vec<[f32; 3]>,
}

/// The cells of brick `(bx, by, bz)` (zero beyond the grid, whose size need not be a
/// multiple of 4: those cells are never read).
fn gather(values: &[[f32; 3]], n: usize, brick: [usize; 3], cells: &mut [[f32; 3]; BRICK_CELLS]) {
    for (within, value) in cells.iter_mut().enumerate() {
        let (x, y, z) = (
            brick[0] * 4 + (within & 3),
            brick[1] * 4 + ((within >> 2) & 3),
            brick[2] * 4 + (within >> 4),
        );
        *value = if x < n && y < n && z < n {
            values[x + n * (y + n * z)]
        } else {
            [0.0; 3]
        };
    }
}

/// Regions (of 4^3 bricks) along each axis of a `resolution^3` grid.
fn regions_per_axis(resolution: u32) -> u32 {
    resolution.div_ceil(BRICK_EDGE * REGION_EDGE)
}

/// The corner nodes of one level (bricks or regions) of one sample: for blocks of
/// `2^shift` cells, `(blocks + 1)^3` codes, each the mean of the (up to) 2 x 2 x 2 cells
/// that touch the corner. A lone bright cell changes no node unless it touches a corner.
struct Nodes {
    per_axis: usize,
    codes: Vec<u32>,
}

impl Nodes {
    fn new(values: &[[f32; 3]], n: usize, shift: u32, peak: f32) -> Self {
        let per_axis = n.div_ceil(1 << shift) + 1;
        let codes = (0..per_axis.pow(3))
            .into_par_iter()
            .map(|node| {
                let corner = [
                    node % per_axis,
                    node / per_axis % per_axis,
                    node / (per_axis * per_axis),
                ]
                .map(|c| c << shift);
                let (mut sum, mut count) = (Vec3::ZERO, 0.0f32);
                for d in 0..8 {
                    let cell = [0, 1, 2].map(|axis| (corner[axis] + ((d >> axis) & 1)).wrapping_sub(1));
                    if cell.iter().all(|&c| c < n) {
                        sum += Vec3::from(values[cell[0] + n * (cell[1] + n * cell[2])]);
                        count += 1.0;
                    }
                }
                constant_slot(if count > 0.0 { sum / count } else { Vec3::ZERO }, peak)
            })
            .collect();
        Self { per_axis, codes }
    }

    /// The code of node `[x, y, z]` (zero beyond the grid's nodes).
    fn code(&self, [x, y, z]: [usize; 3]) -> u32 {
        let n = self.per_axis;
        if x < n && y < n && z < n {
            self.codes[x + n * (y + n * z)]
        } else {
            ZERO_SLOT
        }
    }

    /// The codes of the eight corners of block `block` (corner `dx | dy << 1 | dz << 2`).
    fn corners(&self, block: [usize; 3]) -> [u32; 8] {
        std::array::from_fn(|d| self.code([0, 1, 2].map(|axis| block[axis] + ((d >> axis) & 1))))
    }
}

/// The eight nodes as values against `peak`.
fn decoded(codes: &[u32; 8], peak: f32) -> [Vec3; 8] {
    codes.map(|code| constant_value(code, peak))
}

/// What smooth storage needs of one light sample's values: the nodes of both levels and,
/// per region and per brick, the smallest tolerance at which its nodes hold its cells.
pub(crate) struct SampleFit {
    peak: f32,
    resolution: u32,
    region_nodes: Nodes,
    brick_nodes: Nodes,
    region_need: Vec<f32>,
    brick_need: Vec<f32>,
}

impl SampleFit {
    /// The fit of one sample's dense grid values (`resolution^3`, x fastest).
    pub fn new(resolution: u32, values: &[[f32; 3]]) -> Self {
        let n = resolution as usize;
        let peak = values
            .par_iter()
            .map(|v| v.iter().fold(0.0f32, |m, c| m.max(c.abs())))
            .reduce(|| 0.0, f32::max);
        let region_nodes = Nodes::new(values, n, REGION_SHIFT, peak);
        let brick_nodes = Nodes::new(values, n, BRICK_SHIFT, peak);
        let bricks_axis = n.div_ceil(BRICK_EDGE as usize);
        let regions_axis = regions_per_axis(resolution) as usize;
        // Per brick: its own need and the need of its cells at the region level.
        let needs: Vec<(f32, f32)> = (0..bricks_axis.pow(3))
            .into_par_iter()
            .map(|b| {
                if peak <= 0.0 {
                    return (0.0, 0.0);
                }
                let brick = [
                    b % bricks_axis,
                    b / bricks_axis % bricks_axis,
                    b / (bricks_axis * bricks_axis),
                ];
                let region = brick.map(|c| c / REGION_EDGE as usize);
                let brick_corners = decoded(&brick_nodes.corners(brick), peak);
                let region_corners = decoded(&region_nodes.corners(region), peak);
                let (mut brick_need, mut region_need) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
                for within in 0..BRICK_CELLS {
                    let at = [within & 3, (within >> 2) & 3, within >> 4].map(|c| c as u32);
                    let cell = [0, 1, 2].map(|axis| brick[axis] as u32 * BRICK_EDGE + at[axis]);
                    if cell.iter().any(|&c| c as usize >= n) {
                        continue;
                    }
                    let v = Vec3::from(values[cell[0] as usize + n * (cell[1] as usize + n * cell[2] as usize)]);
                    let need = |corners: &[Vec3; 8], shift: u32| {
                        (v - trilinear(corners, within_block(cell, shift))).abs().max_element() / peak
                    };
                    brick_need = brick_need.max(need(&brick_corners, BRICK_SHIFT));
                    region_need = region_need.max(need(&region_corners, REGION_SHIFT));
                }
                (brick_need, region_need)
            })
            .collect();
        let mut region_need = vec![f32::NEG_INFINITY; regions_axis.pow(3)];
        for (b, &(_, need)) in needs.iter().enumerate() {
            let brick = [
                b % bricks_axis,
                b / bricks_axis % bricks_axis,
                b / (bricks_axis * bricks_axis),
            ];
            let [x, y, z] = brick.map(|c| c / REGION_EDGE as usize);
            let r = &mut region_need[x + regions_axis * (y + regions_axis * z)];
            *r = r.max(need);
        }
        Self {
            peak,
            resolution,
            region_nodes,
            brick_nodes,
            region_need,
            brick_need: needs.into_iter().map(|(need, _)| need).collect(),
        }
    }
}

/// Which regions are smooth and which bricks of the other regions are full, at
/// `tolerance`: shared by the values and vectors of directional storage, so that a
/// cell's light and direction come from the same level.
struct Levels {
    smooth_regions: Vec<bool>,
    full_bricks: Vec<bool>,
}

/// Whether any of the up to 26 neighbours of `at` in a `n^3` grid of flags is set.
fn any_neighbour(flags: &[bool], n: usize, at: [usize; 3]) -> bool {
    (0..27).filter(|&d| d != 13).any(|d| {
        let offset = [d % 3, d / 3 % 3, d / 9];
        let c = [0, 1, 2].map(|axis| (at[axis] + offset[axis]).wrapping_sub(1));
        c.iter().all(|&c| c < n) && flags[c[0] + n * (c[1] + n * c[2])]
    })
}

impl Levels {
    /// The levels at `tolerance`; blocks next to a full brick (or to a region with one)
    /// stay smooth only within `strict`, the tolerance asked for before a budget raised
    /// it: their nodes share cells with the bright neighbour, and a raised tolerance
    /// let them interpolate toward it, adding light around a focus.
    fn new(fits: &[&SampleFit], tolerance: f32, strict: f32) -> Self {
        let within = |need: &dyn Fn(&SampleFit) -> f32, limit: f32| fits.iter().all(|fit| need(fit) <= limit);
        let mut smooth_regions: Vec<bool> = (0..fits[0].region_need.len())
            .map(|r| within(&|fit| fit.region_need[r], tolerance))
            .collect();
        let mut full_bricks: Vec<bool> = (0..fits[0].brick_need.len())
            .map(|b| !within(&|fit| fit.brick_need[b], tolerance))
            .collect();
        if strict < tolerance {
            let resolution = fits[0].resolution;
            let bricks_axis = resolution.div_ceil(BRICK_EDGE) as usize;
            let regions_axis = regions_per_axis(resolution) as usize;
            let coordinates = |i: usize, n: usize| [i % n, i / n % n, i / (n * n)];
            // A brick counts as full only in a region that is not smooth.
            let held = |b: usize, smooth: &[bool]| {
                let [x, y, z] = coordinates(b, bricks_axis).map(|c| c / REGION_EDGE as usize);
                !smooth[x + regions_axis * (y + regions_axis * z)]
            };
            let full: Vec<bool> = (0..full_bricks.len())
                .map(|b| full_bricks[b] && held(b, &smooth_regions))
                .collect();
            let mut with_full = vec![false; smooth_regions.len()];
            for b in (0..full.len()).filter(|&b| full[b]) {
                let [x, y, z] = coordinates(b, bricks_axis).map(|c| c / REGION_EDGE as usize);
                with_full[x + regions_axis * (y + regions_axis * z)] = true;
            }
            for (r, smooth) in smooth_regions.iter_mut().enumerate() {
                *smooth = *smooth
                    && (within(&|fit| fit.region_need[r], strict)
                        || !any_neighbour(&with_full, regions_axis, coordinates(r, regions_axis)));
            }
            for (b, full_brick) in full_bricks.iter_mut().enumerate() {
                *full_brick = *full_brick
                    || (!within(&|fit| fit.brick_need[b], strict)
                        && any_neighbour(&full, bricks_axis, coordinates(b, bricks_axis)));
            }
        }
        Self {
            smooth_regions,
            full_bricks,
        }
    }
}

impl SparseSample {
    /// The bricks of one light sample's dense grid values (`resolution^3`, x fastest).
    #[cfg(test)]
    pub fn from_dense(resolution: u32, values: &[[f32; 3]], tolerance: f32) -> Self {
        let fit = SampleFit::new(resolution, values);
        Self::with_levels(values, &fit, &Levels::new(&[&fit], tolerance, tolerance))
    }

    /// The sample's regions and bricks at `levels`.
    fn with_levels(values: &[[f32; 3]], fit: &SampleFit, levels: &Levels) -> Self {
        let n = fit.resolution as usize;
        let mut sample = Self {
            peak: fit.peak,
            ..Self::default()
        };

        let bricks_axis = n.div_ceil(BRICK_EDGE as usize);
        let regions_axis = regions_per_axis(fit.resolution) as usize;
        let mut cells = [[0.0f32; 3]; BRICK_CELLS];
        // The sample's grid of region nodes, stored once if a region needs it.
        let mut region_grid = None;
        for region in 0..regions_axis.pow(3) {
            let at = [
                region % regions_axis,
                region / regions_axis % regions_axis,
                region / (regions_axis * regions_axis),
            ];
            if levels.smooth_regions[region] {
                let corners = fit.region_nodes.corners(at);
                let entry = if corners.iter().all(|&c| c == corners[0]) {
                    corners[0]
                } else {
                    *region_grid.get_or_insert_with(|| {
                        sample.nodes.extend_from_slice(&fit.region_nodes.codes);
                        LINEAR | (sample.nodes.len() - fit.region_nodes.codes.len()) as u32
                    })
                };
                sample.regions.push(entry);
                continue;
            }
            sample.regions.push((sample.slots.len() / REGION_BRICKS) as u32);
            // The region's 5^3 brick nodes, stored once if a brick needs them.
            let mut block_nodes = None;
            for k in 0..REGION_BRICKS {
                let within = [k & 3, (k >> 2) & 3, k >> 4];
                let brick = [0, 1, 2].map(|axis| at[axis] * 4 + within[axis]);
                let slot = if brick.iter().any(|&c| c >= bricks_axis) {
                    ZERO_SLOT
                } else if levels.full_bricks[brick[0] + bricks_axis * (brick[1] + bricks_axis * brick[2])] {
                    gather(values, n, brick, &mut cells);
                    sample.full.extend_from_slice(&cells);
                    (sample.full.len() / BRICK_CELLS - 1) as u32
                } else {
                    let corners = fit.brick_nodes.corners(brick);
                    if corners.iter().all(|&c| c == corners[0]) {
                        corners[0]
                    } else {
                        *block_nodes.get_or_insert_with(|| {
                            let start = sample.nodes.len();
                            sample.nodes.extend((0..BLOCK_NODES).map(|i| {
                                let node = [i % 5, i / 5 % 5, i / 25];
                                fit.brick_nodes.code([0, 1, 2].map(|axis| at[axis] * 4 + node[axis]))
                            }));
                            LINEAR | start as u32
                        })
                    }
                };
                sample.slots.push(slot);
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
        (self.regions.len() + self.slots.len() + self.nodes.len() + 1) * 4 + self.full.len() / BRICK_CELLS * per_brick
    }

    /// Bricks of one sample's values (and, for directional storage, vectors) at
    /// `tolerance`, or, when that does not fit `budget` bytes, at the smallest larger
    /// tolerance that does (found by bisection to within 10%; at most 0.5), blocks next
    /// to full bricks still held to `tolerance` (see [`Levels::new`]). Returns the
    /// bricks and the tolerance they keep.
    pub fn within_budget(
        resolution: u32,
        values: &[[f32; 3]],
        vectors: Option<&[[f32; 3]]>,
        tolerance: f32,
        budget: Option<usize>,
        eight_bit: bool,
    ) -> (Self, Option<Self>, f32) {
        // The fits do not depend on the tolerance: each trial only picks levels.
        let value_fit = SampleFit::new(resolution, values);
        let vector_fit = vectors.map(|vectors| SampleFit::new(resolution, vectors));
        let build = |trial: f32| {
            let fits: Vec<&SampleFit> = std::iter::once(&value_fit).chain(&vector_fit).collect();
            let levels = Levels::new(&fits, trial, tolerance);
            let built_values = Self::with_levels(values, &value_fit, &levels);
            let built_vectors = vectors
                .zip(vector_fit.as_ref())
                .map(|(v, fit)| Self::with_levels(v, fit, &levels));
            (built_values, built_vectors)
        };
        let bytes = |bricks: &(Self, Option<Self>)| {
            bricks.0.memory_bytes(eight_bit) + bricks.1.as_ref().map_or(0, |v| v.memory_bytes(eight_bit))
        };
        let what = format!("bricks of a {resolution}^3 grid (mostly their regions' entries and nodes)");
        let ((values, vectors), kept) = smallest_fitting(tolerance, budget, &what, build, bytes);
        (values, vectors, kept)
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

    /// Adds `weight` times the cells of full brick `brick` from its cell `within` on
    /// (`out.len()` of them, along x) to `out`.
    #[inline(always)]
    fn add_run(&self, brick: usize, within: usize, weight: f32, out: &mut [[f32; 3]]) {
        let first = brick * BRICK_CELLS + within;
        let add = |sum: &mut [f32; 3], value: Vec3| *sum = (Vec3::from(*sum) + value).to_array();
        match self {
            Self::F32(cells) => {
                for (sum, cell) in out.iter_mut().zip(&cells[first..]) {
                    add(sum, Vec3::from(*cell) * weight);
                }
            }
            Self::Codes { peaks, codes, signed } => {
                let codes = &codes[first..first + out.len()];
                if *signed {
                    let scale = peaks[brick] * SIGNED_SCALE * weight;
                    for (sum, code) in out.iter_mut().zip(codes) {
                        let c = Vec3::new(
                            f32::from(code[0] as i8),
                            f32::from(code[1] as i8),
                            f32::from(code[2] as i8),
                        );
                        add(sum, c * c.abs() * scale);
                    }
                } else {
                    let scale = peaks[brick] * UNSIGNED_SCALE * weight;
                    for (sum, code) in out.iter_mut().zip(codes) {
                        let c = Vec3::new(f32::from(code[0]), f32::from(code[1]), f32::from(code[2]));
                        add(sum, c * c * scale);
                    }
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
                        let code = if peak > 0.0 {
                            square_root_code(x.abs() / peak, levels)
                        } else {
                            0.0
                        };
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

/// The stored form of a [`SparseBricks`] table (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct BrickParts {
    /// `samples * regions` entries, sample-major.
    pub regions: Vec<u32>,
    /// Blocks of 64 brick slots.
    pub slots: Vec<u32>,
    /// Node codes of smooth regions and of blocks with smooth bricks.
    pub nodes: Vec<u32>,
    /// One peak per sample.
    pub peaks: Vec<f32>,
    /// The full bricks' cells.
    pub full: BrickCells,
}

/// A grid volume's values for all light samples in smooth and full bricks.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SparseBricks {
    resolution: u32,
    cells_per_axis: Divisor,
    regions_per_axis: u32,
    /// Largest error of a cell, as a fraction of its sample's peak.
    tolerance: f32,
    /// `samples * regions` entries, sample-major: a constant, nodes, or a block of
    /// slots.
    regions: Vec<u32>,
    /// Blocks of 64 brick slots (x fastest within the region).
    slots: Vec<u32>,
    /// Node codes: per sample with smooth regions, its grid of region nodes; per block
    /// with smooth bricks, 125.
    nodes: Vec<u32>,
    /// Per sample, the peak its constants' and nodes' codes scale (finite, >= 0).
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
            nodes: Vec::new(),
            peaks: Vec::with_capacity(samples.len()),
            full: BrickCells::F32(Vec::new()),
        };
        let mut full = Vec::new();
        // Block, brick and node numbers are per sample: offset them by what came before.
        let renumber = |entry: u32, base: usize, node_base: usize| {
            if entry & CONSTANT != 0 {
                entry
            } else if entry & LINEAR != 0 {
                entry + node_base as u32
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
            let node_base = table.nodes.len();
            table
                .regions
                .extend(sample.regions.iter().map(|&r| renumber(r, block_base, node_base)));
            table
                .slots
                .extend(sample.slots.iter().map(|&s| renumber(s, full_base, node_base)));
            table.nodes.extend_from_slice(&sample.nodes);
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

    /// A table from its stored parts; checks that every entry names a stored block,
    /// brick or nodes.
    pub fn from_parts(resolution: u32, tolerance: f32, parts: BrickParts) -> Result<Self, String> {
        let BrickParts {
            regions,
            slots,
            nodes,
            peaks,
            full,
        } = parts;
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
        // `node_count`: the nodes a smooth entry reads from its start.
        let dangling = |entries: &[u32], stored: usize, node_count: usize| {
            entries.iter().copied().find(|&e| {
                e & CONSTANT == 0
                    && if e & LINEAR != 0 {
                        (e & INDEX) as usize + node_count > nodes.len()
                    } else {
                        e as usize >= stored
                    }
            })
        };
        let region_grid = (regions_per_axis(resolution) as usize + 1).pow(3);
        if let Some(bad) = dangling(&regions, slots.len() / REGION_BRICKS, region_grid) {
            return Err(format!("sparse region {bad:#x} names no stored block or nodes"));
        }
        if let Some(bad) = dangling(&slots, full.len() / BRICK_CELLS, BLOCK_NODES) {
            return Err(format!("sparse slot {bad:#x} names no stored brick or nodes"));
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
            nodes,
            peaks,
            full,
        })
    }

    /// The tolerance (a fraction of each sample's peak) every cell keeps.
    pub fn tolerance(&self) -> f32 {
        self.tolerance
    }

    /// The stored parts.
    pub fn parts(&self) -> BrickParts {
        BrickParts {
            regions: self.regions.clone(),
            slots: self.slots.clone(),
            nodes: self.nodes.clone(),
            peaks: self.peaks.clone(),
            full: self.full.clone(),
        }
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

    /// What holds cell `[x, y, z]` of light sample `sample`: a constant (`CONSTANT |`
    /// codes), nodes (`LINEAR |` where they start) or the number of a full brick, and
    /// the log2 edge of the block that the nodes span (a region's or a brick's).
    #[inline(always)]
    fn slot(&self, sample: usize, [x, y, z]: [u32; 3]) -> (u32, u32) {
        let r = self.regions_per_axis;
        let region = (x >> 4) + r * ((y >> 4) + r * (z >> 4));
        let entry = self.regions[sample * (r * r * r) as usize + region as usize];
        if entry & (CONSTANT | LINEAR) != 0 {
            return (entry, REGION_SHIFT);
        }
        let brick = ((x >> 2) & 3) | (((y >> 2) & 3) << 2) | (((z >> 2) & 3) << 4);
        (self.slots[entry as usize * REGION_BRICKS + brick as usize], BRICK_SHIFT)
    }

    /// The eight corner nodes, as values of light sample `sample`, of the smooth block
    /// `(slot, shift)` that holds cell `at`.
    #[inline(always)]
    fn corners(&self, (slot, shift): (u32, u32), sample: usize, [x, y, z]: [u32; 3]) -> [Vec3; 8] {
        let start = (slot & INDEX) as usize;
        let peak = self.peaks[sample];
        if shift == REGION_SHIFT {
            // The region's first corner in the sample's grid of region nodes.
            let n = self.regions_per_axis as usize + 1;
            let first = start + (x >> 4) as usize + n * ((y >> 4) as usize + n * (z >> 4) as usize);
            return std::array::from_fn(|d| {
                constant_value(
                    self.nodes[first + (d & 1) + n * ((d >> 1) & 1) + n * n * (d >> 2)],
                    peak,
                )
            });
        }
        // The brick's first corner among the region's 5^3 brick nodes.
        let first = start + ((x >> 2) & 3) as usize + 5 * (((y >> 2) & 3) as usize + 5 * ((z >> 2) & 3) as usize);
        std::array::from_fn(|d| constant_value(self.nodes[first + (d & 1) + 5 * ((d >> 1) & 1) + 25 * (d >> 2)], peak))
    }

    /// The value of cell `at` held by `slot` (a constant or a full brick) of light
    /// sample `sample`.
    #[inline(always)]
    fn stored_value(&self, slot: u32, sample: usize, [x, y, z]: [u32; 3]) -> Vec3 {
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
        let held = self.slot(sample, at);
        if held.0 & (CONSTANT | LINEAR) == LINEAR {
            trilinear(&self.corners(held, sample, at), within_block(at, held.1))
        } else {
            self.stored_value(held.0, sample, at)
        }
    }

    fn cells_per_sample(&self) -> usize {
        (self.resolution as usize).pow(3)
    }

    /// Adds `weight` times the cells of light sample `sample`, from grid cell
    /// `first_cell` on, to `out` (one entry per cell): the frame's sum of the selected
    /// samples ([`super::pre_blend`]). Cells are decoded a row segment at a time, one
    /// segment per block along x: its slot is read once, a smooth block's corners are
    /// decoded once per block (kept for the rows after) and interpolated across y and z
    /// once per segment, so a smooth cell costs one lerp.
    pub fn add_weighted(&self, sample: usize, first_cell: usize, weight: f32, out: &mut [[f32; 3]]) {
        let n = self.resolution;
        let peak = self.peaks[sample];
        // Per brick column of a row: the smooth block met last, named by its level, its
        // x and y in that level and the cell's z, with its four x-y edges' values at
        // that z (times `weight`).
        let mut edges: Vec<([u32; 4], [Vec3; 4])> =
            vec![([u32::MAX; 4], [Vec3::ZERO; 4]); n.div_ceil(BRICK_EDGE) as usize];
        let mut done = 0;
        while done < out.len() {
            let [row_start, y, z] = self.coordinates((first_cell + done) as u32);
            let row_end = row_start + ((n - row_start) as usize).min(out.len() - done) as u32;
            let mut x = row_start;
            while x < row_end {
                let at = [x, y, z];
                let (slot, shift) = self.slot(sample, at);
                let end = (((x >> shift) + 1) << shift).min(row_end);
                let from = done + (x - row_start) as usize;
                let cells = &mut out[from..from + (end - x) as usize];
                let add = |sum: &mut [f32; 3], value: Vec3| *sum = (Vec3::from(*sum) + value * weight).to_array();
                if slot & (CONSTANT | LINEAR) == LINEAR {
                    let f = within_block(at, shift);
                    let name = [shift, x >> shift, y >> shift, z];
                    let entry = &mut edges[(x >> BRICK_SHIFT) as usize];
                    if entry.0 != name {
                        let corners = self.corners((slot, shift), sample, at);
                        *entry = (
                            name,
                            std::array::from_fn(|d| corners[d].lerp(corners[d + 4], f.z) * weight),
                        );
                    }
                    let edge = &entry.1;
                    // Linear along x: one step per cell.
                    let (low, high) = (edge[0].lerp(edge[2], f.y), edge[1].lerp(edge[3], f.y));
                    let step = (high - low) / (1 << shift) as f32;
                    let mut value = low.lerp(high, f.x);
                    for sum in cells.iter_mut() {
                        *sum = (Vec3::from(*sum) + value).to_array();
                        value += step;
                    }
                } else if slot & CONSTANT != 0 {
                    let value = constant_value(slot, peak);
                    cells.iter_mut().for_each(|sum| add(sum, value));
                } else {
                    let within = (x & 3) | ((y & 3) << 2) | ((z & 3) << 4);
                    self.full.add_run(slot as usize, within as usize, weight, cells);
                }
                x = end;
            }
            done += (row_end - row_start) as usize;
        }
    }
}

impl CellStorage for SparseBricks {
    fn cell_count(&self) -> usize {
        self.regions.len() / Self::regions_per_sample(self.resolution) * self.cells_per_sample()
    }

    fn memory_bytes(&self) -> usize {
        (self.regions.len() + self.slots.len() + self.nodes.len() + self.peaks.len()) * 4 + self.full.memory_bytes()
    }

    fn value(&self, index: usize) -> [f32; 3] {
        let cells = self.cells_per_sample();
        self.read(index / cells, (index % cells) as u32).to_array()
    }

    /// The eight cells of a trilinear read mostly share one or two bricks: each brick's
    /// slot is looked up, and its corner nodes decoded, once. When all of them lie in
    /// one smooth block the read is that block's trilinear function at the weighted
    /// mean of their positions (exact: the weights are a tensor product and the
    /// function multilinear), one evaluation instead of eight.
    #[inline]
    fn weighted_sum(&self, sample: usize, _first: usize, weights: &CellWeights) -> Vec3 {
        let len = weights.len.min(8);
        if len == 0 {
            return Vec3::ZERO;
        }
        let mut at = [[0u32; 3]; 8];
        for (slot, &cell) in at.iter_mut().zip(&weights.cells[..len]) {
            *slot = self.coordinates(cell);
        }
        let smooth = |held: (u32, u32)| held.0 & (CONSTANT | LINEAR) == LINEAR;
        let first = self.slot(sample, at[0]);
        if smooth(first) {
            let block = at[0].map(|c| c >> first.1);
            if at[1..len].iter().all(|a| a.map(|c| c >> first.1) == block) {
                let position = at[..len]
                    .iter()
                    .zip(&weights.weights[..len])
                    .fold(Vec3::ZERO, |p, (a, &w)| p + within_block(*a, first.1) * w);
                return trilinear(&self.corners(first, sample, at[0]), position);
            }
        }
        // Bricks per axis are at most 128: 8 bits each make a unique key.
        let key_of = |a: [u32; 3]| (a[0] >> 2) | ((a[1] >> 2) << 8) | ((a[2] >> 2) << 16);
        let first_key = key_of(at[0]);
        let mut sum = Vec3::ZERO;
        let (mut brick, mut held) = (u32::MAX, first);
        let mut corners = [Vec3::ZERO; 8];
        for (&a, &w) in at[..len].iter().zip(&weights.weights[..len]) {
            let key = key_of(a);
            if key != brick {
                brick = key;
                held = if key == first_key { first } else { self.slot(sample, a) };
                if smooth(held) {
                    corners = self.corners(held, sample, a);
                }
            }
            let value = if smooth(held) {
                trilinear(&corners, within_block(a, held.1))
            } else {
                self.stored_value(held.0, sample, a)
            };
            sum += value * w;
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

    /// A smooth blob plus a sharp spot on a grid of `n^3` cells (30 is not a multiple
    /// of 4).
    fn blob_and_spot(n: u32) -> Vec<[f32; 3]> {
        (0..n.pow(3))
            .map(|i| {
                let (x, y, z) = ((i % n) as f32, ((i / n) % n) as f32, (i / (n * n)) as f32);
                let blob = (-((x - 12.0).powi(2) + (y - 15.0).powi(2) + (z - 9.0).powi(2)) / 40.0).exp();
                let spot = if (x, y, z) == (20.0, 20.0, 20.0) { 5.0 } else { 0.0 };
                [blob + spot, 0.5 * blob, spot]
            })
            .collect()
    }

    /// The table made again from its stored parts.
    fn rebuilt_from_parts(table: &SparseBricks) -> SparseBricks {
        SparseBricks::from_parts(table.resolution(), table.tolerance(), table.parts()).expect("its own parts are valid")
    }

    #[test]
    fn every_cell_reads_back_within_the_tolerance() {
        let n = 30u32;
        let values = blob_and_spot(n);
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
    fn rows_add_what_the_cells_read() {
        // Constant, smooth and full blocks.
        let n = 30u32;
        let values = blob_and_spot(n);
        let floats = SparseBricks::from_samples(
            n,
            0.01,
            vec![SparseSample::default(), SparseSample::from_dense(n, &values, 0.01)],
        );
        assert!(floats.full_brick_count() > 0 && floats.memory_bytes() * 4 < values.len() * 12);
        let cells = values.len();
        for table in [floats.clone(), floats.with_codes(false)] {
            for sample in 0..2 {
                // Runs that start and end inside rows and blocks.
                let mut sums = vec![[1.0f32; 3]; cells];
                let mut first = 0;
                for (k, run) in [37usize, 5, 1000, 3, 2222].iter().cycle().enumerate() {
                    let end = (first + run).min(cells);
                    table.add_weighted(sample, first, 0.5 + k as f32 % 2.0, &mut sums[first..end]);
                    for (i, sum) in sums[first..end].iter().enumerate() {
                        let expected =
                            Vec3::ONE + Vec3::from(table.value(sample * cells + first + i)) * (0.5 + k as f32 % 2.0);
                        assert!(
                            (Vec3::from(*sum) - expected).abs().max_element() <= 1e-5 * expected.abs().max_element(),
                            "sample {sample}, cell {}: {sum:?} vs {expected:?}",
                            first + i
                        );
                    }
                    first = end;
                    if first == cells {
                        break;
                    }
                }
            }
        }
    }

    #[test]
    fn blocks_next_to_a_full_brick_keep_the_strict_tolerance() {
        // A sharp focus on a faint, curved glow: at a raised tolerance the blocks
        // around the focus follow nodes that average its cells; with the strict
        // tolerance kept next to full bricks they are refined, and the light around
        // the focus keeps its total.
        let n = 48u32;
        let values: Vec<[f32; 3]> = (0..n.pow(3))
            .map(|i| {
                let (x, y, z) = ((i % n) as f32, ((i / n) % n) as f32, (i / (n * n)) as f32);
                let r2 = (x - 21.5).powi(2) + (y - 22.5).powi(2) + (z - 23.5).powi(2);
                let v = 100.0 * (-r2 / 1.5).exp() + 1.0 / (1.0 + 0.05 * r2);
                [v; 3]
            })
            .collect();
        let fit = SampleFit::new(n, &values);
        let (raised, strict) = (0.005, 0.0001);
        let loose = Levels::new(&[&fit], raised, raised);
        let kept = Levels::new(&[&fit], raised, strict);
        let bricks_axis = (n / 4) as usize;
        let refined: Vec<usize> = (0..kept.full_bricks.len())
            .filter(|&b| kept.full_bricks[b] && !loose.full_bricks[b])
            .collect();
        assert!(!refined.is_empty(), "no brick was refined");
        for &b in &refined {
            let at = [
                b % bricks_axis,
                b / bricks_axis % bricks_axis,
                b / (bricks_axis * bricks_axis),
            ];
            assert!(
                any_neighbour(&loose.full_bricks, bricks_axis, at),
                "brick {at:?} has no full neighbour"
            );
        }
        // Within 6 cells of the focus, the light's total against the dense cells.
        let total = |levels: &Levels| {
            let table = SparseBricks::from_samples(n, raised, vec![SparseSample::with_levels(&values, &fit, levels)]);
            let (mut read, mut dense) = (0.0f64, 0.0f64);
            for (i, v) in values.iter().enumerate() {
                let (x, y, z) = (
                    (i as u32 % n) as f32,
                    ((i as u32 / n) % n) as f32,
                    (i as u32 / (n * n)) as f32,
                );
                if (x - 21.5).powi(2) + (y - 22.5).powi(2) + (z - 23.5).powi(2) < 36.0 {
                    read += f64::from(table.value(i)[0]);
                    dense += f64::from(v[0]);
                }
            }
            read / dense
        };
        let (loose_total, kept_total) = (total(&loose), total(&kept));
        assert!(
            (kept_total - 1.0).abs() < (loose_total - 1.0).abs(),
            "kept {kept_total:.4}, loose {loose_total:.4}"
        );
        println!("light around the focus: {kept_total:.4} kept, {loose_total:.4} loose");
        // Without a raise (strict at or above the tolerance) the rule changes nothing.
        let unraised = Levels::new(&[&fit], raised, 1.0);
        assert_eq!(unraised.full_bricks, loose.full_bricks);
        assert_eq!(unraised.smooth_regions, loose.smooth_regions);
    }

    #[test]
    fn smooth_light_reads_back_without_steps() {
        // A faint ramp (1e-4 of the peak per cell) and one bright cell that sets the
        // peak. Constant blocks would step by 4e-4 at brick borders and 16e-4 at region
        // borders; the nodes keep the ramp continuous in a few bytes per region.
        let n = 64u32;
        let ramp = |x: u32| 0.002 + 1e-4 * x as f32;
        let mut values: Vec<[f32; 3]> = (0..n.pow(3)).map(|i| [ramp(i % n); 3]).collect();
        values[(n * n * n - 1) as usize] = [1.0; 3];
        let table = SparseBricks::from_samples(n, 0.001, vec![SparseSample::from_dense(n, &values, 0.001)]);
        let mut largest_step = 0.0f32;
        for y in 0..48 {
            for x in 0..n - 1 {
                let at = |x: u32| table.value((x + n * (y + n * 20)) as usize)[0];
                largest_step = largest_step.max((at(x + 1) - at(x)).abs());
            }
        }
        // Measured: 1.1e-4, the ramp's own step plus the nodes' rounding.
        assert!(largest_step < 2e-4, "the ramp steps by {largest_step}");
        // A trilinear read inside one smooth block (one evaluation) and across blocks
        // (per cell) both equal the weighted sum of the cells.
        for origin in [[5u32, 6, 7], [15, 3, 3]] {
            let (wx, wy, wz) = (0.3f32, 0.8f32, 0.55f32);
            let mut weights = CellWeights {
                cells: [0; 8],
                weights: [0.0; 8],
                len: 8,
            };
            let mut expected = Vec3::ZERO;
            for d in 0..8 {
                let at = [0, 1, 2].map(|axis| origin[axis] + ((d >> axis) & 1) as u32);
                let cell = at[0] + n * (at[1] + n * at[2]);
                let w = [wx, wy, wz]
                    .iter()
                    .enumerate()
                    .map(|(axis, &t)| if (d >> axis) & 1 == 1 { t } else { 1.0 - t })
                    .product::<f32>();
                weights.cells[d] = cell;
                weights.weights[d] = w;
                expected += Vec3::from(table.value(cell as usize)) * w;
            }
            let read = table.weighted_sum(0, 0, &weights);
            assert!(
                (read - expected).abs().max_element() < 1e-7,
                "{read} vs {expected} at {origin:?}"
            );
        }
        assert!(table.memory_bytes() < 8 * 1024, "{} bytes", table.memory_bytes());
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
        let parts = table.parts();
        assert_eq!(
            (
                parts.regions.len(),
                parts.slots.len(),
                parts.nodes.len(),
                parts.peaks.len(),
                parts.full.len()
            ),
            (64, 64, 0, 1, 64)
        );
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
            let parts = BrickParts {
                regions,
                slots,
                nodes: vec![ZERO_SLOT; 100],
                peaks,
                full: BrickCells::F32(Vec::new()),
            };
            SparseBricks::from_parts(40, tolerance, parts)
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
        // 40 cells per axis: 3 regions, a grid of 4^3 region nodes.
        assert!(parts(vec![LINEAR | 36; regions], Vec::new(), vec![1.0], 0.01).is_ok());
        assert!(
            parts(vec![LINEAR | 37; regions], Vec::new(), vec![1.0], 0.01).is_err(),
            "the grid of region nodes ends past the stored 100"
        );
        assert!(
            parts(vec![0; regions], vec![LINEAR; REGION_BRICKS], vec![1.0], 0.01).is_err(),
            "a block's 125 nodes past the stored 100"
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
        let parts = BrickParts {
            regions: vec![ZERO_SLOT; regions],
            slots: Vec::new(),
            nodes: Vec::new(),
            peaks: vec![1.0],
            full: coded,
        };
        assert!(SparseBricks::from_parts(40, 0.01, parts).is_err());
    }
}
