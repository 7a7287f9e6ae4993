//! The bake's deposit tables (Wyman, Hansen and Shirley 2004, sec. 4.2 step 3): 64-bit
//! fixed-point sums per cell and channel that the photons of one light sample add
//! into. Integer sums do not depend on the order or the grouping of the additions, so
//! every way of summing below gives the same bytes for any thread count.
//!
//! Small tables are summed per thread ([`ThreadTables`]): each thread fills its own
//! table and the tables are added up. Atomic adds on one small shared table were 20x
//! slower (the cells near a shell layout's centre are hot: 18 contended
//! read-modify-writes per shell step). But per-thread tables grow with the thread
//! count: a 512^3 directional grid is 6.4 GB of sums, and two of them made its bakes
//! peak near 16 GB. Tables beyond [`PER_THREAD_LIMIT_BYTES`] together are therefore one
//! [`SharedTable`] of atomic sums, where contention is rare, whose memory does not grow
//! with the threads and whose blocks are freed one by one while they are read out.
//! Both start as zero pages the system maps lazily: cells no photon reaches cost no
//! memory.

use std::sync::atomic::{AtomicU64, Ordering};

/// Largest total size (bytes) of the per-thread tables; larger bakes share one table.
pub(crate) const PER_THREAD_LIMIT_BYTES: usize = 1 << 30;

/// Cells per block of a [`SharedTable`] (2^16: 3 MB of directional sums).
const BLOCK_CELLS_LOG2: u32 = 16;

/// `v.round() as i64` (half away from zero, saturating, NaN to 0) without the call
/// into libm's `roundf` that `round` makes on the x86-64 baseline, which has no
/// rounding instruction before SSE4.1 (7.7% of a directional 256^3 wavelet bake's
/// profile; the wavelet codes round with it too). In f64, `v + 0.5 sign(v)` is exact
/// for every f32 below 2^52 (larger ones are even integers, which a tie rounds back
/// to), and `as` truncates it in one instruction.
#[inline(always)]
pub(crate) fn rounded(v: f32) -> i64 {
    let v = f64::from(v);
    (v + 0.5f64.copysign(v)) as i64
}

/// The fixed-point sums a cell keeps: one colour sum when every photon stays white
/// (the three channels would be equal) or three, then the three components of the
/// vector irradiance for directional storage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Channels {
    pub grey: bool,
    pub vector: bool,
}

impl Channels {
    /// Colour sums per cell.
    pub fn colours(self) -> usize {
        if self.grey { 1 } else { 3 }
    }

    /// Sums per cell.
    pub fn width(self) -> usize {
        self.colours() + if self.vector { 3 } else { 0 }
    }
}

/// Where a photon's deposits go: one fixed-point sum per (cell, channel).
pub(crate) trait Deposits {
    /// Adds `amounts` (two's complement for signed channels) to channels
    /// `first..first + N` of `cell`.
    fn add<const N: usize>(&mut self, cell: usize, first: usize, amounts: [u64; N]);
}

/// One thread's table: `width` sums per cell, cell-major.
pub(crate) struct ThreadTable {
    sums: Vec<u64>,
    width: usize,
}

impl ThreadTable {
    /// All sums zero.
    pub fn new(cells: usize, width: usize) -> Self {
        Self {
            sums: vec![0; cells * width],
            width,
        }
    }

    /// Adds another thread's table to this one.
    pub fn absorb(mut self, other: Self) -> Self {
        self.sums
            .iter_mut()
            .zip(other.sums)
            .for_each(|(sum, part)| *sum = sum.wrapping_add(part));
        self
    }

    /// The sums, cell-major.
    pub fn into_sums(self) -> impl Iterator<Item = u64> {
        self.sums.into_iter()
    }
}

impl Deposits for ThreadTable {
    #[inline(always)]
    fn add<const N: usize>(&mut self, cell: usize, first: usize, amounts: [u64; N]) {
        // One bounds check for the N sums.
        let base = cell * self.width + first;
        for (sum, amount) in self.sums[base..base + N].iter_mut().zip(amounts) {
            *sum = sum.wrapping_add(amount);
        }
    }
}

/// One table all threads add into with atomic adds, in blocks of 2^16 cells.
pub(crate) struct SharedTable {
    blocks: Vec<Vec<AtomicU64>>,
    width: usize,
}

impl SharedTable {
    /// All sums zero (lazily mapped zero pages).
    pub fn new(cells: usize, width: usize) -> Self {
        let block_cells = 1usize << BLOCK_CELLS_LOG2;
        let blocks = (0..cells.div_ceil(block_cells))
            .map(|block| {
                let in_block = (cells - block * block_cells).min(block_cells);
                bytemuck::zeroed_vec::<AtomicU64>(in_block * width)
            })
            .collect();
        Self { blocks, width }
    }

    /// The sums, cell-major; each block is freed once it has been read.
    pub fn into_sums(self) -> impl Iterator<Item = u64> {
        self.blocks
            .into_iter()
            .flat_map(|block| block.into_iter().map(AtomicU64::into_inner))
    }
}

