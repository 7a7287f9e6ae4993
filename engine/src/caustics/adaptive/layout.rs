//! Where an adaptive volume's cells are. Level 0 is a grid of `C^3` cubic cells over
//! `[-R, R]^3`; each further level `l` splits some cells of level `l - 1` into bricks
//! of `r^3` cells, so a level-`l` cell has edge `2R / (C r^l)`. A light sample's bake
//! decides which cells to split ([`super::refine`]); the bake then deposits every
//! photon track into every cell it crosses at every level (an exact nested DDA,
//! Amanatides and Woo 1987), so each cell gets the track length it holds.
//!
//! Cells are numbered for the deposit tables level by level: the `C^3` cells of level
//! 0 (`x + C (y + C z)`), then the bricks of level 1 in the order of their slots,
//! `r^3` cells each, then those of level 2, and so on. Bricks are identified by their
//! parent cell's global coordinates at the level above (`x + n (y + n z)` with `n`
//! that level's cells per axis).

use glam::{IVec3, Vec3A};

/// The most levels of refinement.
pub const MAX_LEVELS: u32 = 3;

/// The most cells per axis at the finest level.
pub const MAX_FINEST_CELLS: u32 = 1024;

/// The shape shared by every light sample of an adaptive volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveShape {
    /// Level-0 cells per axis, C.
    pub coarse: u32,
    /// Cells per axis of a brick: how much each level splits a cell, r.
    pub refinement: u32,
    /// Levels of refinement below level 0, L.
    pub levels: u32,
    /// Half the cube's edge, R (m).
    pub half_extent: f32,
}

impl AdaptiveShape {
    /// Whether the sizes are in range: C >= 2, r >= 2, L <= [`MAX_LEVELS`], at most
    /// [`MAX_FINEST_CELLS`] cells per axis at the finest level, and R finite above 0.
    pub fn is_valid(&self) -> bool {
        let finest = u64::from(self.coarse) * u64::from(self.refinement).pow(self.levels);
        self.coarse >= 2
            && self.refinement >= 2
            && self.levels <= MAX_LEVELS
            && finest <= u64::from(MAX_FINEST_CELLS)
            && self.half_extent.is_finite()
            && self.half_extent > 0.0
    }

    /// Cells per axis at `level`.
    pub fn cells_per_axis(&self, level: u32) -> u32 {
        self.coarse * self.refinement.pow(level)
    }

    /// Edge of a cell at `level` (m).
    pub fn cell_size(&self, level: u32) -> f32 {
        2.0 * self.half_extent / self.cells_per_axis(level) as f32
    }

    /// Number of level-0 cells, `C^3`.
    pub fn coarse_cells(&self) -> usize {
        (self.coarse as usize).pow(3)
    }

    /// Cells per brick, `r^3`.
    pub fn brick_cells(&self) -> usize {
        (self.refinement as usize).pow(3)
    }

    /// Packs global coordinates at `level` (each in range) into one index.
    pub fn pack(&self, level: u32, c: IVec3) -> u32 {
        let n = self.cells_per_axis(level);
        c.x as u32 + n * (c.y as u32 + n * c.z as u32)
    }

    /// The global coordinates packed in `index` at `level`.
    pub fn unpack(&self, level: u32, index: u32) -> IVec3 {
        let n = self.cells_per_axis(level);
        IVec3::new((index % n) as i32, ((index / n) % n) as i32, (index / (n * n)) as i32)
    }

    /// The index of local cell `c` of a brick (each coordinate below r).
    pub fn local(&self, c: IVec3) -> usize {
        let r = self.refinement as usize;
        c.x as usize + r * (c.y as usize + r * c.z as usize)
    }

    /// The local cell of index `local` of a brick.
    pub fn unlocal(&self, local: usize) -> IVec3 {
        let r = self.refinement as usize;
        IVec3::new((local % r) as i32, ((local / r) % r) as i32, (local / (r * r)) as i32)
    }

    /// Centre of the cell at global coordinates `c` of `level`, relative to the
    /// volume's centre.
    pub fn centre(&self, level: u32, c: IVec3) -> Vec3A {
        (c.as_vec3a() + 0.5) * self.cell_size(level) - self.half_extent
    }
}

/// The slot of a cell that is not split.
pub const NOT_SPLIT: u32 = u32::MAX;

/// Which cells one light sample splits, and the tables that find them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Refinement {
    /// Per level 1 to L, each brick's parent (packed global coordinates at the level
    /// above), ascending; the position is the brick's slot.
    parents: Vec<Vec<u32>>,
    /// Per level 0 to L - 1, for each cell of the level (level 0: its packed index;
    /// deeper: slot * r^3 + local index), the slot of its brick at the next level, or
    /// [`NOT_SPLIT`].
    children: Vec<Vec<u32>>,
}

