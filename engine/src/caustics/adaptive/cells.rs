//! Reading an adaptive grid's light at any cell and any point, whatever holds the
//! cells (the bake's sums or a stored sample): a cell of a level that a sample did not
//! split out takes the trilinear interpolation of the level above at its centre, and a
//! point reads the finest level that holds the cell around it, by trilinear
//! interpolation between that level's cell centres. The frame's decoded bricks take
//! their borders from these very reads, so every form of a sample gives the same light.

use glam::{IVec3, Vec3A};

use super::Light;
use super::layout::{AdaptiveShape, Refinement};

/// Cells that hold light.
pub(crate) trait Cells {
    /// The light of cell `index` of `level`, in the level's own numbering (level 0:
    /// packed coordinates; deeper: slot * r^3 + local index).
    fn cell(&self, level: u32, index: usize) -> Light;
}

/// A sample's cells with its shape and refinement.
pub(crate) struct Field<'a, C: Cells> {
    pub shape: &'a AdaptiveShape,
    pub refinement: &'a Refinement,
    pub cells: &'a C,
}

/// The eight trilinear weights of the corners of a cell at fractional offset `f`, with
/// the corners' offsets.
pub(crate) fn corners(f: Vec3A) -> [(IVec3, f32); 8] {
    let (g, f) = (Vec3A::ONE - f, f);
    [
        (IVec3::new(0, 0, 0), g.x * g.y * g.z),
        (IVec3::new(1, 0, 0), f.x * g.y * g.z),
        (IVec3::new(0, 1, 0), g.x * f.y * g.z),
        (IVec3::new(1, 1, 0), f.x * f.y * g.z),
        (IVec3::new(0, 0, 1), g.x * g.y * f.z),
        (IVec3::new(1, 0, 1), f.x * g.y * f.z),
        (IVec3::new(0, 1, 1), g.x * f.y * f.z),
        (IVec3::new(1, 1, 1), f.x * f.y * f.z),
    ]
}

impl<C: Cells> Field<'_, C> {
    /// The light of the cell at global coordinates `g` of `level` (beyond the grid: the
    /// nearest cell): its own, or the level above's interpolation at its centre.
    pub fn cell_light(&self, level: u32, g: IVec3) -> Light {
        let n = self.shape.cells_per_axis(level) as i32;
        let g = g.clamp(IVec3::ZERO, IVec3::splat(n - 1));
        match self.refinement.cell_index(self.shape, level, g) {
            Some(index) => self.cells.cell(level, index),
            None => {
                let r = self.shape.refinement as f32;
                self.trilinear(level - 1, (g.as_vec3a() + 0.5) / r)
            }
        }
    }

    /// The trilinear interpolation between the cell centres of `level` around `u`
    /// (coordinates in that level's cells: the cube spans 0 to its cells per axis).
    pub fn trilinear(&self, level: u32, u: Vec3A) -> Light {
        let v = u - 0.5;
        let base = v.floor();
        let origin = base.as_ivec3();
        let mut sum = Light::default();
        for (offset, weight) in corners(v - base) {
            if weight > 0.0 {
                sum.add_scaled(self.cell_light(level, origin + offset), weight);
            }
        }
        sum
    }

    /// The finest level that holds the cell around `d` (relative to the centre), and
    /// `d` in that level's cell coordinates.
    pub fn leaf(&self, d: Vec3A) -> (u32, Vec3A) {
        let mut u = (d + self.shape.half_extent) / self.shape.cell_size(0);
        let mut level = 0;
        while level < self.refinement.depth() {
            let n = self.shape.cells_per_axis(level) as i32;
            let cell = u.floor().as_ivec3().clamp(IVec3::ZERO, IVec3::splat(n - 1));
            let split = self
                .refinement
                .cell_index(self.shape, level, cell)
                .and_then(|index| self.refinement.child(level, index));
            if split.is_none() {
                break;
            }
            u *= self.shape.refinement as f32;
            level += 1;
        }
        (level, u)
    }

    /// The light at `d` (relative to the centre, inside the cube).
    pub fn light_at(&self, d: Vec3A) -> Light {
        let (level, u) = self.leaf(d);
        self.trilinear(level, u)
    }
}
