//! The concentric-shell layout (sec. 4.2): K spheres of radii `r_1 < ... < r_K = R`,
//! each sampled at the M vertices of a geodesic sphere. Direction to cell goes through
//! the geodesic's direction table, radius to shell through a table of equal bins of
//! radius: neither bisects.
//!
//! Deposits spread a path segment with the same kernel reads interpolate with (linear
//! between the two shells around the radius, barycentric over the three directions of
//! the containing triangle), normalised by that kernel's volume, so a read of a
//! constant field returns it. The segment is cut exactly where it crosses a shell
//! (ray-sphere roots) or a triangle edge (a great-circle plane through the centre);
//! inside each piece the six cells are fixed and 2-point Gauss quadrature integrates
//! the kernel (the midpoint rule read a uniform beam back up to 18% high: along a
//! chord neither the radius nor the barycentric weights are linear in t, though the
//! edge planes' products with the point are, which the walk uses). A cell's weight is
//! held while consecutive pieces blend it and deposited once they leave it. Shell
//! deposits cost ~10x a grid DDA: a chord near the centre crosses many of the small
//! triangles there.

use std::sync::Arc;

use glam::Vec3A;

use super::CellWeights;

use crate::caustics::geodesic::GeodesicSphere;

/// Walk starts remembered per thread: one slot per layout (the order layouts were
/// made in, modulo this), so scenes with several emitters (whose lookups at one hit
/// alternate) keep each layout's own previous face.
const HINT_SLOTS: usize = 8;

/// Equal bins of radius over `[0, R]` in [`ShellLayout::radial_starts`]: more than the
/// shells, so a lookup's radius is a bin and a step or two from its interval.
const RADIAL_BINS: usize = 512;

/// Layouts made so far, which numbers their hint slots.
static LAYOUTS_MADE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

thread_local! {
    /// The face the last lookup on this thread landed in, per slot (a walk start,
    /// nothing more).
    static PREVIOUS_FACE: [std::cell::Cell<u32>; HINT_SLOTS] = const { [const { std::cell::Cell::new(0) }; HINT_SLOTS] };
}

/// The line `start + d t` (unit `d`) of a deposited segment, in the layout's frame.
struct Line {
    start: Vec3A,
    d: Vec3A,
    /// `start . d`: the line is nearest the centre at `t = -b`.
    b: f32,
    /// The squared distance of the line from the centre, from a cross product (the
    /// difference `|start|^2 - b^2` cancels for lines through the centre).
    h_squared: f32,
}

impl Line {
    fn new(start: Vec3A, d: Vec3A) -> Self {
        Self {
            start,
            d,
            b: start.dot(d),
            h_squared: start.cross(d).length_squared(),
        }
    }

    fn point(&self, t: f32) -> Vec3A {
        self.start + self.d * t
    }

    /// Distance from the centre at `t`.
    fn rho(&self, t: f32) -> f32 {
        let along = t + self.b;
        (self.h_squared + along * along).sqrt()
    }

    /// Where the line is at distance `radius` from the centre (near, far), if it
    /// reaches it.
    fn roots(&self, radius: f32) -> Option<(f32, f32)> {
        let discriminant = radius * radius - self.h_squared;
        if discriminant <= 0.0 {
            return None;
        }
        let root = discriminant.sqrt();
        Some((-self.b - root, -self.b + root))
    }
}

/// A face of the geodesic with its three edge planes along a [`Line`]: each plane's
/// product with the line's point is `at_start + rate t`, linear in t, so a piece's
/// face test, exit and barycentric weights need no dot products.
struct FaceOnLine {
    face: u32,
    at_start: [f32; 3],
    rate: [f32; 3],
    /// The face's three directions (cell indices within a shell) and the reciprocals
    /// of their solid angles, read once per face instead of once per piece.
    vertices: [u32; 3],
    inverse_solid_angles: [f32; 3],
}

impl FaceOnLine {
    fn new(layout: &ShellLayout, line: &Line, face: u32) -> Self {
        let vertices = layout.directions.faces()[face as usize];
        Self {
            face,
            at_start: layout.directions.face_sides(face, line.start),
            rate: layout.directions.face_sides(face, line.d),
            vertices,
            inverse_solid_angles: vertices.map(|v| layout.inverse_solid_angles[v as usize]),
        }
    }