impl Refinement {
    /// The refinement of `shape` splitting, per level 1 to L, the cells `parents[l-1]`
    /// (packed global coordinates at level `l - 1`; any order). A parent beyond the
    /// grid, or whose own cell is not split at the level above, is dropped, as are
    /// the levels beyond the shape's. Deterministic.
    pub fn new(shape: &AdaptiveShape, parents: &[Vec<u32>]) -> Self {
        let mut refinement = Self {
            parents: Vec::new(),
            children: vec![vec![NOT_SPLIT; shape.coarse_cells()]],
        };
        for (l, wanted) in parents.iter().enumerate().take(shape.levels as usize) {
            let level = l as u32 + 1;
            let above = level - 1;
            let limit = shape.cells_per_axis(above).pow(3);
            let mut kept: Vec<u32> = wanted
                .iter()
                .copied()
                .filter(|&p| p < limit && refinement.cell_index(shape, above, shape.unpack(above, p)).is_some())
                .collect();
            kept.sort_unstable();
            kept.dedup();
            if kept.is_empty() {
                break;
            }
            for (slot, &parent) in kept.iter().enumerate() {
                if let Some(cell) = refinement.cell_index(shape, above, shape.unpack(above, parent)) {
                    refinement.children[above as usize][cell] = slot as u32;
                }
            }
            refinement
                .children
                .push(vec![NOT_SPLIT; kept.len() * shape.brick_cells()]);
            refinement.parents.push(kept);
        }
        // The finest level's cells split into nothing: no table for them.
        refinement.children.truncate(refinement.parents.len());
        if refinement.children.is_empty() {
            refinement.children.push(vec![NOT_SPLIT; shape.coarse_cells()]);
        }
        refinement
    }

    /// Levels below level 0 that hold bricks.
    pub fn depth(&self) -> u32 {
        self.parents.len() as u32
    }

    /// The parents of level `level`'s bricks (1 to depth), in slot order.
    pub fn parents(&self, level: u32) -> &[u32] {
        level
            .checked_sub(1)
            .and_then(|l| self.parents.get(l as usize))
            .map_or(&[], Vec::as_slice)
    }

    /// Bricks in all levels.
    pub fn brick_count(&self) -> usize {
        self.parents.iter().map(Vec::len).sum()
    }

    /// The slot at `level + 1` of the brick that splits cell `cell` of `level` (in the
    /// level's own numbering), if it is split.
    pub fn child(&self, level: u32, cell: usize) -> Option<u32> {
        let slot = *self.children.get(level as usize)?.get(cell)?;
        (slot != NOT_SPLIT).then_some(slot)
    }

    /// The index of the cell at global coordinates `g` of `level` in the level's own
    /// numbering (level 0: packed; deeper: slot * r^3 + local), if that cell exists:
    /// its parent is split.
    pub fn cell_index(&self, shape: &AdaptiveShape, level: u32, g: IVec3) -> Option<usize> {
        let n = shape.cells_per_axis(level) as i32;
        if g.cmplt(IVec3::ZERO).any() || g.cmpge(IVec3::splat(n)).any() {
            return None;
        }
        if level == 0 {
            return Some(shape.pack(0, g) as usize);
        }
        let r = shape.refinement as i32;
        let parent = g.div_euclid(IVec3::splat(r));
        let above = self.cell_index(shape, level - 1, parent)?;
        let slot = self.child(level - 1, above)?;
        Some(slot as usize * shape.brick_cells() + shape.local(g - parent * r))
    }
}

/// One light sample's cells: the shape and its refinement, numbered for the deposit
/// tables.
#[derive(Clone, Debug)]
pub struct AdaptiveLayout {
    /// The shared shape.
    pub shape: AdaptiveShape,
    /// The sample's refinement.
    pub refinement: Refinement,
    /// Per level, the deposit index of its first cell.
    starts: Vec<usize>,
}

impl AdaptiveLayout {
    /// The cells of `shape` under `refinement`.
    pub fn new(shape: AdaptiveShape, refinement: Refinement) -> Self {
        let mut starts = vec![0, shape.coarse_cells()];
        for level in 1..=refinement.depth() {
            let last = starts[starts.len() - 1];
            starts.push(last + refinement.parents(level).len() * shape.brick_cells());
        }
        Self {
            shape,
            refinement,
            starts,
        }
    }

    /// Deposit cells in all levels.
    pub fn cell_count(&self) -> usize {
        self.starts[self.starts.len() - 1]
    }

    /// The deposit indices of each level's cells: level `l` spans
    /// `starts()[l]..starts()[l + 1]`.
    pub fn starts(&self) -> &[usize] {
        &self.starts
    }

