//! The concentric-shell layout (sec. 4.2): K spheres of radii `r_1 < ... < r_K = R`,
//! each sampled at the M vertices of a geodesic sphere. Direction to cell goes through
//! the geodesic's direction table, never a search.
//!
//! Deposits splat each step of a path segment with the same kernel reads interpolate
//! with (linear between the two shells around the radius, barycentric over the three
//! directions of the containing triangle), normalised by that kernel's volume, so a
//! read of a constant field returns it exactly.

use std::sync::Arc;

use glam::Vec3A;

use super::CellWeights;
use crate::caustics::geodesic::GeodesicSphere;

/// Concentric shells of geodesic directions.
#[derive(Clone, Debug)]
pub struct ShellLayout {
    radii: Vec<f32>,
    directions: Arc<GeodesicSphere>,
    /// Solid angle (sr) of each direction's barycentric support.
    solid_angles: Vec<f32>,
    /// Radial kernel volume of each shell, `integral w_k(rho) rho^2 drho` (m^3/sr).
    radial_volumes: Vec<f32>,
    /// Mean angular spacing of the directions (rad).
    angular_spacing: f32,
}

/// `integral_a^b w(rho) rho^2 drho` for the ramp rising from 0 at a to 1 at b.
fn rising(a: f32, b: f32) -> f32 {
    let f = |r: f32| r.powi(4) / 4.0 - a * r.powi(3) / 3.0;
    (f(b) - f(a)) / (b - a)
}

/// Same for the ramp falling from 1 at a to 0 at b.
fn falling(a: f32, b: f32) -> f32 {
    let f = |r: f32| b * r.powi(3) / 3.0 - r.powi(4) / 4.0;
    (f(b) - f(a)) / (b - a)
}

impl ShellLayout {
    /// Shells at `radii` (strictly increasing, positive, finite) sampled with the
    /// vertices of the level-`direction_level` geodesic sphere.
    pub fn new(radii: Vec<f32>, direction_level: u32) -> Result<Self, String> {
        if radii.len() < 2 {
            return Err(format!("shells need at least 2 radii, got {}", radii.len()));
        }
        if !radii.iter().all(|r| r.is_finite() && *r > 0.0) || radii.windows(2).any(|w| w[1] <= w[0]) {
            return Err(format!(
                "shell radii must be positive and strictly increasing: {radii:?}"
            ));
        }
        let directions = Arc::new(GeodesicSphere::new(direction_level));
        let solid_angles = directions.vertex_solid_angles();
        let k = radii.len();
        let radial_volumes = (0..k)
            .map(|i| {
                let inner = if i == 0 {
                    radii[0].powi(3) / 3.0
                } else {
                    rising(radii[i - 1], radii[i])
                };
                let outer = if i + 1 < k {
                    falling(radii[i], radii[i + 1])
                } else {
                    0.0
                };
                inner + outer
            })
            .collect();
        let angular_spacing = (4.0 * std::f32::consts::PI / solid_angles.len() as f32).sqrt();
        Ok(Self {
            radii,
            directions,
            solid_angles,
            radial_volumes,
            angular_spacing,
        })
    }

    /// The shell radii (m).
    pub fn radii(&self) -> &[f32] {
        &self.radii
    }

    /// Subdivision level of the shells' geodesic directions.
    pub fn direction_level(&self) -> u32 {
        self.directions.level()
    }

    /// Directions per shell.
    pub fn directions_per_shell(&self) -> usize {
        self.solid_angles.len()
    }

    /// Radius of the outermost shell, R (m).
    pub fn outer_radius(&self) -> f32 {
        self.radii[self.radii.len() - 1]
    }

    /// Number of cells: shells x directions.
    pub fn cell_count(&self) -> usize {
        self.radii.len() * self.solid_angles.len()
    }

    /// Position of cell `cell` = shell * M + direction, relative to the centre.
    pub fn sample_position(&self, cell: usize) -> Vec3A {
        let m = self.solid_angles.len();
        self.directions.vertices()[cell % m] * self.radii[cell / m]
    }

    /// Smallest kernel volume of any cell (m^3).
    pub fn min_cell_volume(&self) -> f32 {
        let radial = self.radial_volumes.iter().copied().fold(f32::INFINITY, f32::min);
        let angular = self.solid_angles.iter().copied().fold(f32::INFINITY, f32::min);
        radial * angular
    }

