//! Interpolating wavelets of a grid volume (a representation beyond the paper,
//! whose conclusion names wavelets as future work). Per light sample, a generalised
//! Anscombe transform of the light, `sqrt(v + c) - sqrt(c)` signed, with `c` a fixed
//! fraction of the sample's peak ([`FAINT_FRACTION`]), is written in the hierarchical
//! basis of trilinear interpolation: the predict step of the lifting scheme with no
//! update (Sweldens 1996; sparse grids call the coefficients hierarchical surpluses).
//! A root lattice of nodes every 64 cells keeps its values; each finer lattice, every
//! 32, 16, 8, 4, 2 and 1 cells, keeps at its nodes the surplus of its target over the
//! trilinear interpolation of the coarser lattices' reconstruction. Past a lattice's
//! last node the light is held constant, so grids of any size work.
//!
//! The targets of the lattices every 2 to 64 cells are the transforms of the light
//! averaged over the 27 cells around each node ([`smoothed`], full weighting); only
//! the finest lattice's are the cells' own. So where a budget drops a block of fine
//! surpluses, the light left is a local average, whose photon noise is about a
//! quarter of one cell's, instead of one noisy cell's light. The finest lattice
//! corrects every node to its cell, those of the coarser lattices too, so a block
//! stores 64 surpluses (plain interpolating wavelets store 56: a coarser node's
//! surplus is zero); on the coarser lattices the surplus at a coarser node is only
//! what that node's coding left. Averaging at every lattice's own scale, a Laplacian
//! pyramid, leaked a focus's light into the faint light around it wherever the
//! tolerance dropped the corrections.
//!
//! The transform is a square root in bright light, which evens out photon noise and
//! keeps faint light from drowning under a focus's tolerance, and linear in light far
//! below `c`: there a dropped surplus keeps the mean light, where of a pure square
//! root it would keep the mean root, whose square is below the mean light.
//!
//! The surpluses of a lattice are grouped in blocks of 4^3 nodes. A block whose
//! surpluses are all within `tolerance * R` (`R`: the sample's largest |transformed
//! channel|) is dropped; a kept block holds linear codes against its largest surplus,
//! 8-bit when their rounding stays within the tolerance, else 16-bit. Each lattice is
//! coded against the reconstruction of the coarser ones as it will be read (closed
//! loop), so the errors do not add up: every cell's root reads back within the
//! tolerance (for tolerances above 1/65534), so light `v` within
//! `2 sqrt(|v| + c) tolerance R + (tolerance R)^2`. A focal spot keeps blocks of the
//! finest lattice around it only; a smooth fade keeps a few coarse blocks; dark space
//! keeps nothing.
//!
//! Kept blocks, and the coarser blocks above them (kept without codes, so that a read
//! stops at the first level with no block around the point), are found through one
//! open-addressing table per sample keyed by level and block. A lookup at a point
//! reads the roots of the grid's eight cells around it at once (per level, the
//! surpluses at the at most 27 nodes they interpolate), squares each and blends them:
//! the trilinear interpolation of the decoded cells.

use std::collections::HashMap;

use glam::Vec3;
use rayon::prelude::*;

use super::budget::{MAX_TOLERANCE, smallest_fitting};
use super::fixed_point::rounded;
use super::layout::CellWeights;
use super::sparse_bricks::{Divisor, MAX_BRICK_RESOLUTION};

/// log2 of the root lattice's spacing in cells.
const ROOT_SHIFT: u32 = 6;
/// The root and the six finer lattices.
const LEVELS: u32 = ROOT_SHIFT + 1;
/// Nodes of a block (4^3, x fastest), each with a surplus (the 8 at even offsets along
/// every axis are nodes of the coarser lattice too).
const BLOCK_NODES: usize = 64;
const BLOCK_CODES: usize = BLOCK_NODES * 3;
/// A free place in a sample's table of blocks (its key half names no level).
const EMPTY: u64 = u64::MAX;
/// The entry of a block kept only because a finer block lies under it.
const ANCESTOR: u32 = u32::MAX;
/// Set in a block's code offset when its codes are 16-bit.
const WIDE: u32 = 1 << 31;
/// Largest code magnitudes of the two widths.
const NARROW_LEVELS: f32 = 127.0;
const WIDE_LEVELS: f32 = 32767.0;

/// The key of block `block` of lattice `level` (1 to 5) in a sample's table: 7 bits
/// per coordinate (a 512^3 grid has 128 blocks along its finest lattice).
fn key(level: u32, block: [u32; 3]) -> u32 {
    (level << 21) | (block[2] << 14) | (block[1] << 7) | block[0]
}