    /// The side of each edge plane the line's point at `t` is on.
    #[inline]
    fn sides(&self, t: f32) -> [f32; 3] {
        [0, 1, 2].map(|edge| self.at_start[edge] + self.rate[edge] * t)
    }

    /// Whether the line's point at `t` is inside the face (on no edge's far side).
    #[inline]
    fn holds(&self, t: f32) -> bool {
        self.sides(t).iter().all(|&side| side >= 0.0)
    }

    /// The first t beyond `after` where the line leaves the face outward through an
    /// edge plane (through the centre), and that edge; infinity if it never does.
    #[inline]
    fn exit(&self, after: f32) -> (f32, usize) {
        // All three edges at once and without branches: which edge the line leaves
        // by cannot be predicted. An edge is a candidate where the line heads out
        // through it (rate < 0) beyond `after`; of equal candidates, the first.
        let rate = Vec3A::from_array(self.rate);
        let crossings = -Vec3A::from_array(self.at_start) / rate;
        let candidate = rate.cmplt(Vec3A::ZERO) & crossings.cmpgt(Vec3A::splat(after));
        let crossings = Vec3A::select(candidate, crossings, Vec3A::INFINITY);
        let next = crossings.min_element();
        // Never an empty mask: the minimum is one of the lanes.
        let edge = crossings.cmpeq(Vec3A::splat(next)).bitmask().trailing_zeros() as usize;
        (next, edge.min(2))
    }

    /// Blend weights at the line's point at `t`: its gnomonic barycentric coordinates,
    /// each vertex weighing the point's side of the opposite edge's plane (Cramer's
    /// rule), clamped to the face and normalised.
    #[inline]
    fn weights(&self, t: f32) -> [f32; 3] {
        let [s0, s1, s2] = self.sides(t);
        let raw = [s1.max(0.0), s2.max(0.0), s0.max(0.0)];
        let sum = raw[0] + raw[1] + raw[2];
        if sum > 0.0 {
            let inverse = sum.recip();
            raw.map(|w| w * inverse)
        } else {
            [1.0, 0.0, 0.0]
        }
    }
}

/// A shell interval `k` (`r_k <= rho < r_(k+1)`, -1 inside the first shell) with what
/// a segment's pieces in it read: its bounding radii, its two shells' first cells and
/// kernel reciprocals, read once per interval instead of once per piece.
struct IntervalOnLine {
    k: isize,
    /// `r_k` (0 inside the first shell) and `r_(k+1)` (infinity beyond the last).
    below: f32,
    above: f32,
    /// Whether the radial weights ramp between two shells; else the piece is inside
    /// the first shell or beyond the last, and weighs one shell fully.
    ramps: bool,
    inverse_spacing: f32,
    /// Index of the first cell of each of the two shells blended.
    first_cells: [usize; 2],
    inverse_radial_volumes: [f32; 2],
}

impl IntervalOnLine {
    #[inline]
    fn new(layout: &ShellLayout, k: isize) -> Self {
        let last = layout.radii.len() - 1;
        let m = layout.solid_angles.len();
        let (shells, ramps) = match usize::try_from(k) {
            Err(_) => ([0, 0], false),
            Ok(k) if k >= last => ([k, k], false),
            Ok(k) => ([k, k + 1], true),
        };
        Self {
            k,
            below: usize::try_from(k).map_or(0.0, |k| layout.radii[k]),
            above: layout.radii.get((k + 1) as usize).copied().unwrap_or(f32::INFINITY),
            ramps,
            inverse_spacing: if ramps { layout.inverse_spacings[shells[0]] } else { 0.0 },
            first_cells: shells.map(|shell| shell * m),
            inverse_radial_volumes: shells.map(|shell| layout.inverse_radial_volumes[shell]),
        }
    }

    /// The weights of the two shells at radius `rho`, which lies in the interval.
    #[inline]
    fn weights(&self, rho: f32) -> [f32; 2] {
        if self.ramps {
            let u = ((rho - self.below) * self.inverse_spacing).clamp(0.0, 1.0);
            [1.0 - u, u]
        } else {
            [1.0, 0.0]
        }
    }
}

/// How the walk went from one piece to the next, which says which held cells the
/// next piece keeps without searching for them.
#[derive(Clone, Copy, Debug)]
enum Step {
    /// Across edge `exit_edge` of the face (from its vertex `exit_edge` to the next),
    /// in the same interval: the two directions of that edge stay, the third leaves.
    Face { exit_edge: usize },
    /// Into the neighbouring interval, both ramping between two shells, in the same
    /// face: the shell they share stays, the other leaves.
    Shell { inward: bool },
    /// Anything else (the first piece, a repaired state, an interval weighing one
    /// shell): the cells are searched for.
    Other,
}

