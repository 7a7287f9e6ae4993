//! Which cells a light sample splits: where a quick pilot bake finds the light least
//! like the mean of its neighbours along some axis (focal spots, the caustic's edges
//! and cusps; a smooth ramp, which trilinear interpolation holds, scores nothing), as
//! many as the memory budget allows, sharpest first, each with its 26 neighbours.
//!
//! Why the neighbours: a point in a cell that is not split reads the centres of the
//! cells around it, which may be any of its 26 neighbours. A sharp cell's value is the
//! mean of a focus over the whole cell; read from a neighbour, it would spread that
//! light a cell further out. With every neighbour of a sharp cell split, no read of
//! the coarser level reaches a sharp cell.

use glam::IVec3;

use super::cells::{Cells, Field};

/// The cells of `level` to split (packed global coordinates at `level`): those whose
/// light (the channels' mean, per unit light irradiance) differs by more than `floor`
/// from the mean of its two neighbours along some axis, sharpest first, each with
/// those of its 26 neighbours that exist at `level`, while the cells chosen stay
/// within `max_cells`. Cells wholly inside the ball of radius `unread` around the
/// centre, which no lookup reads, are never chosen for their own sake. Deterministic:
/// ties go to the lower index.
pub(crate) fn cells_to_split<C: Cells>(
    field: &Field<C>,
    level: u32,
    floor: f32,
    unread: f32,
    max_cells: usize,
) -> Vec<u32> {
    let shape = field.shape;
    let light = |g: IVec3| field.cell_light(level, g).colour.element_sum() / 3.0;
    let existing: Vec<IVec3> = if level == 0 {
        (0..shape.coarse_cells() as u32).map(|i| shape.unpack(0, i)).collect()
    } else {
        let r = shape.refinement as i32;
        field
            .refinement
            .parents(level)
            .iter()
            .flat_map(|&parent| {
                let corner = shape.unpack(level - 1, parent) * r;
                (0..shape.brick_cells()).map(move |local| corner + shape.unlocal(local))
            })
            .collect()
    };
    let half_diagonal = 0.5 * 3f32.sqrt() * shape.cell_size(level);
    let mut sharp: Vec<(f32, u32)> = existing
        .iter()
        .filter(|&&g| shape.centre(level, g).length() + half_diagonal >= unread)
        .filter_map(|&g| {
            let own = light(g);
            let change = [IVec3::X, IVec3::Y, IVec3::Z]
                .map(|axis| (own - 0.5 * (light(g + axis) + light(g - axis))).abs())
                .into_iter()
                .fold(0.0f32, f32::max);
            (change > floor).then(|| (change, shape.pack(level, g)))
        })
        .collect();
    sharp.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let exists = |g: IVec3| field.refinement.cell_index(shape, level, g).is_some();
    let neighbours = |g: IVec3| {
        (0..27)
            .map(move |k| g + IVec3::new(k % 3 - 1, (k / 3) % 3 - 1, k / 9 - 1))
            .filter(move |&m| exists(m))
    };
    let mut chosen = std::collections::HashSet::new();
    for &(_, cell) in &sharp {
        let g = shape.unpack(level, cell);
        let new: Vec<u32> = neighbours(g)
            .map(|m| shape.pack(level, m))
            .filter(|m| !chosen.contains(m))
            .collect();
        if chosen.len() + new.len() > max_cells {
            break;
        }
        chosen.extend(new);
    }
    let mut chosen: Vec<u32> = chosen.into_iter().collect();
    chosen.sort_unstable();
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::caustics::adaptive::Light;
    use crate::caustics::adaptive::layout::{AdaptiveShape, Refinement};
    use glam::Vec3;

    fn shape() -> AdaptiveShape {
        AdaptiveShape {
            coarse: 8,
            refinement: 2,
            levels: 1,
            half_extent: 1.0,
        }
    }

    /// Level-0 light per packed cell.
    struct Coarse(Vec<f32>);

    impl Cells for Coarse {
        fn cell(&self, _: u32, index: usize) -> Light {
            Light {
                colour: Vec3::splat(self.0[index]),
                vector: Vec3::ZERO,
            }
        }
    }

    fn split(light: &Coarse, floor: f32, unread: f32, max_cells: usize) -> Vec<u32> {
        let shape = shape();
        let refinement = Refinement::default();
        let field = Field {
            shape: &shape,
            refinement: &refinement,
            cells: light,
        };
        cells_to_split(&field, 0, floor, unread, max_cells)
    }

    #[test]
    fn a_focus_is_split_with_its_neighbours_within_the_budget() {
        let shape = shape();
        let index = |x, y, z| shape.pack(0, IVec3::new(x, y, z));
        // A linear ramp (which trilinear interpolation holds) with two bright spots.
        let mut light = Coarse((0..shape.coarse_cells()).map(|i| 0.1 * (i % 8) as f32).collect());
        let (focus, second) = (index(4, 4, 4), index(1, 1, 1));
        light.0[focus as usize] += 50.0;
        light.0[second as usize] += 2.0;
        let all = split(&light, 0.06, 0.0, 1000);
        assert!(all.contains(&focus) && all.contains(&second));
        // A spot and its six face neighbours (which differ from the spot's mean with
        // the far side) are sharp: each with its 26 neighbours, the 3^3 block around
        // the spot and a 3x3 slab on each face, 27 + 6 x 9 cells around the focus and
        // 27 + 3 x 9 at the grid's corner around the second spot. Nothing of the ramp.
        assert_eq!(all.len(), 81 + 54, "the ramp is not split");
        let tight = split(&light, 0.06, 0.0, 27);
        assert_eq!(tight.len(), 27, "only the brightest focus fits");
        assert!(tight.contains(&focus) && !tight.contains(&second));
        assert!(split(&light, 100.0, 0.0, 1000).is_empty(), "below the floor");
        assert!(split(&light, 0.06, 0.0, 5).is_empty(), "no neighbourhood fits");
    }

    #[test]
    fn cells_inside_the_unread_core_are_not_split_for_their_own_sake() {
        let shape = shape();
        let mut light = Coarse(vec![0.0; shape.coarse_cells()]);
        let centre = shape.pack(0, IVec3::new(4, 4, 4));
        light.0[centre as usize] = 10.0;
        // The spot and the cells next to it lie wholly inside a ball of radius 0.9.
        assert!(split(&light, 0.05, 0.9, 1000).is_empty());
        assert!(!split(&light, 0.05, 0.0, 1000).is_empty());
    }
}