    /// Calls `deposit(cell, weight)` for the segment from `start` to `end` (relative to
    /// the centre): every cell it crosses at every level, with `weight` the length
    /// inside the cell over the cell's volume (1/m^2).
    pub fn deposit_segment(&self, start: Vec3A, end: Vec3A, mut deposit: impl FnMut(usize, f32)) {
        let delta = end - start;
        let length = delta.length();
        if length <= 0.0 || !length.is_finite() {
            return;
        }
        let direction = delta / length;
        let r = self.shape.half_extent;
        let inverse = direction.recip();
        let t0 = (Vec3A::splat(-r) - start) * inverse;
        let t1 = (Vec3A::splat(r) - start) * inverse;
        let t_enter = t0.min(t1).max_element().max(0.0);
        let t_exit = t0.max(t1).min_element().min(length);
        if t_enter >= t_exit {
            return;
        }
        let ray = Ray { start, direction };
        let region = Region {
            level: 0,
            first: 0,
            origin: Vec3A::splat(-r),
            cells: self.shape.coarse as i32,
        };
        self.deposit_region(&ray, region, (t_enter, t_exit), &mut deposit);
    }

    /// Deposits the ray's part `span` in `region` (the level-0 grid or one brick) and,
    /// where it crosses split cells, in their bricks.
    fn deposit_region(&self, ray: &Ray, region: Region, span: (f32, f32), deposit: &mut impl FnMut(usize, f32)) {
        let level = region.level;
        let h = self.shape.cell_size(level);
        let volume = h * h * h;
        let r = self.shape.refinement as i32;
        ray.walk(region.origin, h, region.cells, span, |cell, a, b| {
            let own = region.first
                + if level == 0 {
                    self.shape.pack(0, cell) as usize
                } else {
                    self.shape.local(cell)
                };
            deposit(self.starts[level as usize] + own, (b - a) / volume);
            if let Some(slot) = self.refinement.child(level, own) {
                let inner = Region {
                    level: level + 1,
                    first: slot as usize * self.shape.brick_cells(),
                    origin: region.origin + cell.as_vec3a() * h,
                    cells: r,
                };
                self.deposit_region(ray, inner, (a, b), deposit);
            }
        });
    }
}

/// A part of one level that a walk crosses: the level-0 grid, or one brick.
#[derive(Clone, Copy)]
struct Region {
    level: u32,
    /// The level's own index of the region's first cell.
    first: usize,
    /// Lowest corner (m, relative to the centre).
    origin: Vec3A,
    /// Cells per axis.
    cells: i32,
}

/// A line `start + t direction` (unit direction).
struct Ray {
    start: Vec3A,
    direction: Vec3A,
}