    /// The (shell, weight) pairs of radius `rho`, and the radial spacing there.
    fn radial_weights(&self, rho: f32) -> Option<([(usize, f32); 2], f32)> {
        let outer = self.outer_radius();
        if rho.is_nan() || rho > outer {
            return None;
        }
        if rho <= self.radii[0] {
            return Some(([(0, 1.0), (0, 0.0)], self.radii[0]));
        }
        let upper = self.radii.partition_point(|&r| r < rho).min(self.radii.len() - 1);
        let (a, b) = (self.radii[upper - 1], self.radii[upper]);
        let t = (rho - a) / (b - a);
        Some(([(upper - 1, 1.0 - t), (upper, t)], b - a))
    }

    /// See [`super::VolumeLayout::deposit_segment`].
    pub fn deposit_segment(&self, start: Vec3A, end: Vec3A, mut deposit: impl FnMut(usize, f32)) {
        let delta = end - start;
        let length = delta.length();
        if length <= 0.0 || !length.is_finite() {
            return;
        }
        let d = delta / length;
        // Clip to the ball of radius R: |start + t d|^2 = R^2.
        let outer = self.outer_radius();
        let b = start.dot(d);
        let c = start.length_squared() - outer * outer;
        let discriminant = b * b - c;
        if discriminant <= 0.0 {
            return;
        }
        let root = discriminant.sqrt();
        let (t0, t1) = ((-b - root).max(0.0), (-b + root).min(length));
        let m = self.solid_angles.len();
        let mut t = t0;
        let mut face = u32::MAX;
        while t < t1 {
            let rho = (start + d * t).length();
            let Some((_, spacing)) = self.radial_weights(rho.min(outer)) else {
                break;
            };
            // Half the local cell size, so each cell sees several quadrature points.
            let step = (0.5 * spacing.min(rho.max(self.radii[0]) * self.angular_spacing)).min(t1 - t);
            let point = start + d * (t + 0.5 * step);
            t += step;
            let Some((radial, _)) = self.radial_weights(point.length()) else {
                continue;
            };
            let direction = point.normalize_or(Vec3A::Y);
            // Consecutive steps are close: walking from the last face takes a step or two.
            let triangle = if face == u32::MAX {
                self.directions.containing_triangle(direction)
            } else {
                self.directions.containing_triangle_from(face, direction)
            };
            face = triangle.face;
            for (shell, wr) in radial {
                if wr <= 0.0 {
                    continue;
                }
                for (&direction, &wa) in triangle.vertices.iter().zip(&triangle.weights) {
                    let kernel = self.radial_volumes[shell] * self.solid_angles[direction as usize];
                    deposit(shell * m + direction as usize, step * wr * wa / kernel);
                }
            }
        }
    }

    /// Radial-linear, barycentric-angular weights of the six cells around `point`, or
    /// `None` outside the outer shell.
    pub fn interpolation(&self, point: Vec3A) -> Option<CellWeights> {
        let (radial, _) = self.radial_weights(point.length())?;
        let triangle = self.directions.containing_triangle(point.normalize_or(Vec3A::Y));
        let m = self.solid_angles.len();
        let mut weights = CellWeights::default();
        for (shell, wr) in radial {
            for (&direction, &wa) in triangle.vertices.iter().zip(&triangle.weights) {
                weights.push((shell * m + direction as usize) as u32, wr * wa);
            }
        }
        Some(weights)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uniform_beam_reads_back_its_fluence() {
        // Parallel segments filling the ball uniformly: fluence (track length per
        // volume) is the same everywhere, so every cell should read the same value.
        let shells = ShellLayout::new(vec![0.5, 1.0, 1.5, 2.0], 2).expect("valid radii");
        let mut table = vec![0.0f64; shells.cell_count()];
        let side = 400;
        let spacing = 4.4 / side as f32;
        for i in 0..side {
            for j in 0..side {
                let x = -2.2 + (i as f32 + 0.5) * spacing;
                let z = -2.2 + (j as f32 + 0.5) * spacing;
                shells.deposit_segment(Vec3A::new(x, 3.0, z), Vec3A::new(x, -3.0, z), |cell, w| {
                    table[cell] += f64::from(w) * f64::from(spacing * spacing)
                });
            }
        }
        // Each segment is a tube of cross-section spacing^2: fluence 1 everywhere.
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for (cell, &value) in table.iter().enumerate() {
            if shells.sample_position(cell).length() < 1.9 {
                lo = lo.min(value);
                hi = hi.max(value);
            }
        }
        assert!(
            lo > 0.93 && hi < 1.07,
            "fluence read back in [{lo}, {hi}], expected 1 within 7%"
        );
    }
}