/// Where the search for `key` starts in a table of `mask + 1` places.
#[inline(always)]
fn home(key: u32, mask: usize) -> usize {
    (u64::from(key).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & mask
}

/// The index of the last node of the lattice every `2^shift` cells of a grid of `n`.
fn last_node(n: u32, shift: u32) -> u32 {
    (n - 1) >> shift
}

/// Blocks along each axis of lattice `level` of a grid of `n` cells.
fn blocks_per_axis(n: u32, level: u32) -> u32 {
    (last_node(n, ROOT_SHIFT - level) + 1).div_ceil(4)
}

/// The transform's `c` as a fraction of the sample's peak: light far below it is coded
/// linearly, light far above it by its square root.
pub const FAINT_FRACTION: f32 = 1e-4;

/// Each channel's signed `sqrt(|v| + offset^2) - offset` (`offset`: `sqrt(c)`), which
/// the lattices code.
fn root_of(v: [f32; 3], offset: f32) -> [f32; 3] {
    v.map(|c| ((c.abs() + offset * offset).sqrt() - offset).copysign(c))
}

/// A table's transforms, which the lattices code.
struct Transformed {
    /// The cells' transforms, the finest lattice's targets (x fastest).
    cells: Vec<[f32; 3]>,
    /// On the lattice every other cell, the transforms of the light averaged by
    /// [`smoothed`]: the targets of that lattice's nodes and of every coarser one's.
    averaged: Vec<[f32; 3]>,
    /// `sqrt(FAINT_FRACTION * peak)`.
    offset: f32,
    /// The largest |root|: the peak's, as the transform grows with |v|.
    largest: f32,
}

/// The light of the lattice every other cell of a table of `resolution^3` cells (x
/// fastest): per axis the full weighting `(1/4, 1/2, 1/4)` of a cell and its two
/// neighbours, the light's average under the tent of that lattice's trilinear
/// interpolation (27 cells). Independent noise of the cells falls to `(3/8)^(3/2)`,
/// about a quarter. Past the grid's faces the light is held constant (as the lookups
/// hold it), so constant light is kept everywhere.
fn smoothed(resolution: u32, cells: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let (mut light, mut nodes) = (Vec::new(), [resolution as usize; 3]);
    for axis in 0..3 {
        let mut halved = nodes;
        halved[axis] = (nodes[axis] - 1) / 2 + 1;
        let stride = [1, nodes[0], nodes[0] * nodes[1]][axis];
        let last = nodes[axis] - 1;
        let source = if axis == 0 { cells } else { &light[..] };
        light = (0..halved.iter().product::<usize>())
            .into_par_iter()
            .with_min_len(4096)
            .map(|i| {
                let mut centre = [i % halved[0], i / halved[0] % halved[1], i / (halved[0] * halved[1])];
                centre[axis] *= 2;
                let index = centre[0] + nodes[0] * (centre[1] + nodes[1] * centre[2]);
                let below = source[index - stride * usize::from(centre[axis] > 0)];
                let above = source[index + stride * usize::from(centre[axis] < last)];
                let middle = source[index];
                [0, 1, 2].map(|c| 0.25 * below[c] + 0.5 * middle[c] + 0.25 * above[c])
            })
            .collect();
        nodes = halved;
    }
    light
}

impl Transformed {
    /// The target of node `node` of the lattice every `2^shift` cells of a grid of `n`.
    #[inline(always)]
    fn target(&self, n: u32, shift: u32, node: [u32; 3]) -> [f32; 3] {
        if shift == 0 {
            let n = n as usize;
            return self.cells[node[0] as usize + n * (node[1] as usize + n * node[2] as usize)];
        }
        let axis = last_node(n, 1) as usize + 1;
        let at = node.map(|c| (c << (shift - 1)) as usize);
        self.averaged[at[0] + axis * (at[1] + axis * at[2])]
    }
}

/// The transforms of a table of `resolution^3` cells and of its averaged light.
fn roots_of(resolution: u32, table: &[[f32; 3]]) -> Transformed {
    let peak = table
        .par_iter()
        .map(|v| v.iter().fold(0.0f32, |m, c| m.max(c.abs())))
        .reduce(|| 0.0, f32::max);
    let offset = (FAINT_FRACTION * peak).sqrt();
    let transform = |light: &[[f32; 3]]| light.par_iter().map(|&v| root_of(v, offset)).collect::<Vec<_>>();
    Transformed {
        cells: transform(table),
        averaged: transform(&smoothed(resolution, table)),
        offset,
        largest: root_of([peak; 3], offset)[0].max(0.0),
    }
}

/// The light whose transform is `root`: `sign(r) ((|r| + offset)^2 - offset^2)`.
#[inline(always)]
fn square_of(root: Vec3, offset: f32) -> Vec3 {
    root * root.abs() + 2.0 * offset * root
}

/// Along one axis, the lower node of the cell of the lattice every `2^shift` cells (of
/// a grid of `n`) that holds grid cells `first` and `first + 1` (clamped to the grid;
/// when `first + 1` is the next node, it is that cell's far corner), and each grid
/// cell's weights on that node and the next.
#[inline(always)]
fn node_weights(n: u32, shift: u32, first: u32) -> (u32, [[f32; 2]; 2]) {
    let last = last_node(n, shift);
    let node = (first >> shift).min(last);
    // Past the last node the light is held constant.
    let weight = |cell: u32| {
        if node < last {
            let t = ((cell - (node << shift)) as f32 / (1u32 << shift) as f32).min(1.0);
            [1.0 - t, t]
        } else {
            [1.0, 0.0]
        }
    };
    (node, [weight(first), weight((first + 1).min(n - 1))])
}

/// The trilinear interpolation of a lattice of `coarse` nodes per axis (x fastest) at
/// the nodes of the lattice twice as fine, `finer` per axis (at most `2 coarse`): a fine
/// node between two coarse ones takes their mean, one past the last coarse node that
/// node's value (the light is held constant there, as [`node_weights`] holds it).
fn upsampled(nodes: &[Vec3], coarse: usize, finer: usize) -> Vec<Vec3> {
    let source = |i: usize| {
        let j = i >> 1;
        if i & 1 == 1 && j + 1 < coarse {
            (j, j + 1, 0.5)
        } else {
            (j, j, 0.0)
        }
    };
    // Each pass appends its rows: a fine row on a coarse one copies it, one between two
    // takes their mean.
    let pass = |input: &[Vec3], row: usize, rows: usize, output: &mut Vec<Vec3>| {
        for j in 0..rows {
            let (a, b, t) = source(j);
            let low = &input[a * row..(a + 1) * row];
            if t == 0.0 {
                output.extend_from_slice(low);
            } else {
                let high = &input[b * row..(b + 1) * row];
                output.extend(low.iter().zip(high).map(|(&l, &h)| l.lerp(h, t)));
            }
        }
    };
    let mut along_x = Vec::with_capacity(finer * coarse * coarse);
    for row in nodes.chunks_exact(coarse) {
        along_x.extend((0..finer).map(|i| {
            let (a, b, t) = source(i);
            row[a].lerp(row[b], t)
        }));
    }
    let mut along_y = Vec::with_capacity(finer * finer * coarse);
    for plane in along_x.chunks_exact(finer * coarse) {
        pass(plane, finer, finer, &mut along_y);
    }
    let mut along_z = Vec::with_capacity(finer * finer * finer);
    pass(&along_y, finer * finer, finer, &mut along_z);
    along_z
}

/// The coordinates of item `i` of a cube `n` on a side, x fastest.
fn coordinates(i: u32, n: u32) -> [u32; 3] {
    [i % n, i / n % n, i / (n * n)]
}

/// One light sample's lattices.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct WaveletSample {
    /// The root lattice's values, `(last root node + 1)^3`, x fastest.
    root: Vec<[f32; 3]>,
    /// The table of blocks, a power of two of places, at most three quarters full:
    /// per place, a key in the low half (`EMPTY` where free) and in the high half the
    /// number of its block in `blocks` or `ANCESTOR`.
    table: Vec<u64>,
    /// Per kept block: the step its codes count, and where they start in `codes`
    /// (`WIDE` set: 16-bit little-endian codes).
    blocks: Vec<(f32, u32)>,
    /// Two's complement codes, 192 per block (64 nodes x RGB).
    codes: Vec<u8>,
    /// The transform's `sqrt(c)` (see [`root_of`]).
    offset: f32,
}

/// The surpluses of one block of a lattice, before they are kept or dropped.
struct BlockSurpluses {
    /// Per node, the coarser lattices' interpolation and the target's surplus over it.
    predicted: [Vec3; BLOCK_NODES],
    surplus: [Vec3; BLOCK_NODES],
    /// Bit per node inside the grid.
    inside: u64,
    /// The largest |channel| of a surplus.
    largest: f32,
}

