//! The uniform grid layout: `n^3` cubic cells over `[-R, R]^3`, sampled at cell centres.
//! Deposits use an exact 3D DDA (Amanatides and Woo 1987), so the track length in each
//! cell is exact; reads are trilinear between cell centres.

use glam::{UVec3, Vec3A};

use super::CellWeights;

/// A uniform grid of cells.
#[derive(Clone, Debug, PartialEq)]
pub struct GridLayout {
    /// Cells per axis.
    pub resolution: u32,
    /// Half the cube's edge, R (m).
    pub half_extent: f32,
}

impl GridLayout {
    /// Edge of one cell (m).
    pub fn cell_size(&self) -> f32 {
        2.0 * self.half_extent / self.resolution as f32
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        (self.resolution as usize).pow(3)
    }

    fn index(&self, c: UVec3) -> usize {
        let n = self.resolution as usize;
        c.x as usize + n * (c.y as usize + n * c.z as usize)
    }

    /// Centre of a cell, relative to the volume's centre.
    pub fn sample_position(&self, cell: usize) -> Vec3A {
        let n = self.resolution as usize;
        let c = Vec3A::new((cell % n) as f32, ((cell / n) % n) as f32, (cell / (n * n)) as f32);
        (c + 0.5) * self.cell_size() - self.half_extent
    }

    /// See [`super::VolumeLayout::deposit_segment`].
    pub fn deposit_segment(&self, start: Vec3A, end: Vec3A, mut deposit: impl FnMut(usize, f32)) {
        let delta = end - start;
        let length = delta.length();
        if length <= 0.0 || !length.is_finite() {
            return;
        }
        let direction = delta / length;
        // Clip to the cube (slab test).
        let inverse = direction.recip();
        let t0 = (Vec3A::splat(-self.half_extent) - start) * inverse;
        let t1 = (Vec3A::splat(self.half_extent) - start) * inverse;
        let t_enter = t0.min(t1).max_element().max(0.0);
        let t_exit = t0.max(t1).min_element().min(length);
        if t_enter >= t_exit {
            return;
        }
        let h = self.cell_size();
        let n = self.resolution as i32;
        let volume = h * h * h;
        let entry = start + direction * t_enter;
        let local = (entry + self.half_extent) / h;
        let mut cell = local
            .floor()
            .as_ivec3()
            .clamp(glam::IVec3::ZERO, glam::IVec3::splat(n - 1));
        let step = direction.signum().as_ivec3();
        let next_boundary = |axis: usize, c: i32| -> f32 {
            let d = direction[axis];
            if d == 0.0 {
                return f32::INFINITY;
            }
            let edge = if d > 0.0 { c + 1 } else { c } as f32 * h - self.half_extent;
            (edge - start[axis]) / d
        };
        let mut t_next = Vec3A::new(
            next_boundary(0, cell.x),
            next_boundary(1, cell.y),
            next_boundary(2, cell.z),
        );
        let t_delta = (Vec3A::splat(h) * inverse).abs();
        let mut t = t_enter;
        while t < t_exit {
            let axis = if t_next.x <= t_next.y && t_next.x <= t_next.z {
                0
            } else if t_next.y <= t_next.z {
                1
            } else {
                2
            };
            let t_leave = t_next[axis].min(t_exit);
            if t_leave > t {
                deposit(self.index(cell.as_uvec3()), (t_leave - t) / volume);
            }
            t = t_leave;
            cell[axis] += step[axis];
            t_next[axis] += t_delta[axis];
            if cell[axis] < 0 || cell[axis] >= n {
                break;
            }
        }
    }

    /// Trilinear weights of the eight cell centres around `point` (clamped at the
    /// faces), or `None` outside the cube.
    #[inline]
    pub fn interpolation(&self, point: Vec3A) -> Option<CellWeights> {
        if point.abs().max_element() > self.half_extent || !point.is_finite() {
            return None;
        }
        let n = self.resolution as i32;
        let continuous = (point + self.half_extent) * (self.resolution as f32 / (2.0 * self.half_extent)) - 0.5;
        let base = continuous.floor();
        let fraction = continuous - base;
        let base = base.as_ivec3();
        // Per axis: the two cell coordinates (clamped at the faces) as index offsets,
        // and their weights.
        let last = glam::IVec3::splat(n - 1);
        let low = base.clamp(glam::IVec3::ZERO, last);
        let high = (base + 1).clamp(glam::IVec3::ZERO, last);
        let stride = [1, n, n * n];
        let axis = |a: usize| {
            (
                [low[a] * stride[a], high[a] * stride[a]],
                [1.0 - fraction[a], fraction[a]],
            )
        };
        let ((xs, wx), (ys, wy), (zs, wz)) = (axis(0), axis(1), axis(2));
        let mut weights = CellWeights::default();
        for corner in 0..8 {
            let (i, j, k) = (corner & 1, (corner >> 1) & 1, corner >> 2);
            weights.push((xs[i] + ys[j] + zs[k]) as u32, wx[i] * wy[j] * wz[k]);
        }
        Some(weights)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dda_deposits_the_exact_clipped_length() {
        let grid = GridLayout {
            resolution: 8,
            half_extent: 2.0,
        };
        let volume = grid.cell_size().powi(3);
        // A diagonal segment running beyond the cube on both sides.
        let (a, b) = (Vec3A::new(-3.0, -2.5, -4.0), Vec3A::new(3.5, 2.2, 3.0));
        let mut total = 0.0;
        grid.deposit_segment(a, b, |_, w| total += w * volume);
        // Expected: the length of the segment inside the cube, by brute-force sampling.
        let steps = 200_000;
        let inside = (0..steps)
            .filter(|i| (a + (b - a) * ((*i as f32 + 0.5) / steps as f32)).abs().max_element() <= 2.0)
            .count();
        let expected = (b - a).length() * inside as f32 / steps as f32;
        assert!(
            (total - expected).abs() < 1e-3 * expected,
            "deposited {total}, expected {expected}"
        );
    }

    #[test]
    fn trilinear_weights_sum_to_one_and_hit_centres() {
        let grid = GridLayout {
            resolution: 4,
            half_extent: 1.0,
        };
        for cell in 0..grid.cell_count() {
            let w = grid.interpolation(grid.sample_position(cell)).expect("inside");
            let (c, weight) = w.iter().max_by(|a, b| a.1.total_cmp(&b.1)).expect("a weight");
            assert_eq!(c as usize, cell);
            assert!((weight - 1.0).abs() < 1e-5);
        }
        let w = grid.interpolation(Vec3A::new(0.1, -0.33, 0.7)).expect("inside");
        assert!((w.iter().map(|(_, w)| w).sum::<f32>() - 1.0).abs() < 1e-5);
        assert!(grid.interpolation(Vec3A::new(1.1, 0.0, 0.0)).is_none());
    }
}