impl Deposits for &SharedTable {
    #[inline(always)]
    fn add<const N: usize>(&mut self, cell: usize, first: usize, amounts: [u64; N]) {
        let block = &self.blocks[cell >> BLOCK_CELLS_LOG2];
        let offset = (cell & ((1 << BLOCK_CELLS_LOG2) - 1)) * self.width + first;
        for (sum, amount) in block[offset..offset + N].iter().zip(amounts) {
            // Relaxed: only the sums matter, and they are read after the threads join.
            sum.fetch_add(amount, Ordering::Relaxed);
        }
    }
}

/// Turns the cell-major sums of `cells` cells of `channels` into values: the colour
/// sums of each cell times its quantum (one sum read as all three channels when grey),
/// and the vector sums read as signed, else no vectors.
pub(crate) fn sums_to_cells(
    sums: impl Iterator<Item = u64>,
    channels: Channels,
    cells: usize,
    quantum: impl Fn(usize) -> f32,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let mut sums = sums.fuse();
    let mut next = || sums.next().unwrap_or(0);
    let mut values = Vec::with_capacity(cells);
    let mut vectors = Vec::with_capacity(if channels.vector { cells } else { 0 });
    for quantum in (0..cells).map(quantum) {
        let colour = if channels.grey {
            [next(); 3]
        } else {
            [next(), next(), next()]
        };
        values.push(colour.map(|sum| sum as f32 * quantum));
        if channels.vector {
            vectors.push([next(), next(), next()].map(|sum| sum as i64 as f32 * quantum));
        }
    }
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounded_is_round() {
        let mut specials = vec![
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.5,
            2.5,
            -2.5,
            0.499_999_97,
            -0.499_999_97,
            8_388_609.0,
            -8_388_609.0,
            16_777_217.0,
            1e30,
            -1e30,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        // Every 9973rd bit pattern: normals, subnormals, both signs.
        specials.extend((0..u32::MAX / 9973).map(|i| f32::from_bits(i * 9973)));
        specials.push(f32::NAN);
        for v in specials {
            assert_eq!(rounded(v), v.round() as i64, "{v:e}");
        }
    }

    #[test]
    fn shared_and_per_thread_sums_are_the_same() {
        let channels = Channels {
            grey: false,
            vector: true,
        };
        let (cells, width) = ((1 << BLOCK_CELLS_LOG2) + 77, channels.width());
        let adds: Vec<(usize, usize, [u64; 3])> = (0..20_000u64)
            .map(|i| {
                let cell = (i * 2_654_435_761 % cells as u64) as usize;
                let first = 3 * (i % 2) as usize;
                // Signed channels add negative amounts in two's complement.
                let amounts = [0, 1, 2].map(|c| {
                    if first == 3 {
                        (-((i + c) as i64)) as u64
                    } else {
                        (i + c) * 3
                    }
                });
                (cell, first, amounts)
            })
            .collect();
        let mut first = ThreadTable::new(cells, width);
        let mut second = ThreadTable::new(cells, width);
        let shared = SharedTable::new(cells, width);
        for (k, &(cell, channel, amounts)) in adds.iter().enumerate() {
            if k % 2 == 0 { &mut first } else { &mut second }.add(cell, channel, amounts);
            (&shared).add(cell, channel, amounts);
        }
        let quantum = |cell: usize| 1.0 + cell as f32 * 1e-3;
        let per_thread = sums_to_cells(first.absorb(second).into_sums(), channels, cells, quantum);
        let one_table = sums_to_cells(shared.into_sums(), channels, cells, quantum);
        assert_eq!(per_thread, one_table);
        assert!(per_thread.0.iter().any(|v| v[0] > 0.0));
        assert!(
            per_thread.1.iter().any(|v| v[0] < 0.0),
            "signed channels read back negative"
        );
    }

    #[test]
    fn a_grey_table_reads_back_as_three_equal_channels() {
        let cells = 100;
        let grey = Channels {
            grey: true,
            vector: true,
        };
        let colour = Channels { grey: false, ..grey };
        let mut one = ThreadTable::new(cells, grey.width());
        let mut three = ThreadTable::new(cells, colour.width());
        for i in 0..1000u64 {
            let cell = (i * 37 % cells as u64) as usize;
            one.add(cell, 0, [i]);
            three.add(cell, 0, [i; 3]);
            let vector = [i, (-(i as i64)) as u64, 2 * i];
            one.add(cell, grey.colours(), vector);
            three.add(cell, colour.colours(), vector);
        }
        let quantum = |cell: usize| 0.5 + cell as f32;
        let from_one = sums_to_cells(one.into_sums(), grey, cells, quantum);
        assert_eq!(from_one, sums_to_cells(three.into_sums(), colour, cells, quantum));
        assert!(from_one.0.iter().all(|v| v[0] == v[1] && v[1] == v[2]));
        assert!(from_one.1.iter().any(|v| v[1] < 0.0));
    }
}