impl WaveletSample {
    /// The entry of `key`, if the table has it.
    #[inline(always)]
    fn find(&self, key: u32) -> Option<u32> {
        if self.table.is_empty() {
            return None;
        }
        let mask = self.table.len() - 1;
        let mut at = home(key, mask);
        loop {
            let place = self.table[at];
            if place as u32 == key {
                return Some((place >> 32) as u32);
            }
            if place == EMPTY {
                return None;
            }
            at = (at + 1) & mask;
        }
    }

    /// The surplus of node `node` (0 to 63) of block `block`.
    #[inline(always)]
    fn surplus(&self, block: u32, node: usize) -> Vec3 {
        let (step, at) = self.blocks[block as usize];
        let c = if at & WIDE != 0 {
            let o = (at & !WIDE) as usize + node * 6;
            let code = |i: usize| f32::from(i16::from_le_bytes([self.codes[o + 2 * i], self.codes[o + 2 * i + 1]]));
            Vec3::new(code(0), code(1), code(2))
        } else {
            let o = at as usize + node * 3;
            let code = |i: usize| f32::from(self.codes[o + i] as i8);
            Vec3::new(code(0), code(1), code(2))
        };
        c * step
    }

    /// Fills the table from `(key, entry)` pairs with distinct keys, in key order (so
    /// that the same pairs give the same table).
    fn index(&mut self, pairs: &[(u32, u32)]) {
        let capacity = (pairs.len() * 4).div_ceil(3).max(1).next_power_of_two();
        self.table = vec![EMPTY; capacity];
        let mask = capacity - 1;
        for &(key, entry) in pairs {
            let mut at = home(key, mask);
            while self.table[at] != EMPTY {
                at = (at + 1) & mask;
            }
            self.table[at] = u64::from(key) | (u64::from(entry) << 32);
        }
    }

    /// The `(key, entry)` pairs of the table, in key order.
    fn pairs(&self) -> Vec<(u32, u32)> {
        let mut pairs: Vec<(u32, u32)> = self
            .table
            .iter()
            .filter(|&&place| place != EMPTY)
            .map(|&place| (place as u32, (place >> 32) as u32))
            .collect();
        pairs.sort_unstable();
        pairs
    }

    /// Bytes in memory.
    pub fn memory_bytes(&self) -> usize {
        self.root.len() * 12 + self.table.len() * 8 + self.blocks.len() * 8 + self.codes.len()
    }

    /// The lattices of one sample's dense grid values (`resolution^3`, x fastest) that
    /// keep every cell's root within `tolerance` times the peak's (see [`Self::build`]).
    #[cfg(test)]
    pub fn from_dense(resolution: u32, values: &[[f32; 3]], tolerance: f32, strict: f32) -> Self {
        Self::build(resolution, &[&roots_of(resolution, values)], tolerance, strict).remove(0)
    }