/// The six cells a piece of a deposited segment blends (two shells, three
/// directions: cell `first_cells[slot] + vertices[corner]`) and the weight it gives
/// each.
#[derive(Clone, Copy, Debug, Default)]
struct PieceCells {
    first_cells: [usize; 2],
    vertices: [u32; 3],
    weights: [[f32; 3]; 2],
}

impl PieceCells {
    /// Takes `next`'s cells in place of these: a weight held for a cell `next` also
    /// blends is added to `next`'s, and the others are deposited. `step` says which
    /// cells stay; after any other step they are searched for: a cell is in `next`
    /// when both its shell and its direction are.
    #[inline]
    fn replace(&mut self, mut next: PieceCells, step: Step, deposit: &mut impl FnMut(usize, f32)) {
        let mut leave = |first: usize, vertex: u32, weight: f32| {
            if weight > 0.0 {
                deposit(first + vertex as usize, weight);
            }
        };
        match step {
            Step::Face { exit_edge } => {
                let gone = (exit_edge + 2) % 3;
                for (&first, weights) in self.first_cells.iter().zip(&self.weights) {
                    leave(first, self.vertices[gone], weights[gone]);
                }
                for kept in [(gone + 1) % 3, (gone + 2) % 3] {
                    let vertex = self.vertices[kept];
                    debug_assert!(next.vertices.contains(&vertex) && !next.vertices.contains(&self.vertices[gone]));
                    // Its place in the next face, found without branches.
                    let to = usize::from(vertex == next.vertices[1]) + 2 * usize::from(vertex == next.vertices[2]);
                    for (next_weights, weights) in next.weights.iter_mut().zip(&self.weights) {
                        next_weights[to] += weights[kept];
                    }
                }
                *self = next;
                return;
            }
            Step::Shell { inward } => {
                // Inward the lower shell becomes the upper one; outward the reverse.
                let (kept, to) = if inward { (0, 1) } else { (1, 0) };
                debug_assert!(self.first_cells[kept] == next.first_cells[to] && self.vertices == next.vertices);
                for (corner, &vertex) in self.vertices.iter().enumerate() {
                    next.weights[to][corner] += self.weights[kept][corner];
                    leave(self.first_cells[1 - kept], vertex, self.weights[1 - kept][corner]);
                }
                *self = next;
                return;
            }
            Step::Other => {}
        }
        // Where a shell or direction repeats (one shell weighed fully), the first.
        let slots = self
            .first_cells
            .map(|first| next.first_cells.iter().position(|&f| f == first));
        let corners = self
            .vertices
            .map(|vertex| next.vertices.iter().position(|&v| v == vertex));
        for (slot, (&first, weights)) in slots.iter().zip(self.first_cells.iter().zip(&self.weights)) {
            for ((&corner, &vertex), &weight) in corners.iter().zip(&self.vertices).zip(weights) {
                match slot.zip(corner) {
                    Some((to_slot, to_corner)) => next.weights[to_slot][to_corner] += weight,
                    None => leave(first, vertex, weight),
                }
            }
        }
        *self = next;
    }

    /// Deposits the weights held.
    #[inline]
    fn deposit(self, deposit: &mut impl FnMut(usize, f32)) {
        for (first, weights) in self.first_cells.into_iter().zip(self.weights) {
            for (vertex, weight) in self.vertices.into_iter().zip(weights) {
                if weight > 0.0 {
                    deposit(first + vertex as usize, weight);
                }
            }
        }
    }
}

