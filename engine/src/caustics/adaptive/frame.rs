//! A light sample laid out for the lookup (sec. 5.1 step 2), decoded once when a
//! frame's selection first picks it and kept while it stays selected.
//!
//! Per level-0 cell one entry says how a point in it reads: nothing (no light in the
//! cells around it), the level-0 cells (trilinear over a copy padded by one cell, so
//! no read is clamped), or the brick that splits it. Per brick cell, likewise, either
//! the brick itself or the brick that splits that cell. A brick holds its cells with a
//! one-cell border taken from its neighbours (their cells, or the level above's
//! interpolation where they are not split), so a trilinear read never leaves its
//! brick. A cell is four 32-bit lanes, the fluence's channel mean and the vector
//! irradiance, read as one SIMD value; coloured light keeps its three channels in a
//! second table of the same shape.
//!
//! Most hits inside an emitter's region see no caustic: the entry test stops them after
//! one load from a table of `C^3` words (128 kB for C = 32).

use glam::{IVec3, Vec3, Vec3A, Vec4};

use super::Light;
use super::cells::{Cells, Field};
use super::layout::AdaptiveShape;
use super::sample::{AdaptiveSample, global_coordinates};

/// A level-0 cell whose neighbourhood holds no light.
const EMPTY: u32 = 0;
/// A level-0 cell read from the level-0 cells.
const COARSE: u32 = 1;
/// Entries from this one on name brick `entry - FIRST_BRICK` of level 1.
const FIRST_BRICK: u32 = 2;

/// One refined level's bricks, decoded.
#[derive(Clone, Debug, Default)]
struct DecodedLevel {
    /// Per brick cell (slot * r^3 + local): 0 to read this brick, else 1 + the slot of
    /// the brick that splits the cell at the next level.
    children: Vec<u32>,
    /// Per brick, `(r + 2)^3` cells.
    cells: Vec<Vec4>,
    /// The fluence's channels per cell (coloured light), else empty.
    colour: Vec<Vec3>,
}

/// One light sample, decoded for the frame.
#[derive(Clone, Debug)]
pub struct DecodedSample {
    shape: AdaptiveShape,
    /// `C / 2R`: level-0 cell coordinates per metre.
    coarse_per_metre: f32,
    entries: Vec<u32>,
    /// `(C + 2)^3` cells, padded by a copy of the faces.
    coarse: Vec<Vec4>,
    /// The fluence's channels per padded cell (coloured light), else empty.
    coarse_colour: Vec<Vec3>,
    /// Levels 1 to the sample's depth.
    levels: Vec<DecodedLevel>,
}

/// Trilinear weights of the corners of the cell at fractional offset `f`, in the order
/// of [`corner_indices`].
#[inline(always)]
fn corner_weights(f: Vec3A) -> [f32; 8] {
    let (gx, gy, gz) = (1.0 - f.x, 1.0 - f.y, 1.0 - f.z);
    [
        gx * gy * gz,
        f.x * gy * gz,
        gx * f.y * gz,
        f.x * f.y * gz,
        gx * gy * f.z,
        f.x * gy * f.z,
        gx * f.y * f.z,
        f.x * f.y * f.z,
    ]
}

/// The eight corner indices of the cell at `base` in a table of `side^2` cells a slice.
#[inline(always)]
fn corner_indices(base: usize, side: usize) -> [usize; 8] {
    let plane = side * side;
    [
        base,
        base + 1,
        base + side,
        base + side + 1,
        base + plane,
        base + plane + 1,
        base + plane + side,
        base + plane + side + 1,
    ]
}

/// The light `light` as the frame's four lanes.
fn packed(light: Light) -> Vec4 {
    Vec4::new(
        light.colour.element_sum() / 3.0,
        light.vector.x,
        light.vector.y,
        light.vector.z,
    )
}

impl DecodedSample {
    /// Decodes `sample` of `shape` (grey light when `grey`).
    pub fn new(sample: &AdaptiveSample, shape: AdaptiveShape, grey: bool) -> Self {
        sample.with_field(&shape, grey, |field| Self::from_field(field, grey, sample.is_baked()))
    }