    /// The lattices of the transforms of one sample's dense grid tables (values and,
    /// for directional storage, vectors; `resolution^3` each, x fastest; see
    /// [`roots_of`]) that keep every cell within `tolerance` times its
    /// table's largest |root|. The tables keep the same blocks, so that a point's light and
    /// its direction come from the same lattices. Blocks next to a
    /// block the tolerance keeps are kept unless within `strict` (at most `tolerance`:
    /// the tolerance asked for before a budget raised it), as they border a focus and
    /// their dropped surpluses, mostly of one sign there, would shift its light.
    fn build(resolution: u32, tables: &[&Transformed], tolerance: f32, strict: f32) -> Vec<Self> {
        let root_axis = last_node(resolution, ROOT_SHIFT) + 1;
        let half_axis = last_node(resolution, 1) as usize + 1;
        // The reconstruction on the lattice every other cell (all the coarser lattices
        // a level's prediction reads), indexed by position / 2.
        let half_index =
            |p: [u32; 3]| (p[0] / 2) as usize + half_axis * ((p[1] / 2) as usize + half_axis * (p[2] / 2) as usize);
        struct Table<'a> {
            transformed: &'a Transformed,
            limit: f32,
            strict_limit: f32,
            reconstruction: Vec<Vec3>,
            sample: WaveletSample,
            pairs: HashMap<u32, u32>,
        }
        let mut states: Vec<Table> = tables
            .iter()
            .map(|&table| {
                let (offset, peak) = (table.offset, table.largest);
                let sample = WaveletSample {
                    root: (0..root_axis.pow(3))
                        .map(|i| table.target(resolution, ROOT_SHIFT, coordinates(i, root_axis)))
                        .collect(),
                    offset,
                    ..WaveletSample::default()
                };
                let mut reconstruction = vec![Vec3::ZERO; half_axis.pow(3)];
                for (i, v) in sample.root.iter().enumerate() {
                    let node = coordinates(i as u32, root_axis).map(|c| c << ROOT_SHIFT);
                    reconstruction[half_index(node)] = Vec3::from(*v);
                }
                Table {
                    transformed: table,
                    limit: tolerance * peak,
                    strict_limit: strict.min(tolerance) * peak,
                    reconstruction,
                    sample,
                    pairs: HashMap::new(),
                }
            })
            .collect();
        for level in 1..LEVELS {
            let shift = ROOT_SHIFT - level;
            let last = last_node(resolution, shift);
            let coarse_last = last_node(resolution, shift + 1);
            let blocks_axis = blocks_per_axis(resolution, level);
            let block_count = blocks_axis.pow(3) as usize;
            // The surpluses of a table's block over the coarser lattices' trilinear
            // interpolation.
            let surpluses = |table: &Table, block: [u32; 3]| {
                let known = &table.reconstruction;
                let predict = |p: [u32; 3]| {
                    let mut low = [0u32; 3];
                    let mut high = [0u32; 3];
                    let mut t = [0.0f32; 3];
                    for axis in 0..3 {
                        let j = p[axis] >> (shift + 1);
                        let odd = (p[axis] >> shift) & 1 == 1;
                        low[axis] = j << (shift + 1);
                        high[axis] = (j + 1).min(coarse_last) << (shift + 1);
                        t[axis] = if odd && high[axis] > low[axis] { 0.5 } else { 0.0 };
                    }
                    let mut sum = Vec3::ZERO;
                    for corner in 0..8 {
                        let mut weight = 1.0;
                        let mut at = [0u32; 3];
                        for axis in 0..3 {
                            let upper = (corner >> axis) & 1 == 1;
                            weight *= if upper { t[axis] } else { 1.0 - t[axis] };
                            at[axis] = if upper { high[axis] } else { low[axis] };
                        }
                        if weight > 0.0 {
                            sum += known[half_index(at)] * weight;
                        }
                    }
                    sum
                };
                let mut out = BlockSurpluses {
                    predicted: [Vec3::ZERO; BLOCK_NODES],
                    surplus: [Vec3::ZERO; BLOCK_NODES],
                    inside: 0,
                    largest: 0.0,
                };
                for within in 0..BLOCK_NODES {
                    let node = [0, 1, 2].map(|axis| block[axis] * 4 + ((within >> (2 * axis)) & 3) as u32);
                    if node.iter().any(|&c| c > last) {
                        continue;
                    }
                    out.predicted[within] = predict(node.map(|c| c << shift));
                    out.surplus[within] =
                        Vec3::from(table.transformed.target(resolution, shift, node)) - out.predicted[within];
                    out.largest = out.largest.max(out.surplus[within].abs().max_element());
                    out.inside |= 1 << within;
                }
                out
            };
            // Which blocks are kept: beyond the tolerance in any table, or beyond the
            // strict one in any table next to a block beyond the tolerance.
            let largest: Vec<Vec<f32>> = states
                .iter()
                .map(|table| {
                    (0..block_count as u32)
                        .into_par_iter()
                        .map(|b| surpluses(table, coordinates(b, blocks_axis)).largest)
                        .collect()
                })
                .collect();
            let beyond = |b: usize, limit: &dyn Fn(&Table) -> f32| {
                states
                    .iter()
                    .zip(&largest)
                    .any(|(table, largest)| largest[b] > limit(table))
            };
            let beyond_tolerance: Vec<bool> = (0..block_count).map(|b| beyond(b, &|t| t.limit)).collect();
            let kept: Vec<bool> = (0..block_count as u32)
                .into_par_iter()
                .map(|b| {
                    let at = coordinates(b, blocks_axis);
                    beyond_tolerance[b as usize]
                        || (beyond(b as usize, &|t| t.strict_limit)
                            && (0..27u32).any(|d| {
                                let c =
                                    [0, 1, 2].map(|axis| (at[axis] + (d / 3u32.pow(axis as u32)) % 3).wrapping_sub(1));
                                d != 13
                                    && c.iter().all(|&c| c < blocks_axis)
                                    && beyond_tolerance[(c[0] + blocks_axis * (c[1] + blocks_axis * c[2])) as usize]
                            }))
                })
                .collect();
            let finest = shift == 0;
            for table in &mut states {
                // Per z row of blocks: the kept blocks' codes, and the reconstruction at
                // the new nodes (the finest lattice's is not needed).
                type Coded = ([u32; 3], f32, bool, Vec<u8>);
                let limit = table.limit;
                let rows: Vec<(Vec<Coded>, Vec<(usize, Vec3)>)> = (0..blocks_axis)
                    .into_par_iter()
                    .map(|bz| {
                        let mut coded = Vec::new();
                        let mut rebuilt = Vec::new();
                        for by in 0..blocks_axis {
                            for bx in 0..blocks_axis {
                                let block = [bx, by, bz];
                                let keep = kept[(bx + blocks_axis * (by + blocks_axis * bz)) as usize];
                                if finest && !keep {
                                    continue;
                                }
                                let block_surpluses = surpluses(table, block);
                                let largest = block_surpluses.largest;
                                // 8-bit codes when their rounding keeps the tolerance.
                                let wide = largest / (2.0 * NARROW_LEVELS) > limit;
                                let levels = if wide { WIDE_LEVELS } else { NARROW_LEVELS };
                                let step = largest / levels;
                                let mut codes =
                                    Vec::with_capacity(if keep { BLOCK_CODES * (1 + wide as usize) } else { 0 });
                                for within in 0..BLOCK_NODES {
                                    let mut back = Vec3::ZERO;
                                    if keep {
                                        // Clamped, then rounded: the same codes as rounded, then
                                        // clamped, for integer bounds.
                                        let code = if step > 0.0 {
                                            let scaled = (block_surpluses.surplus[within] / step)
                                                .clamp(Vec3::splat(-levels), Vec3::splat(levels));
                                            Vec3::from_array(scaled.to_array().map(|c| rounded(c) as f32))
                                        } else {
                                            Vec3::ZERO
                                        };
                                        back = code * step;
                                        for c in code.to_array() {
                                            if wide {
                                                codes.extend_from_slice(&(c as i16).to_le_bytes());
                                            } else {
                                                codes.push(c as i8 as u8);
                                            }
                                        }
                                    }
                                    if !finest && block_surpluses.inside & (1 << within) != 0 {
                                        let p = [0, 1, 2].map(|axis| {
                                            (block[axis] * 4 + ((within >> (2 * axis)) & 3) as u32) << shift
                                        });
                                        rebuilt.push((half_index(p), block_surpluses.predicted[within] + back));
                                    }
                                }
                                if keep {
                                    coded.push((block, step, wide, codes));
                                }
                            }
                        }
                        (coded, rebuilt)
                    })
                    .collect();
                for (coded, rebuilt) in rows {
                    for (at, v) in rebuilt {
                        table.reconstruction[at] = v;
                    }
                    for (block, step, wide, codes) in coded {
                        let sample = &mut table.sample;
                        let offset = sample.codes.len() as u32 | if wide { WIDE } else { 0 };
                        sample.codes.extend_from_slice(&codes);
                        table.pairs.insert(key(level, block), sample.blocks.len() as u32);
                        sample.blocks.push((step, offset));
                        // The blocks above it, so that a read goes down to it.
                        let mut above = block;
                        for coarser in (1..level).rev() {
                            above = above.map(|c| c / 2);
                            table.pairs.entry(key(coarser, above)).or_insert(ANCESTOR);
                        }
                    }
                }
            }
        }
        states
            .into_iter()
            .map(|table| {
                let mut sample = table.sample;
                let mut pairs: Vec<(u32, u32)> = table.pairs.into_iter().collect();
                pairs.sort_unstable();
                sample.index(&pairs);
                sample
            })
            .collect()
    }

    /// The lattices of one sample's values (and, for directional storage, vectors) at
    /// `tolerance`, or, when they do not fit `budget` bytes, at the smallest larger
    /// tolerance that does (found by bisection to within 10%; at most 0.5), blocks next
    /// to kept ones still held to `tolerance` (see [`Self::build`]). Returns the
    /// lattices and the tolerance they keep.
    pub fn within_budget(
        resolution: u32,
        values: &[[f32; 3]],
        vectors: Option<&[[f32; 3]]>,
        tolerance: f32,
        budget: Option<usize>,
    ) -> (Self, Option<Self>, f32) {
        // The roots once, for every trial of the search.
        let roots: Vec<Transformed> = std::iter::once(values)
            .chain(vectors)
            .map(|table| roots_of(resolution, table))
            .collect();
        let build = |trial: f32| {
            let tables: Vec<&Transformed> = roots.iter().collect();
            let mut built = Self::build(resolution, &tables, trial, tolerance).into_iter();
            let values = built.next().unwrap_or_default();
            (values, built.next())
        };
        let bytes =
            |built: &(Self, Option<Self>)| built.0.memory_bytes() + built.1.as_ref().map_or(0, Self::memory_bytes);
        let what = format!("wavelets of a {resolution}^3 grid");
        let ((values, vectors), kept) = smallest_fitting(tolerance, budget, &what, build, bytes);
        (values, vectors, kept)
    }
}