/// Concentric shells of geodesic directions.
#[derive(Clone, Debug)]
pub struct ShellLayout {
    radii: Vec<f32>,
    directions: Arc<GeodesicSphere>,
    /// Solid angle (sr) of each direction's barycentric support.
    solid_angles: Vec<f32>,
    /// Radial kernel volume of each shell, `integral w_k(rho) rho^2 drho` (m^3/sr).
    radial_volumes: Vec<f32>,
    /// Per bin of [`RADIAL_BINS`] over `[0, R]`, how many radii lie in the bins below
    /// it: each is smaller than any radius of the bin, so a search for a radius's
    /// interval starts there instead of bisecting the radii.
    radial_starts: Vec<u16>,
    /// `RADIAL_BINS / R`: a radius's bin is `(rho * bins_per_metre) as usize`.
    bins_per_metre: f32,
    /// `1 / (r_(k+1) - r_k)` per shell interval.
    inverse_spacings: Vec<f32>,
    /// The reciprocals of `radial_volumes` and `solid_angles`, which deposits divide by.
    inverse_radial_volumes: Vec<f32>,
    inverse_solid_angles: Vec<f32>,
    /// This layout's slot in [`PREVIOUS_FACE`] (a speed hint: it never changes a
    /// lookup's answer).
    hint_slot: usize,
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
        let radial_volumes: Vec<f32> = (0..k)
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
        // A radius in a lower bin than a lookup's radius is below it: rounding keeps
        // the order of the products, so the bins are in the order of the radii.
        let bins_per_metre = RADIAL_BINS as f32 / radii[k - 1];
        let bin_of = |rho: f32| ((rho * bins_per_metre) as usize).min(RADIAL_BINS - 1);
        let radial_starts = (0..RADIAL_BINS)
            .map(|bin| radii.iter().filter(|&&r| bin_of(r) < bin).count() as u16)
            .collect();
        let inverse_spacings = radii.windows(2).map(|w| (w[1] - w[0]).recip()).collect();
        let reciprocals = |values: &[f32]| -> Vec<f32> { values.iter().map(|v| v.recip()).collect() };
        let inverse_radial_volumes = reciprocals(&radial_volumes);
        let inverse_solid_angles = reciprocals(&solid_angles);
        Ok(Self {
            radii,
            directions,
            solid_angles,
            radial_volumes,
            radial_starts,
            bins_per_metre,
            inverse_spacings,
            inverse_radial_volumes,
            inverse_solid_angles,
            hint_slot: LAYOUTS_MADE.fetch_add(1, std::sync::atomic::Ordering::Relaxed) % HINT_SLOTS,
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

    /// The unit directions of each shell's cells, in cell order.
    pub fn shell_directions(&self) -> &[Vec3A] {
        self.directions.vertices()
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

    /// Kernel volume of cell `cell` (m^3): what its deposits are divided by.
    pub fn cell_volume(&self, cell: usize) -> f32 {
        let m = self.solid_angles.len();
        self.radial_volumes[cell / m] * self.solid_angles[cell % m]
    }

    /// The (shell, weight) pairs of radius `rho`.
    #[inline]
    fn radial_weights(&self, rho: f32) -> Option<[(usize, f32); 2]> {
        let outer = self.outer_radius();
        if rho.is_nan() || rho > outer {
            return None;
        }
        if rho <= self.radii[0] {
            return Some([(0, 1.0), (0, 0.0)]);
        }
        // The first radius >= rho, which exists: rho <= R.
        let upper = self.radii_below(rho, false);
        let t = (rho - self.radii[upper - 1]) * self.inverse_spacings[upper - 1];
        Some([(upper - 1, 1.0 - t), (upper, t)])
    }

    /// How many radii are below `rho` (or, `counting_equal`, at most `rho`): from the
    /// count below `rho`'s bin, a step or two.
    #[inline]
    fn radii_below(&self, rho: f32, counting_equal: bool) -> usize {
        // Clamped as a float, the conversion is a single instruction (NaN gives 0).
        let bin = (rho * self.bins_per_metre).clamp(0.0, (RADIAL_BINS - 1) as f32) as i32 as usize;
        let mut count = usize::from(self.radial_starts[bin]);
        while self
            .radii
            .get(count)
            .is_some_and(|&r| r < rho || (counting_equal && r == rho))
        {
            count += 1;
        }
        count
    }

    /// The shell interval `rho` lies in: `k` such that `r_k <= rho < r_(k+1)`, or -1
    /// inside the first shell.
    fn interval(&self, rho: f32) -> isize {
        self.radii_below(rho, true) as isize - 1
    }

    /// The kernel-weighted length of the piece `[ta, tb]` of `line`, which lies in the
    /// shell interval `interval` and in the face `on_face` holds, per cell of the six it blends
    /// (zero for those it does not reach).
    fn piece_weights(
        &self,
        line: &Line,
        (ta, tb): (f32, f32),
        interval: &IntervalOnLine,
        on_face: &FaceOnLine,
    ) -> PieceCells {
        const GAUSS: [f32; 2] = [0.211_324_87, 0.788_675_1]; // (1 -+ 1/sqrt 3) / 2
        let half = 0.5 * (tb - ta);
        // Both nodes weigh the same six cells (the piece stays in one interval and
        // face): their kernel weights are summed.
        let mut weights = [[0.0f32; 3]; 2];
        for node in GAUSS {
            let t = ta + node * (tb - ta);
            let angular = on_face.weights(t);
            for (slot, wr) in interval.weights(line.rho(t)).into_iter().enumerate() {
                for (weight, wa) in weights[slot].iter_mut().zip(angular) {
                    *weight += wr * wa;
                }
            }
        }
        let mut piece = PieceCells {
            first_cells: interval.first_cells,
            vertices: on_face.vertices,
            weights: [[0.0; 3]; 2],
        };
        for ((held, summed), inverse_radial_volume) in piece
            .weights
            .iter_mut()
            .zip(weights)
            .zip(interval.inverse_radial_volumes)
        {
            for ((held, summed), inverse_solid_angle) in held.iter_mut().zip(summed).zip(on_face.inverse_solid_angles) {
                let per_kernel = inverse_radial_volume * inverse_solid_angle;
                *held = half * summed * per_kernel;
            }
        }
        piece
    }

    /// See [`super::VolumeLayout::deposit_segment`].
    pub fn deposit_segment(&self, start: Vec3A, end: Vec3A, mut deposit: impl FnMut(usize, f32)) {
        let delta = end - start;
        let length = delta.length();
        if length <= 0.0 || !length.is_finite() {
            return;
        }
        let line = Line::new(start, delta / length);
        // Clip to the ball of radius R.
        let outer = self.outer_radius();
        let Some((t0, t1)) = line.roots(outer) else {
            return;
        };
        let (t0, t1) = (t0.max(0.0), t1.min(length));
        if t0 >= t1 {
            return;
        }
        // Crossings closer than this to the current t are the one just made.
        let tiny = 1e-6 * outer;
        // First t > after + tiny where the line is at `radius` from the centre.
        let crossing = |radius: f32, after: f32| -> f32 {
            line.roots(radius).map_or(f32::INFINITY, |(near, far)| {
                [near, far]
                    .into_iter()
                    .filter(|&t| t > after + tiny)
                    .fold(f32::INFINITY, f32::min)
            })
        };
        // The state (interval, face) of the segment's first piece, read a little inside
        // it: at t0 itself a segment entering from outside sits exactly on radius R.
        let t_first = t0 + (1e-4 * outer).min(0.5 * (t1 - t0));
        let first = line.point(t_first);
        let mut on_face = FaceOnLine::new(
            self,
            &line,
            self.directions.containing_triangle(first.normalize_or(Vec3A::Y)).face,
        );
        let mut interval = IntervalOnLine::new(self, self.interval(line.rho(t_first)));
        let mut t = t0;
        // The next shell crossings of interval `k` and the exit of the face, found when
        // the interval or the face last changed. An event found at an earlier t is
        // still the first one after this t unless it lies within `tiny` of it (no
        // event lies between the earlier t and the one found), so it is found again
        // only then.
        let mut radial: Option<(f32, f32)> = None;
        let mut angular: Option<(f32, usize)> = None;
        // Consecutive pieces share most of their six cells: a cell's weights are summed
        // while the pieces stay in it and deposited once it is left.
        let mut held = PieceCells::default();
        let mut step = Step::Other;
        while t < t1 {
            // Check the tracked state a little into the piece and repair it by a short
            // walk: a crossing within `tiny` of another event is skipped, and a state
            // that is wrong once would stay wrong for the rest of the segment.
            let t_probe = t + (8.0 * tiny).min(0.5 * (t1 - t));
            if !on_face.holds(t_probe) {
                let probe = line.point(t_probe);
                let repaired = self
                    .directions
                    .containing_triangle_from(on_face.face, probe.normalize_or(Vec3A::Y))
                    .face;
                if repaired != on_face.face {
                    (on_face, angular, step) = (FaceOnLine::new(self, &line, repaired), None, Step::Other);
                }
            }
            let rho = line.rho(t_probe);
            if rho < interval.below || rho >= interval.above {
                (interval, radial, step) = (IntervalOnLine::new(self, self.interval(rho)), None, Step::Other);
            }
            let (inner, outer_next) = match radial {
                Some((inner, outer)) if inner.min(outer) > t + tiny => (inner, outer),
                _ => {
                    let inner = if interval.k >= 0 {
                        crossing(interval.below, t)
                    } else {
                        f32::INFINITY
                    };
                    let outer = if interval.above.is_finite() {
                        crossing(interval.above, t)
                    } else {
                        f32::INFINITY
                    };
                    radial = Some((inner, outer));
                    (inner, outer)
                }
            };
            let (angular_next, exit_edge) = match angular {
                Some((next, edge)) if next > t + tiny => (next, edge),
                _ => {
                    let exit = on_face.exit(t + tiny);
                    angular = Some(exit);
                    exit
                }
            };
            let next = inner.min(outer_next).min(angular_next).min(t1);
            held.replace(
                self.piece_weights(&line, (t, next), &interval, &on_face),
                step,
                &mut deposit,
            );
            if next >= t1 {
                break;
            }
            if angular_next <= inner.min(outer_next) {
                let neighbour = self.directions.face_neighbour(on_face.face, exit_edge);
                (on_face, angular) = (FaceOnLine::new(self, &line, neighbour), None);
                step = Step::Face { exit_edge };
            } else {
                let inward = inner <= outer_next;
                let next_interval = IntervalOnLine::new(self, interval.k + if inward { -1 } else { 1 });
                step = if interval.ramps && next_interval.ramps {
                    Step::Shell { inward }
                } else {
                    Step::Other
                };
                (interval, radial) = (next_interval, None);
            }
            t = next;
        }
        held.deposit(&mut deposit);
    }

    /// Radial-linear, barycentric-angular weights of the six cells around `point`, or
    /// `None` outside the outer shell.
    #[inline]
    pub fn interpolation(&self, point: Vec3A) -> Option<CellWeights> {
        let rho = point.length();
        let direction = if rho > 0.0 { point / rho } else { Vec3A::Y };
        self.interpolation_toward(direction, rho)
    }

    /// [`Self::interpolation`] of the point at radius `rho` in the unit direction
    /// `direction`, both of which a lookup knows from its culling: this spares a square
    /// root and a division.
    #[inline(always)]
    pub fn interpolation_toward(&self, direction: Vec3A, rho: f32) -> Option<CellWeights> {
        let radial = self.radial_weights(rho)?;
        // Neighbouring pixels look up neighbouring directions: a short walk from this
        // thread's previous face is cheaper than the descent from the icosahedron.
        // A direction strictly inside a face has one answer whatever the start;
        // on an edge or vertex (a zero weight) the descent decides, so results never
        // depend on which thread rendered what before.
        let slot = self.hint_slot;
        let start = PREVIOUS_FACE.with(|hints| hints[slot].get());
        let mut triangle = self.directions.containing_triangle_from(start, direction);
        if triangle.weights.contains(&0.0) {
            triangle = self.directions.containing_triangle(direction);
        }
        PREVIOUS_FACE.with(|hints| hints[slot].set(triangle.face));
        let m = self.solid_angles.len();
        let [(inner, w_inner), (outer, w_outer)] = radial;
        let [wa, wb, wc] = triangle.weights;
        let products = [
            w_inner * wa,
            w_inner * wb,
            w_inner * wc,
            w_outer * wa,
            w_outer * wb,
            w_outer * wc,
        ];
        let [a, b, c] = triangle.vertices.map(|v| v as usize);
        let cell = |shell: usize, v: usize| (shell * m + v) as u32;
        let cells = [
            cell(inner, a),
            cell(inner, b),
            cell(inner, c),
            cell(outer, a),
            cell(outer, b),
            cell(outer, c),
        ];
        if products.iter().all(|&w| w > 0.0) {
            // The common case: all six cells, written at once.
            let [c0, c1, c2, c3, c4, c5] = cells;
            let [p0, p1, p2, p3, p4, p5] = products;
            return Some(CellWeights {
                cells: [c0, c1, c2, c3, c4, c5, 0, 0],
                weights: [p0, p1, p2, p3, p4, p5, 0.0, 0.0],
                len: 6,
            });
        }
        // Otherwise only the cells of positive weight, in the same order.
        let mut weights = CellWeights::default();
        for (cell, weight) in cells.into_iter().zip(products) {
            weights.push(cell, weight);
        }
        Some(weights)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radius_bins_find_what_a_bisection_of_the_radii_finds() {
        // Clustered radii, as the bake places them where the caustic changes fastest:
        // several in one bin, and bins with none.
        let radii: Vec<f32> = (1..=40).map(|i| 3.0 * (i as f32 / 40.0).powi(3)).collect();
        let shells = ShellLayout::new(radii.clone(), 1).expect("valid radii");
        let searched = |rho: f32| -> [(usize, f32); 2] {
            if rho <= radii[0] {
                return [(0, 1.0), (0, 0.0)];
            }
            let upper = radii.partition_point(|&r| r < rho);
            let t = (rho - radii[upper - 1]) / (radii[upper] - radii[upper - 1]);
            [(upper - 1, 1.0 - t), (upper, t)]
        };
        let probes = (0..=20_000)
            .map(|i| 3.0 * i as f32 / 20_000.0)
            .chain(radii.iter().flat_map(|&r| [r, r.next_down(), r.next_up()]));
        for rho in probes.filter(|&rho| rho <= 3.0) {
            let bisected = radii.partition_point(|&r| r <= rho) as isize - 1;
            assert_eq!(shells.interval(rho), bisected, "interval at {rho}");
            let found = shells.radial_weights(rho).expect("inside");
            let expected = searched(rho);
            assert_eq!(
                found.map(|(shell, _)| shell),
                expected.map(|(shell, _)| shell),
                "at {rho}"
            );
            for (f, e) in found.iter().zip(&expected) {
                assert!(
                    (f.1 - e.1).abs() < 1e-4,
                    "weights {found:?} against {expected:?} at {rho}"
                );
            }
        }
        for rho in [3.0f32.next_up(), 10.0, f32::INFINITY, f32::NAN, -1.0] {
            let bisected = radii.partition_point(|&r| r <= rho) as isize - 1;
            assert_eq!(shells.interval(rho), bisected, "interval at {rho}");
        }
        assert!(shells.radial_weights(3.0f32.next_up()).is_none());
        assert!(shells.radial_weights(f32::NAN).is_none());
        // A lookup that knows the point's radius and direction reads the same cells.
        let point = Vec3A::new(0.3, -1.1, 0.7);
        let (full, known) = (
            shells.interpolation(point).expect("inside"),
            shells
                .interpolation_toward(point.normalize(), point.length())
                .expect("inside"),
        );
        assert_eq!(full.cells, known.cells);
    }

    #[test]
    fn segments_deposit_their_exact_length_inside_the_ball() {
        // Each point's six kernel weights sum to one, so the deposits times their cells'
        // volumes sum to the length of the segment inside the ball: none may be lost
        // where the walk holds a cell's weight across pieces or ends a segment.
        let shells = ShellLayout::new(vec![0.3, 0.7, 1.2, 1.6, 2.0], 3).expect("valid radii");
        let segments = [
            // Through the centre, beyond the ball on both sides.
            (Vec3A::new(-3.0, 0.0, 0.0), Vec3A::new(3.0, 0.0, 0.0)),
            // Starting and ending inside, across several shells and faces.
            (Vec3A::new(0.1, -1.5, 0.2), Vec3A::new(-0.4, 1.1, 0.9)),
            // A chord that misses the inner shells.
            (Vec3A::new(-2.5, 1.4, -0.3), Vec3A::new(2.5, 1.3, 0.4)),
            // Inside one interval along a shell's tangent.
            (Vec3A::new(1.0, 0.05, -0.2), Vec3A::new(1.0, 0.1, 0.2)),
            // Outside the ball.
            (Vec3A::new(-3.0, 2.5, 0.0), Vec3A::new(3.0, 2.5, 0.0)),
        ];
        for (a, b) in segments {
            let mut total = 0.0f64;
            let mut deposits = 0;
            shells.deposit_segment(a, b, |cell, w| {
                total += f64::from(w) * f64::from(shells.cell_volume(cell));
                deposits += 1;
            });
            let steps = 200_000;
            let inside = (0..steps)
                .filter(|i| (a + (b - a) * ((*i as f32 + 0.5) / steps as f32)).length() <= 2.0)
                .count();
            let expected = f64::from((b - a).length()) * inside as f64 / steps as f64;
            assert!(
                (total - expected).abs() <= 1e-4 * expected.max(1.0),
                "{a} to {b}: deposited {total}, expected {expected} ({deposits} deposits)"
            );
        }
    }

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
