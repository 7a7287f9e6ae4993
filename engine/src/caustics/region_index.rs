//! Which emitters can light a point: a uniform grid over the emitters' regions (each
//! a sphere of the region's reach plus its fade margin), rebuilt once per frame, so a
//! diffuse hit only runs the lookups (paper sec. 5.1 step 2) of emitters whose region
//! contains it. Emitters without a bound (the clamp policy reaches everywhere) are
//! listed for every point.

use glam::{UVec3, Vec3A};

/// Cells per axis at most.
const MAX_CELLS_PER_AXIS: u32 = 32;

/// The per-frame spatial index of the emitter regions.
#[derive(Clone, Debug, Default)]
pub struct EmitterRegions {
    /// Lower corner of the grid.
    origin: Vec3A,
    /// Cells per metre per axis (the reciprocal of a cell's side).
    cells_per_metre: Vec3A,
    /// Cells per axis (zero when no emitter is bounded), and the same as floats, which
    /// every point is compared with (converting `dims` per point costs more).
    dims: UVec3,
    dims_f32: Vec3A,
    /// Entries of cell `i` are `entries[starts[i]..starts[i + 1]]`: the emitters that
    /// reach everywhere, then those whose region overlaps the cell.
    starts: Vec<u32>,
    /// Emitter indices, grouped by cell.
    entries: Vec<u32>,
    /// Emitters that reach everywhere: the candidates outside the grid.
    everywhere: Vec<u32>,
}

impl EmitterRegions {
    /// Indexes emitters given as `Some((centre, reach))` for a bounded region, `None`
    /// for one that reaches everywhere; indices refer to the slice order.
    pub fn build(regions: &[Option<(Vec3A, f32)>]) -> Self {
        let everywhere: Vec<u32> = (0..regions.len() as u32)
            .filter(|&i| !regions[i as usize].is_some_and(|(c, r)| c.is_finite() && r.is_finite()))
            .collect();
        let bounded: Vec<(u32, Vec3A, f32)> = regions
            .iter()
            .enumerate()
            .filter_map(|(i, region)| region.map(|(c, r)| (i as u32, c, r)))
            .filter(|(_, c, r)| c.is_finite() && r.is_finite())
            .collect();
        if bounded.is_empty() {
            return Self {
                everywhere,
                ..Self::default()
            };
        }
        let lower = bounded.iter().fold(Vec3A::INFINITY, |m, (_, c, r)| m.min(*c - *r));
        let upper = bounded.iter().fold(Vec3A::NEG_INFINITY, |m, (_, c, r)| m.max(*c + *r));
        let smallest_reach = bounded.iter().map(|(_, _, r)| *r).fold(f32::INFINITY, f32::min);
        let extent = (upper - lower).max(Vec3A::splat(1e-6));
        // Cells of half the smallest region's reach (radius), at most 32 per axis. The
        // cells a region is listed in span about 2.5 reaches per axis, which its sphere
        // fills to about a quarter; cells of a whole reach span 3, filled to a sixth.
        // Each listed emitter whose region misses the point costs a distance test.
        let per_axis = (extent / (0.5 * smallest_reach).max(1e-6))
            .ceil()
            .clamp(Vec3A::ONE, Vec3A::splat(MAX_CELLS_PER_AXIS as f32));
        let dims = per_axis.as_uvec3();
        // Points are placed by the same products in `candidates`: rounding is monotonic,
        // so a point inside a region falls in one of the cells it was listed in.
        let cells_per_metre = per_axis / extent;
        let cell_of = |p: Vec3A| {
            ((p - lower) * cells_per_metre)
                .floor()
                .as_ivec3()
                .clamp(glam::IVec3::ZERO, dims.as_ivec3() - 1)
        };
        let count = (dims.x * dims.y * dims.z) as usize;
        let flat = |x: i32, y: i32, z: i32| (x as u32 + dims.x * (y as u32 + dims.y * z as u32)) as usize;
        // Every cell lists the unbounded emitters first, so a point reads one slice.
        let mut lists: Vec<Vec<u32>> = vec![everywhere.clone(); count];
        for &(index, centre, reach) in &bounded {
            let (lo, hi) = (cell_of(centre - reach), cell_of(centre + reach));
            for z in lo.z..=hi.z {
                for y in lo.y..=hi.y {
                    for x in lo.x..=hi.x {
                        lists[flat(x, y, z)].push(index);
                    }
                }
            }
        }
        let mut starts = Vec::with_capacity(count + 1);
        let mut entries = Vec::new();
        for list in lists {
            starts.push(entries.len() as u32);
            entries.extend(list);
        }
        starts.push(entries.len() as u32);
        Self {
            origin: lower,
            cells_per_metre,
            dims,
            dims_f32: per_axis,
            starts,
            entries,
            everywhere,
        }
    }

    /// The emitters whose region may contain `p` (a superset of those that do).
    pub fn candidates(&self, p: Vec3A) -> &[u32] {
        // No floor is needed: a coordinate is in `[0, dims)` exactly when its floor is,
        // truncation is the floor there, and NaN fails both comparisons.
        let local = (p - self.origin) * self.cells_per_metre;
        let inside = self.dims.x > 0 && local.cmpge(Vec3A::ZERO).all() && local.cmplt(self.dims_f32).all();
        if inside {
            // Non-negative and below `dims`: the signed conversion (one instruction)
            // gives the same cell as the unsigned one.
            let c = local.as_ivec3().as_uvec3();
            let i = (c.x + self.dims.x * (c.y + self.dims.y * c.z)) as usize;
            &self.entries[self.starts[i] as usize..self.starts[i + 1] as usize]
        } else {
            &self.everywhere
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_hold_every_emitter_whose_region_contains_the_point() {
        let regions: Vec<Option<(Vec3A, f32)>> = (0..20)
            .map(|i| {
                let t = i as f32;
                Some((
                    Vec3A::new((t * 1.7).sin() * 8.0, 0.5 * t, (t * 2.3).cos() * 8.0),
                    0.5 + (t % 3.0),
                ))
            })
            .chain([None])
            .collect();
        let index = EmitterRegions::build(&regions);
        let mut tested = 0;
        for k in 0..4000 {
            let t = k as f32;
            let p = Vec3A::new((t * 0.37).sin() * 12.0, (t * 0.011) % 12.0, (t * 0.53).cos() * 12.0);
            let found: Vec<u32> = index.candidates(p).to_vec();
            assert!(found.contains(&20), "the unbounded emitter is everywhere");
            for (i, region) in regions.iter().enumerate() {
                if let Some((c, r)) = region
                    && p.distance(*c) <= *r
                {
                    assert!(found.contains(&(i as u32)), "point {p} misses emitter {i}");
                    tested += 1;
                }
            }
            // Far fewer candidates than emitters: the index prunes.
            assert!(found.len() < 10, "{} candidates at {p}", found.len());
        }
        assert!(tested > 100, "the points must fall in regions: {tested}");
        assert_eq!(index.candidates(Vec3A::splat(1e6)), vec![20]);
        assert_eq!(index.candidates(Vec3A::NAN), vec![20]);
    }

    #[test]
    fn no_emitters_means_no_candidates() {
        let index = EmitterRegions::build(&[]);
        assert_eq!(index.candidates(Vec3A::ZERO).len(), 0);
    }
}