/// A grid volume's values for all light samples as interpolating wavelets.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Wavelets {
    resolution: u32,
    cells_per_axis: Divisor,
    /// Largest error of a cell, as a fraction of its sample's peak.
    tolerance: f32,
    samples: Vec<WaveletSample>,
}

impl Wavelets {
    /// Puts per-sample lattices together, in light-sample order. A default
    /// [`WaveletSample`] stands for a sample not baked yet (zero throughout).
    pub fn from_samples(resolution: u32, tolerance: f32, samples: Vec<WaveletSample>) -> Self {
        let root_nodes = (last_node(resolution, ROOT_SHIFT) as usize + 1).pow(3);
        let samples = samples
            .into_iter()
            .map(|s| {
                if s.root.len() == root_nodes {
                    s
                } else {
                    WaveletSample {
                        root: vec![[0.0; 3]; root_nodes],
                        ..WaveletSample::default()
                    }
                }
            })
            .collect();
        Self {
            resolution,
            cells_per_axis: Divisor::new(resolution),
            tolerance,
            samples,
        }
    }

    /// Cells per axis of the grid.
    pub fn resolution(&self) -> u32 {
        self.resolution
    }

    /// The tolerance every cell keeps.
    pub fn tolerance(&self) -> f32 {
        self.tolerance
    }

    fn cells_per_sample(&self) -> usize {
        (self.resolution as usize).pow(3)
    }

    pub fn cell_count(&self) -> usize {
        self.samples.len() * self.cells_per_sample()
    }

    pub fn memory_bytes(&self) -> usize {
        self.samples.iter().map(WaveletSample::memory_bytes).sum()
    }

    /// The coded roots of sample `sample` at the eight cells `first + {0, 1}^3`
    /// (clamped to the grid), corner bits x, y, z. Per lattice the eight cells lie in
    /// one cell of it, so each lattice adds the surpluses at that cell's eight corners,
    /// weighted per grid cell one axis at a time.
    #[inline]
    fn corner_roots(&self, sample: usize, first: [u32; 3]) -> [Vec3; 8] {
        let lattices = &self.samples[sample];
        let n = self.resolution;
        let mut roots = [Vec3::ZERO; 8];
        for level in 0..LEVELS {
            let shift = ROOT_SHIFT - level;
            let last = last_node(n, shift);
            let mut low = [0u32; 3];
            let mut high = [0u32; 3];
            let mut weights = [[[0.0f32; 2]; 2]; 3];
            for axis in 0..3 {
                (low[axis], weights[axis]) = node_weights(n, shift, first[axis].min(n - 1));
                high[axis] = (low[axis] + 1).min(last);
            }
            let node = |corner: usize| {
                let pick = |axis: usize| {
                    if (corner >> axis) & 1 == 1 {
                        high[axis]
                    } else {
                        low[axis]
                    }
                };
                [pick(0), pick(1), pick(2)]
            };
            let mut nodes = [Vec3::ZERO; 8];
            if level == 0 {
                let root_axis = last as usize + 1;
                for (corner, value) in nodes.iter_mut().enumerate() {
                    let [x, y, z] = node(corner);
                    *value = Vec3::from(lattices.root[x as usize + root_axis * (y as usize + root_axis * z as usize)]);
                }
            } else {
                // The blocks around the cell: one, or two along each axis where its far
                // corner lies in the next block.
                let mut split = 0;
                for axis in 0..3 {
                    if high[axis] >> 2 != low[axis] >> 2 {
                        split |= 1 << axis;
                    }
                }
                let mut blocks = [None; 8];
                let mut any = false;
                for (corner, block) in blocks.iter_mut().enumerate() {
                    if corner & !split == 0 {
                        let [x, y, z] = node(corner);
                        *block = lattices.find(key(level, [x >> 2, y >> 2, z >> 2]));
                        any |= block.is_some();
                    }
                }
                // No block here or below: the finer lattices add nothing.
                if !any {
                    break;
                }
                for (corner, value) in nodes.iter_mut().enumerate() {
                    match blocks[corner & split] {
                        Some(block) if block != ANCESTOR => {
                            let [x, y, z] = node(corner);
                            let within = (x & 3) | ((y & 3) << 2) | ((z & 3) << 4);
                            *value = lattices.surplus(block, within as usize);
                        }
                        _ => {}
                    }
                }
            }
            // Weight along x, then y, then z.
            let [wx, wy, wz] = weights;
            let mut along_x = [Vec3::ZERO; 8];
            for (yz, pair) in nodes.chunks_exact(2).enumerate() {
                for i in 0..2 {
                    along_x[i + 2 * yz] = pair[0] * wx[i][0] + pair[1] * wx[i][1];
                }
            }
            let mut along_y = [Vec3::ZERO; 8];
            for z in 0..2 {
                for j in 0..2 {
                    for i in 0..2 {
                        along_y[i + 2 * j + 4 * z] = along_x[i + 4 * z] * wy[j][0] + along_x[i + 2 + 4 * z] * wy[j][1];
                    }
                }
            }
            for (corner, root) in roots.iter_mut().enumerate() {
                let (ij, k) = (corner & 3, corner >> 2);
                *root += along_y[ij] * wz[k][0] + along_y[ij + 4] * wz[k][1];
            }
        }
        roots
    }

    /// The light of every cell of sample `sample` (x fastest), decoded coarse to fine
    /// for the frame's sum of the selected samples ([`super::pre_blend`]): each
    /// lattice's reconstruction is the trilinear interpolation of the coarser one at
    /// its nodes plus its own surpluses (the lifting scheme run backwards), so a cell
    /// costs a few lerps where a read at a point ([`Self::corner_roots`]) finds and
    /// weighs the surpluses of every lattice's eight nodes around it.
    pub fn decoded_sample(&self, sample: usize) -> Vec<[f32; 3]> {
        let n = self.resolution;
        let lattices = &self.samples[sample];
        let mut kept: Vec<Vec<([u32; 3], u32)>> = vec![Vec::new(); LEVELS as usize];
        for (key, entry) in lattices.pairs() {
            if entry != ANCESTOR {
                let block = [key & 127, (key >> 7) & 127, (key >> 14) & 127];
                kept[(key >> 21) as usize].push((block, entry));
            }
        }
        let mut nodes: Vec<Vec3> = lattices.root.iter().map(|&v| Vec3::from(v)).collect();
        let mut per_axis = last_node(n, ROOT_SHIFT) as usize + 1;
        for level in 1..LEVELS {
            let finer = last_node(n, ROOT_SHIFT - level) as usize + 1;
            nodes = upsampled(&nodes, per_axis, finer);
            per_axis = finer;
            for &(block, entry) in &kept[level as usize] {
                for within in 0..BLOCK_NODES {
                    let node = [
                        block[0] as usize * 4 + (within & 3),
                        block[1] as usize * 4 + ((within >> 2) & 3),
                        block[2] as usize * 4 + (within >> 4),
                    ];
                    if node.iter().all(|&c| c < per_axis) {
                        nodes[node[0] + per_axis * (node[1] + per_axis * node[2])] += lattices.surplus(entry, within);
                    }
                }
            }
        }
        nodes
            .into_iter()
            .map(|root| square_of(root, lattices.offset).to_array())
            .collect()
    }

