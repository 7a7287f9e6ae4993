//! Where a caustic volume keeps its samples (sec. 4.2): a uniform grid over the cube
//! `[-R, R]^3`, or concentric shells of geodesic directions. Each layout knows how a
//! photon path segment deposits into its cells and how a point reads them back.

mod grid;
mod shells;

pub use grid::GridLayout;
pub use shells::ShellLayout;

use glam::Vec3A;

/// Up to eight (cell, weight) pairs: how a point blends the cells around it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CellWeights {
    /// Cell indices; the first `len` are valid.
    pub cells: [u32; 8],
    /// Weights, summing to 1 over the first `len`.
    pub weights: [f32; 8],
    /// How many pairs are valid.
    pub len: usize,
}

impl CellWeights {
    fn push(&mut self, cell: u32, weight: f32) {
        if weight > 0.0 && self.len < 8 {
            self.cells[self.len] = cell;
            self.weights[self.len] = weight;
            self.len += 1;
        }
    }

    /// The valid pairs.
    #[inline]
    pub fn iter(&self) -> impl Iterator<Item = (u32, f32)> + '_ {
        self.cells[..self.len]
            .iter()
            .copied()
            .zip(self.weights[..self.len].iter().copied())
    }
}

/// A layout of sample cells around the object's centre (positions relative to it).
#[derive(Clone, Debug)]
pub enum VolumeLayout {
    /// Uniform grid.
    Grid(GridLayout),
    /// Concentric shells.
    Shells(ShellLayout),
}

impl VolumeLayout {
    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        match self {
            VolumeLayout::Grid(g) => g.cell_count(),
            VolumeLayout::Shells(s) => s.cell_count(),
        }
    }

    /// Where cell `cell` is sampled, relative to the centre.
    pub fn sample_position(&self, cell: usize) -> Vec3A {
        match self {
            VolumeLayout::Grid(g) => g.sample_position(cell),
            VolumeLayout::Shells(s) => s.sample_position(cell),
        }
    }

    /// Radius of the sampled region (metres): the grid's half extent or the outer shell.
    pub fn radius(&self) -> f32 {
        match self {
            VolumeLayout::Grid(g) => g.half_extent,
            VolumeLayout::Shells(s) => s.outer_radius(),
        }
    }

    /// Volume (m^3) that cell `cell`'s deposits are divided by.
    pub fn cell_volume(&self, cell: usize) -> f32 {
        match self {
            VolumeLayout::Grid(g) => g.cell_size().powi(3),
            VolumeLayout::Shells(s) => s.cell_volume(cell),
        }
    }

    /// The radius of the ball around the centre whose deposits go only to cells that
    /// points closer than `solid_radius` read (0 when there is none): a point on a
    /// shell interval's piece weighs the interval's two shells, each read from the
    /// intervals either side of it; a grid cell's track is read within a cell of its
    /// centre (trilinear), so within `1.5 sqrt(3)` cells of the track.
    pub fn unread_radius(&self, solid_radius: f32) -> f32 {
        match self {
            VolumeLayout::Grid(g) => (solid_radius - 1.5 * 3f32.sqrt() * g.cell_size()).max(0.0),
            VolumeLayout::Shells(s) => {
                // The largest r_m with r_(m+1) <= solid_radius.
                let within = s.radii().iter().filter(|&&r| r <= solid_radius).count();
                within.checked_sub(2).map_or(0.0, |m| s.radii()[m])
            }
        }
    }

    /// Calls `deposit(cell, weight)` for the segment from `start` to `end` (relative to
    /// the centre), where `weight` is the length the segment spends in the cell's
    /// support divided by the cell's volume (1/m^2): the track-length estimator's
    /// `l / V`. Parts outside the region deposit nothing.
    pub fn deposit_segment(&self, start: Vec3A, end: Vec3A, deposit: impl FnMut(usize, f32)) {
        match self {
            VolumeLayout::Grid(g) => g.deposit_segment(start, end, deposit),
            VolumeLayout::Shells(s) => s.deposit_segment(start, end, deposit),
        }
    }

    /// The cells a point blends (trilinear on the grid; radial-linear and barycentric
    /// on shells), or `None` outside the region.
    #[inline]
    pub fn interpolation(&self, point: Vec3A) -> Option<CellWeights> {
        match self {
            VolumeLayout::Grid(g) => g.interpolation(point),
            VolumeLayout::Shells(s) => s.interpolation(point),
        }
    }
}