impl Ray {
    /// Calls `visit(cell, t_in, t_out)` for every cell of the grid of `n^3` cubes of
    /// edge `h` with lowest corner `origin` that the ray crosses between `t_in` and
    /// `t_out` (which lie inside the grid), in order.
    fn walk(&self, origin: Vec3A, h: f32, n: i32, (t_in, t_out): (f32, f32), mut visit: impl FnMut(IVec3, f32, f32)) {
        let entry = self.start + self.direction * t_in;
        let mut cell = ((entry - origin) / h)
            .floor()
            .as_ivec3()
            .clamp(IVec3::ZERO, IVec3::splat(n - 1));
        let step = self.direction.signum().as_ivec3();
        let next_boundary = |axis: usize, c: i32| -> f32 {
            let d = self.direction[axis];
            if d == 0.0 {
                return f32::INFINITY;
            }
            let edge = origin[axis] + if d > 0.0 { c + 1 } else { c } as f32 * h;
            (edge - self.start[axis]) / d
        };
        let mut t_next = Vec3A::new(
            next_boundary(0, cell.x),
            next_boundary(1, cell.y),
            next_boundary(2, cell.z),
        );
        let t_delta = (Vec3A::splat(h) / self.direction).abs();
        let mut t = t_in;
        while t < t_out {
            let axis = if t_next.x <= t_next.y && t_next.x <= t_next.z {
                0
            } else if t_next.y <= t_next.z {
                1
            } else {
                2
            };
            let t_leave = t_next[axis].min(t_out);
            if t_leave > t {
                visit(cell, t, t_leave);
            }
            t = t_leave;
            cell[axis] += step[axis];
            t_next[axis] += t_delta[axis];
            if cell[axis] < 0 || cell[axis] >= n {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape() -> AdaptiveShape {
        AdaptiveShape {
            coarse: 6,
            refinement: 3,
            levels: 2,
            half_extent: 1.5,
        }
    }

    /// The length a segment spends inside the box `[lo, hi)`, by fine sampling.
    fn length_inside(a: Vec3A, b: Vec3A, lo: Vec3A, hi: Vec3A) -> f32 {
        let steps = 400_000;
        let inside = (0..steps)
            .filter(|i| {
                let p = a + (b - a) * ((*i as f32 + 0.5) / steps as f32);
                p.cmpge(lo).all() && p.cmplt(hi).all()
            })
            .count();
        (b - a).length() * inside as f32 / steps as f32
    }

    /// Refines coarse cells (2, 3, 2) and (0, 0, 0), and at level 1 one cell of the
    /// first and one whose parent is not split (dropped).
    fn refinement(shape: &AdaptiveShape) -> Refinement {
        let middle = shape.pack(0, IVec3::new(2, 3, 2));
        let inner = shape.pack(1, IVec3::new(7, 10, 8));
        let orphan = shape.pack(1, IVec3::new(17, 17, 17));
        Refinement::new(shape, &[vec![middle, 0, middle], vec![inner, orphan]])
    }

    #[test]
    fn refinements_keep_only_cells_whose_parents_are_split() {
        let shape = shape();
        let refinement = refinement(&shape);
        assert_eq!(refinement.depth(), 2);
        assert_eq!(refinement.parents(1).len(), 2, "duplicates dropped");
        assert_eq!(
            refinement.parents(2),
            &[shape.pack(1, IVec3::new(7, 10, 8))],
            "orphans dropped"
        );
        assert!(refinement.cell_index(&shape, 1, IVec3::new(7, 10, 8)).is_some());
        assert!(refinement.cell_index(&shape, 1, IVec3::new(17, 17, 17)).is_none());
        assert!(refinement.cell_index(&shape, 2, IVec3::new(21, 30, 24)).is_some());
        assert!(refinement.cell_index(&shape, 2, IVec3::new(0, 0, 0)).is_none());
        assert_eq!(Refinement::new(&shape, &[]).depth(), 0);
    }

    #[test]
    fn every_level_gets_the_exact_track_length() {
        let shape = shape();
        let layout = AdaptiveLayout::new(shape, refinement(&shape));
        let (a, b) = (Vec3A::new(-2.0, -1.7, -2.2), Vec3A::new(1.9, 1.6, 1.1));
        // Through the level-2 brick inside coarse cell (2, 3, 2).
        let through = shape.centre(2, IVec3::new(22, 31, 25));
        for (a, b) in [(a, b), (a, through + (through - a) * 0.3)] {
            let mut per_cell = vec![0.0f32; layout.cell_count()];
            layout.deposit_segment(a, b, |cell, weight| per_cell[cell] += weight);
            let inside = length_inside(a, b, Vec3A::splat(-1.5), Vec3A::splat(1.5));
            for level in 0..=2u32 {
                let h = shape.cell_size(level);
                let span = layout.starts()[level as usize]..layout.starts()[level as usize + 1];
                let total: f32 = per_cell[span.clone()].iter().map(|w| w * h * h * h).sum();
                // Within the level's region: the whole cube at level 0, the bricks below.
                let expected: f32 = if level == 0 {
                    inside
                } else {
                    layout
                        .refinement
                        .parents(level)
                        .iter()
                        .map(|&p| {
                            let lo =
                                shape.centre(level - 1, shape.unpack(level - 1, p)) - 0.5 * shape.cell_size(level - 1);
                            length_inside(a, b, lo, lo + shape.cell_size(level - 1))
                        })
                        .sum()
                };
                assert!(
                    (total - expected).abs() < 3e-3 * inside,
                    "level {level}: {total} vs {expected}"
                );
            }
            // One level-2 cell by sampling.
            let g = IVec3::new(22, 31, 25);
            if let Some(cell) = layout.refinement.cell_index(&shape, 2, g) {
                let h = shape.cell_size(2);
                let lo = shape.centre(2, g) - 0.5 * h;
                let sampled = length_inside(a, b, lo, lo + h);
                let got = per_cell[layout.starts()[2] + cell] * h * h * h;
                assert!((got - sampled).abs() < 2e-3 + 2e-2 * sampled, "{got} vs {sampled}");
            }
        }
    }

    #[test]
    fn segments_outside_or_degenerate_deposit_nothing() {
        let layout = AdaptiveLayout::new(shape(), Refinement::default());
        let mut any = false;
        for (a, b) in [
            (Vec3A::new(2.0, 2.0, 2.0), Vec3A::new(3.0, 2.0, 2.0)),
            (Vec3A::ZERO, Vec3A::ZERO),
            (Vec3A::ZERO, Vec3A::splat(f32::NAN)),
        ] {
            layout.deposit_segment(a, b, |_, _| any = true);
        }
        assert!(!any);
        assert!(shape().is_valid());
        assert!(!AdaptiveShape { levels: 5, ..shape() }.is_valid());
    }
}