    /// The coordinates of cell `cell` of a sample.
    #[inline(always)]
    fn coordinates(&self, cell: u32) -> [u32; 3] {
        let (rest, x) = self.cells_per_axis.divide(cell);
        let (z, y) = self.cells_per_axis.divide(rest);
        [x, y, z]
    }

    pub fn value(&self, index: usize) -> [f32; 3] {
        let cells = self.cells_per_sample();
        let roots = self.corner_roots(index / cells, self.coordinates((index % cells) as u32));
        square_of(roots[0], self.samples[index / cells].offset).to_array()
    }

    /// The weighted sum of the light of `weights`' cells (the grid's eight cells around
    /// a point, which their roots give at once; others one at a time). Squaring each
    /// cell's root before blending keeps the trilinear read of the decoded cells.
    #[inline]
    pub fn weighted_sum(&self, sample: usize, weights: &CellWeights) -> Vec3 {
        if weights.len == 0 {
            return Vec3::ZERO;
        }
        let mut cells = [[0u32; 3]; 8];
        for (c, &cell) in cells.iter_mut().zip(&weights.cells[..weights.len]) {
            *c = self.coordinates(cell);
        }
        let cells = &cells[..weights.len];
        let first = cells
            .iter()
            .fold([u32::MAX; 3], |low, c| [0, 1, 2].map(|axis| low[axis].min(c[axis])));
        let roots = self.corner_roots(sample, first);
        let transform_offset = self.samples[sample].offset;
        cells
            .iter()
            .zip(&weights.weights)
            .map(|(c, w)| {
                let offset = [0, 1, 2].map(|axis| c[axis] - first[axis]);
                let root = if offset.iter().all(|&o| o <= 1) {
                    roots[(offset[0] | (offset[1] << 1) | (offset[2] << 2)) as usize]
                } else {
                    self.corner_roots(sample, *c)[0]
                };
                square_of(root, transform_offset) * *w
            })
            .sum()
    }