    fn from_field<C: Cells>(field: &Field<C>, grey: bool, baked: bool) -> Self {
        let shape = *field.shape;
        let refinement = field.refinement;
        let n = shape.coarse as i32;
        let coarse_light = |c: IVec3| {
            if baked {
                field.cells.cell(0, shape.pack(0, c) as usize)
            } else {
                Light::default()
            }
        };
        let mut coarse = Vec::with_capacity((n as usize + 2).pow(3));
        let mut coarse_colour = Vec::new();
        for z in 0..n + 2 {
            for y in 0..n + 2 {
                for x in 0..n + 2 {
                    let cell = (IVec3::new(x, y, z) - 1).clamp(IVec3::ZERO, IVec3::splat(n - 1));
                    let light = coarse_light(cell);
                    coarse.push(packed(light));
                    if !grey {
                        coarse_colour.push(light.colour);
                    }
                }
            }
        }
        let lit = |c: IVec3| {
            let light = coarse_light(c);
            light.colour != Vec3::ZERO || light.vector != Vec3::ZERO
        };
        let mut entries = vec![EMPTY; shape.coarse_cells()];
        for (index, entry) in entries.iter_mut().enumerate() {
            let c = shape.unpack(0, index as u32);
            if let Some(slot) = refinement.child(0, index) {
                *entry = FIRST_BRICK + slot;
                continue;
            }
            let any_light = (0..27).any(|m| {
                let neighbour = c + IVec3::new(m % 3 - 1, (m / 3) % 3 - 1, m / 9 - 1);
                neighbour.cmpge(IVec3::ZERO).all() && neighbour.cmplt(IVec3::splat(n)).all() && lit(neighbour)
            });
            if any_light {
                *entry = COARSE;
            }
        }
        let r = shape.refinement as i32;
        let side = (r + 2) as usize;
        let levels = (1..=refinement.depth())
            .map(|level| {
                let bricks = refinement.parents(level).len();
                let mut decoded = DecodedLevel {
                    children: (0..bricks * shape.brick_cells())
                        .map(|cell| refinement.child(level, cell).map_or(0, |slot| slot + 1))
                        .collect(),
                    cells: Vec::with_capacity(bricks * side.pow(3)),
                    colour: Vec::new(),
                };
                for brick in 0..bricks {
                    let first = global_coordinates(&shape, refinement, level, brick * shape.brick_cells()) - 1;
                    for z in 0..r + 2 {
                        for y in 0..r + 2 {
                            for x in 0..r + 2 {
                                let light = field.cell_light(level, first + IVec3::new(x, y, z));
                                decoded.cells.push(packed(light));
                                if !grey {
                                    decoded.colour.push(light.colour);
                                }
                            }
                        }
                    }
                }
                decoded
            })
            .collect();
        Self {
            shape,
            coarse_per_metre: shape.coarse as f32 / (2.0 * shape.half_extent),
            entries,
            coarse,
            coarse_colour,
            levels,
        }
    }

    /// Bytes the decoded sample takes.
    pub fn memory_bytes(&self) -> usize {
        let level_bytes: usize = self
            .levels
            .iter()
            .map(|level| level.children.len() * 4 + level.cells.len() * 16 + level.colour.len() * 12)
            .sum();
        self.entries.len() * 4 + self.coarse.len() * 16 + self.coarse_colour.len() * 12 + level_bytes
    }

    /// The light at `d` (relative to the centre, inside the cube `[-R, R]^3`), as the
    /// fluence's channel mean and the vector irradiance in one four-lane value, and the
    /// fluence's channels for coloured light (else `None`: grey, the mean). `None`
    /// where no light is.
    #[inline]
    pub fn read(&self, d: Vec3A) -> Option<(Vec4, Option<Vec3>)> {
        let n = self.shape.coarse as i32;
        let u = (d + self.shape.half_extent) * self.coarse_per_metre;
        let cell = u.floor().as_ivec3().clamp(IVec3::ZERO, IVec3::splat(n - 1));
        let n = n as usize;
        let entry = self.entries[cell.x as usize + n * (cell.y as usize + n * cell.z as usize)];
        if entry == EMPTY {
            return None;
        }
        if entry == COARSE {
            // Padded coordinates of the cell centres around `u`: 0 to C + 1.
            let v = u + 0.5;
            let base = v.floor().max(Vec3A::ZERO).min(Vec3A::splat(n as f32));
            let b = base.as_uvec3();
            let side = n + 2;
            let origin = b.x as usize + side * (b.y as usize + side * b.z as usize);
            return Some(Self::blend(
                corner_weights(v - base),
                corner_indices(origin, side),
                &self.coarse,
                &self.coarse_colour,
            ));
        }
        let r = self.shape.refinement as usize;
        let scale = r as f32;
        let mut slot = (entry - FIRST_BRICK) as usize;
        let mut u = (u - cell.as_vec3a()) * scale;
        let mut level = &self.levels[0];
        for next in &self.levels[1..] {
            let c = u.floor().max(Vec3A::ZERO).min(Vec3A::splat(scale - 1.0));
            let cu = c.as_uvec3();
            let child = level.children[slot * r * r * r + cu.x as usize + r * (cu.y as usize + r * cu.z as usize)];
            if child == 0 {
                break;
            }
            slot = (child - 1) as usize;
            u = (u - c) * scale;
            level = next;
        }
        let q = u + 0.5;
        let base = q.floor().max(Vec3A::ZERO).min(Vec3A::splat(scale));
        let b = base.as_uvec3();
        let side = r + 2;
        let origin = slot * side * side * side + b.x as usize + side * (b.y as usize + side * b.z as usize);
        Some(Self::blend(
            corner_weights(q - base),
            corner_indices(origin, side),
            &level.cells,
            &level.colour,
        ))
    }

    #[inline(always)]
    fn blend(weights: [f32; 8], corners: [usize; 8], cells: &[Vec4], colours: &[Vec3]) -> (Vec4, Option<Vec3>) {
        let mut sum = Vec4::ZERO;
        for (index, weight) in corners.iter().zip(weights) {
            sum += cells[*index] * weight;
        }
        let colour = (!colours.is_empty()).then(|| {
            corners
                .iter()
                .zip(weights)
                .map(|(index, weight)| colours[*index] * weight)
                .sum::<Vec3>()
        });
        (sum, colour)
    }

    /// [`Self::read`] as a [`Light`].
    pub fn light_at(&self, d: Vec3A) -> Light {
        match self.read(d) {
            None => Light::default(),
            Some((packed, colour)) => Light {
                colour: colour.unwrap_or(Vec3::splat(packed.x)),
                vector: Vec3::new(packed.y, packed.z, packed.w),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::caustics::adaptive::layout::{AdaptiveLayout, Refinement};
    use crate::caustics::adaptive::sample::BakedCells;

    /// A sample of a 6^3 grid splitting two touching cells and one apart, and at
    /// level 2 a cell of each of the first two, with light that changes from cell to
    /// cell and a dark corner.
    fn sample(grey: bool) -> (AdaptiveShape, AdaptiveSample) {
        let shape = AdaptiveShape {
            coarse: 6,
            refinement: 3,
            levels: 2,
            half_extent: 1.2,
        };
        let level_one = [IVec3::new(2, 2, 2), IVec3::new(3, 2, 2), IVec3::new(4, 4, 1)].map(|c| shape.pack(0, c));
        let level_two = [IVec3::new(8, 7, 6), IVec3::new(9, 8, 8)].map(|c| shape.pack(1, c));
        let refinement = Refinement::new(&shape, &[level_one.to_vec(), level_two.to_vec()]);
        assert_eq!(refinement.depth(), 2);
        let layout = AdaptiveLayout::new(shape, refinement);
        let values: Vec<[f32; 3]> = (0..layout.cell_count())
            .map(|c| {
                if c < shape.coarse_cells() {
                    let g = shape.unpack(0, c as u32);
                    if g.x + g.y + g.z <= 1 {
                        return [0.0; 3];
                    }
                }
                let v = 0.5 + ((c * 7919) % 13) as f32;
                if grey { [v; 3] } else { [v, 0.5 * v, 0.1] }
            })
            .collect();
        let vectors: Vec<[f32; 3]> = values.iter().map(|v| [0.2 * v[0], -0.3 * v[1], 0.1 * v[2]]).collect();
        let baked = BakedCells {
            layout: &layout,
            values: &values,
            vectors: &vectors,
        };
        (shape, AdaptiveSample::from_baked(&baked, grey))
    }

    #[test]
    fn the_frame_reads_what_the_stored_sample_reads() {
        for grey in [true, false] {
            let (shape, sample) = sample(grey);
            let decoded = DecodedSample::new(&sample, shape, grey);
            let mut largest = 0.0f32;
            for i in 0..20_000 {
                let t = i as f32;
                let d = Vec3A::new((t * 0.37).sin(), (t * 0.53).cos(), (t * 0.91).sin()) * 1.19;
                let (a, b) = (decoded.light_at(d), sample.light_at(&shape, grey, d));
                let scale = b.colour.abs().max_element().max(1.0);
                largest = largest
                    .max((a.colour - b.colour).abs().max_element() / scale)
                    .max((a.vector - b.vector).abs().max_element() / scale);
            }
            assert!(
                largest < 1e-4,
                "grey {grey}: decoded and stored reads differ by {largest}"
            );
        }
    }

    #[test]
    fn dark_neighbourhoods_stop_at_the_entry() {
        let (shape, sample) = sample(true);
        let decoded = DecodedSample::new(&sample, shape, true);
        // Level-0 cell (0, 0, 0) is dark, but its neighbour (1, 1, 0) is lit and
        // interpolates into it: the entry must not drop that light.
        let corner = Vec3A::splat(-1.15);
        assert!(decoded.read(corner).is_some());
        let unbaked = DecodedSample::new(&AdaptiveSample::default(), shape, true);
        assert!(unbaked.read(corner).is_none() && unbaked.read(Vec3A::ZERO).is_none());
        assert!(decoded.memory_bytes() > unbaked.memory_bytes());
    }
}