    /// Appends the lattices to a volume file (see `volume.rs`): the tolerance, then per
    /// sample its table entry count, block count and code bytes (u32 each), its offset
    /// (f32), its root values (f32), its `(key u32, entry u32)` pairs, its blocks `(step f32, offset
    /// u32)` and its codes.
    pub fn push(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.tolerance.to_le_bytes());
        for sample in &self.samples {
            let pairs = sample.pairs();
            for count in [pairs.len(), sample.blocks.len(), sample.codes.len()] {
                out.extend_from_slice(&(count as u32).to_le_bytes());
            }
            out.extend_from_slice(&sample.offset.to_le_bytes());
            for v in sample.root.iter().flatten() {
                out.extend_from_slice(&v.to_le_bytes());
            }
            for (key, entry) in pairs {
                out.extend_from_slice(&key.to_le_bytes());
                out.extend_from_slice(&entry.to_le_bytes());
            }
            for (step, offset) in &sample.blocks {
                out.extend_from_slice(&step.to_le_bytes());
                out.extend_from_slice(&offset.to_le_bytes());
            }
            out.extend_from_slice(&sample.codes);
        }
    }

    /// Reads what [`Self::push`] wrote for `samples` samples of a `resolution^3` grid
    /// from the start of `bytes`; returns the lattices and the bytes read. Checks every
    /// key, entry, offset and value.
    pub fn read(bytes: &[u8], resolution: u32, samples: usize) -> Result<(Self, usize), String> {
        if !(2..=MAX_BRICK_RESOLUTION).contains(&resolution) {
            return Err(format!("wavelets of a grid of {resolution} cells per axis"));
        }
        let mut at = 0usize;
        let mut take = |count: usize| -> Result<&[u8], String> {
            let end = at
                .checked_add(count)
                .filter(|&end| end <= bytes.len())
                .ok_or_else(|| format!("the wavelets are cut short at byte {at}"))?;
            let slice = &bytes[at..end];
            at = end;
            Ok(slice)
        };
        let word = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let float = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let tolerance = float(take(4)?);
        if !(tolerance.is_finite() && (0.0..=MAX_TOLERANCE).contains(&tolerance)) {
            return Err(format!("wavelet tolerance {tolerance} outside 0 to 0.5"));
        }
        let root_nodes = (last_node(resolution, ROOT_SHIFT) as usize + 1).pow(3);
        let mut read = Vec::with_capacity(samples.min(1 << 16));
        for _ in 0..samples {
            let counts = take(12)?;
            let (pair_count, block_count, code_bytes) = (
                word(&counts[0..4]) as usize,
                word(&counts[4..8]) as usize,
                word(&counts[8..12]) as usize,
            );
            let offset = float(take(4)?);
            if !(offset.is_finite() && offset >= 0.0) {
                return Err(format!("wavelet offset {offset} is not finite and at least 0"));
            }
            let root: Vec<[f32; 3]> = take(root_nodes * 12)?
                .chunks_exact(12)
                .map(|c| [float(&c[0..4]), float(&c[4..8]), float(&c[8..12])])
                .collect();
            let pairs: Vec<(u32, u32)> = take(pair_count.checked_mul(8).ok_or("too many wavelet blocks")?)?
                .chunks_exact(8)
                .map(|c| (word(&c[0..4]), word(&c[4..8])))
                .collect();
            let blocks: Vec<(f32, u32)> = take(block_count.checked_mul(8).ok_or("too many wavelet blocks")?)?
                .chunks_exact(8)
                .map(|c| (float(&c[0..4]), word(&c[4..8])))
                .collect();
            let codes = take(code_bytes)?.to_vec();
            if root.iter().flatten().any(|v| !v.is_finite()) {
                return Err("a wavelet root value is not finite".into());
            }
            for &(step, offset) in &blocks {
                let width = if offset & WIDE != 0 { 2 } else { 1 };
                let start = (offset & !WIDE) as usize;
                if !(step.is_finite() && step >= 0.0) || start + width * BLOCK_CODES > codes.len() {
                    return Err(format!(
                        "wavelet block ({step}, {offset:#x}) is not finite or names no stored codes"
                    ));
                }
            }
            let mut seen = std::collections::HashSet::new();
            for &(key, entry) in &pairs {
                let level = key >> 21;
                let block = [key & 0x7F, (key >> 7) & 0x7F, (key >> 14) & 0x7F];
                let valid_key =
                    (1..LEVELS).contains(&level) && block.iter().all(|&c| c < blocks_per_axis(resolution, level));
                if !valid_key || !(entry == ANCESTOR || (entry as usize) < blocks.len()) || !seen.insert(key) {
                    return Err(format!(
                        "wavelet table entry ({key:#x}, {entry:#x}) is invalid or repeated"
                    ));
                }
            }
            let mut sample = WaveletSample {
                root,
                blocks,
                codes,
                offset,
                ..WaveletSample::default()
            };
            let mut pairs = pairs;
            pairs.sort_unstable();
            sample.index(&pairs);
            read.push(sample);
        }
        Ok((Self::from_samples(resolution, tolerance, read), at))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth fade with a sharp spot in it, on a grid whose size is no power of two.
    fn field(n: u32) -> Vec<[f32; 3]> {
        let spot = Vec3::new(0.41, 0.55, 0.37) * n as f32;
        (0..n.pow(3))
            .map(|i| {
                let p = Vec3::new((i % n) as f32, (i / n % n) as f32, (i / (n * n)) as f32);
                let fade = 0.2 * (1.0 - p.x / n as f32) + 0.05;
                let sharp = 4.0 * (-(p - spot).length_squared() / 2.0).exp();
                [fade + sharp, 0.8 * fade + sharp, 0.5 * fade]
            })
            .collect()
    }

    #[test]
    fn every_cell_reads_back_within_the_tolerance() {
        let n = 45;
        let values = field(n);
        let peak = values.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
        for tolerance in [0.0, 0.0003, 0.003, 0.03] {
            let sample = WaveletSample::from_dense(n, &values, tolerance, tolerance);
            let table = Wavelets::from_samples(n, tolerance, vec![sample]);
            // The transforms are within the tolerance of the peak's, R: 16-bit codes
            // round to 1/65534 of a block's largest surpluses, the floats add about
            // 1e-6. Transformed back, a root off by `t R` puts light v off by at most
            // `2 sqrt(|v| + c) t R + (t R)^2`.
            let t = tolerance.max(1.0 / 65534.0) + 2e-6;
            let faint = FAINT_FRACTION * peak;
            let range = (peak + faint).sqrt() - faint.sqrt();
            for (i, value) in values.iter().enumerate() {
                let back = table.value(i);
                for c in 0..3 {
                    let bound = 2.0 * (value[c].abs() + faint).sqrt() * t * range + (t * range).powi(2);
                    let error = (back[c] - value[c]).abs();
                    assert!(
                        error <= bound,
                        "tolerance {tolerance}, cell {i}: {} against {}, bound {bound}",
                        back[c],
                        value[c]
                    );
                }
            }
            assert!(
                table.memory_bytes() < values.len() * 12,
                "{} bytes",
                table.memory_bytes()
            );
        }
    }

    #[test]
    fn decoding_a_whole_sample_reads_what_each_cell_reads() {
        // A grid that is not a multiple of the root lattice, at tolerances that keep
        // every block, some and none.
        for n in [30u32, 70] {
            let values = field(n);
            for tolerance in [0.0, 0.01, 0.5] {
                let table = Wavelets::from_samples(
                    n,
                    tolerance,
                    vec![
                        WaveletSample::default(),
                        WaveletSample::from_dense(n, &values, tolerance, tolerance),
                    ],
                );
                let cells = values.len();
                for sample in 0..2 {
                    let decoded = table.decoded_sample(sample);
                    assert_eq!(decoded.len(), cells);
                    for (i, light) in decoded.iter().enumerate() {
                        let read = Vec3::from(table.value(sample * cells + i));
                        let scale = read.abs().max_element().max(1e-3);
                        assert!(
                            (Vec3::from(*light) - read).abs().max_element() <= 1e-4 * scale,
                            "n {n}, tolerance {tolerance}, cell {i}: {light:?} vs {read}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_point_between_cells_reads_their_trilinear_interpolation() {
        let n = 40;
        let values = field(n);
        let table = Wavelets::from_samples(n, 0.001, vec![WaveletSample::from_dense(n, &values, 0.001, 0.001)]);
        let grid = super::super::layout::GridLayout {
            resolution: n,
            half_extent: 1.0,
        };
        for k in 0..500 {
            let p = glam::Vec3A::new(
                (k as f32 * 0.618_034).fract(),
                (k as f32 * 0.414_214).fract(),
                (k as f32 * 0.732_051).fract(),
            ) * 2.0
                - 1.0;
            let weights = grid.interpolation(p).expect("inside");
            let expected: Vec3 = weights
                .iter()
                .map(|(cell, w)| Vec3::from(table.value(cell as usize)) * w)
                .sum();
            let read = table.weighted_sum(0, &weights);
            assert!(
                (read - expected).abs().max_element() < 1e-5,
                "at {p}: {read} against {expected}"
            );
        }
    }

    #[test]
    fn smooth_light_keeps_few_blocks_and_dark_space_none() {
        let n = 65;
        // Constant light needs no blocks (at a tolerance above the last bit, which the
        // averaging may round).
        let constant = WaveletSample::from_dense(n, &vec![[0.3, 0.2, 0.0]; (n * n * n) as usize], 1e-6, 1e-6);
        assert_eq!(constant.blocks.len(), 0, "constant light needs no blocks");
        // A fade whose transform r is trilinear within the root lattice's one cell (its
        // nodes at 0 and 64). The light of r is `(r + s)^2 - s^2`, with `s^2 =
        // FAINT_FRACTION * peak` and the peak the light of the largest r. Averaging the
        // light, quadratic in x, raises it by a constant, within this tolerance, and at
        // the faces across the ramp, past which it is held constant, by more.
        let (largest, k) = (0.74f32, FAINT_FRACTION);
        let offset = largest * (k + (k * k + k).sqrt());
        let ramp: Vec<[f32; 3]> = (0..n * n * n)
            .map(|i| [((i % n) as f32 * 0.01 + 0.1 + offset).powi(2) - offset * offset; 3])
            .collect();
        let sample = WaveletSample::from_dense(n, &ramp, 0.001, 0.001);
        for (key, entry) in sample.pairs() {
            let (level, x) = (key >> 21, key & 0x7F);
            let last = blocks_per_axis(n, level) - 1;
            let faces = [0, 1, last.saturating_sub(1), last];
            assert!(
                entry == ANCESTOR || faces.contains(&x),
                "a block away from the faces: {key:#x}"
            );
        }
        let dark = WaveletSample::from_dense(n, &vec![[0.0; 3]; (n * n * n) as usize], 0.0, 0.0);
        assert_eq!(dark.blocks.len(), 0);
        let spot = WaveletSample::from_dense(n, &field(n), 0.001, 0.001);
        let dense_blocks = (n as usize / 4).pow(3);
        assert!(spot.blocks.len() * 8 < dense_blocks, "{} blocks", spot.blocks.len());
    }

    #[test]
    fn smoothing_keeps_constant_light_and_the_sum_of_the_light() {
        let n = 9;
        let constant = vec![[0.7, 0.0, -2.0]; 9 * 9 * 9];
        let light = smoothed(n, &constant);
        assert_eq!(light.len(), 5 * 5 * 5);
        assert!(light.iter().all(|v| *v == [0.7, 0.0, -2.0]));
        // One unit of light in an inner cell: the nodes every other cell share 1/8 of it
        // by the full weighting, and each of them stands for 8 cells.
        let mut spot = vec![[0.0; 3]; 9 * 9 * 9];
        spot[3 + 9 * (2 + 9 * 5)] = [1.0; 3];
        let light = smoothed(n, &spot);
        let sum: f32 = light.iter().map(|v| v[0]).sum();
        assert!((sum * 8.0 - 1.0).abs() < 1e-6, "{sum}");
    }

    #[test]
    fn dropped_corrections_leave_the_average_light_not_one_noisy_cell() {
        // Photon noise of 20% about a constant, the cell at the middle root node 20%
        // bright. No block's surplus passes the largest tolerance: all are dropped.
        let n = 129;
        let base = 0.3f32;
        let mut noisy: Vec<[f32; 3]> = (0..n * n * n)
            .map(|i| [base * (1.0 + ((i as f32 * 0.618_034).fract() - 0.5) * 0.4); 3])
            .collect();
        let middle = (64 + n * (64 + n * 64)) as usize;
        noisy[middle] = [base * 1.2; 3];
        let sample = WaveletSample::from_dense(n, &noisy, MAX_TOLERANCE, MAX_TOLERANCE);
        assert_eq!(sample.blocks.len(), 0);
        let table = Wavelets::from_samples(n, MAX_TOLERANCE, vec![sample]);
        let rms = |light: &dyn Fn(usize) -> f32| {
            let squares: f32 = (0..table.cell_count()).map(|i| (light(i) / base - 1.0).powi(2)).sum();
            (squares / table.cell_count() as f32).sqrt()
        };
        let (read, cells) = (rms(&|i| table.value(i)[0]), rms(&|i| noisy[i][0]));
        // Interpolating wavelets would read the middle node's own cell, 20% off, and
        // blend it over the 128^3 cells around.
        let middle_off = table.value(middle)[0] / base - 1.0;
        assert!(middle_off.abs() < 0.05, "the middle node {middle_off} off");
        assert!(read < cells / 3.0, "{read} off in the mean square, the cells {cells}");
    }

    #[test]
    fn tables_share_their_blocks_and_a_focus_keeps_the_strict_tolerance_around_it() {
        let n = 48;
        let values = field(n);
        let vectors: Vec<[f32; 3]> = values.iter().map(|v| [v[1] - v[0], 0.3 * v[2], -v[0]]).collect();
        let keys = |sample: &WaveletSample| sample.pairs().into_iter().map(|(key, _)| key).collect::<Vec<_>>();
        let shared = WaveletSample::build(n, &[&roots_of(n, &values), &roots_of(n, &vectors)], 0.003, 0.003);
        assert_eq!(
            keys(&shared[0]),
            keys(&shared[1]),
            "light and direction from the same lattices"
        );
        let loose = WaveletSample::from_dense(n, &values, 0.01, 0.01);
        let strict = WaveletSample::from_dense(n, &values, 0.01, 0.0003);
        assert!(strict.blocks.len() > loose.blocks.len());
        // Every block the loose build keeps, the strict one keeps too.
        let strict_keys = keys(&strict);
        assert!(keys(&loose).iter().all(|key| strict_keys.contains(key)));
    }

    #[test]
    fn a_budget_raises_the_tolerance_until_the_lattices_fit() {
        let n = 48;
        let values = field(n);
        let (free, _, kept) = WaveletSample::within_budget(n, &values, None, 0.0001, None);
        assert_eq!(kept, 0.0001);
        let budget = free.memory_bytes() / 3;
        let (fitted, vectors, raised) = WaveletSample::within_budget(n, &values, Some(&values), 0.0001, Some(budget));
        let vectors = vectors.expect("vectors asked for");
        assert!(fitted.memory_bytes() + vectors.memory_bytes() <= budget);
        assert!(raised > 0.0001);
    }

    #[test]
    fn lattices_round_trip_and_bad_bytes_are_refused() {
        let n = 36;
        let table = Wavelets::from_samples(
            n,
            0.001,
            vec![
                WaveletSample::from_dense(n, &field(n), 0.001, 0.001),
                WaveletSample::default(),
            ],
        );
        let mut bytes = Vec::new();
        table.push(&mut bytes);
        let (back, read) = Wavelets::read(&bytes, n, 2).expect("reads back");
        assert_eq!(read, bytes.len());
        assert!(
            (0..table.cell_count())
                .step_by(7)
                .all(|i| back.value(i) == table.value(i))
        );
        assert!(Wavelets::read(&bytes[..bytes.len() - 1], n, 2).is_err());
        assert!(Wavelets::read(&bytes, 1024, 2).is_err());
        // A key with a level of 7, a block offset past the codes, a NaN tolerance, a
        // negative offset.
        let offset_at = 4 + 12;
        let pairs_at = offset_at + 4 + (last_node(n, ROOT_SHIFT) as usize + 1).pow(3) * 12;
        let mut bad = bytes.clone();
        bad[pairs_at + 2] |= 0xE0;
        assert!(Wavelets::read(&bad, n, 2).is_err());
        let mut bad = bytes.clone();
        bad[..4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(Wavelets::read(&bad, n, 2).is_err());
        let pair_count = u32::from_le_bytes(bytes[4..8].try_into().expect("4 bytes")) as usize;
        let mut bad = bytes.clone();
        let code_offset_at = pairs_at + pair_count * 8 + 4;
        bad[code_offset_at..code_offset_at + 4].copy_from_slice(&0x7FFF_0000u32.to_le_bytes());
        assert!(Wavelets::read(&bad, n, 2).is_err());
        let mut bad = bytes.clone();
        bad[offset_at..offset_at + 4].copy_from_slice(&(-1.0f32).to_le_bytes());
        assert!(Wavelets::read(&bad, n, 2).is_err());
    }
}
