//! Spherical harmonics per shell per light sample (paper sec. 4.3, its second SH
//! variant): in a shell layout, each light sample's values on one shell
//! are a function over the shell's geodesic directions; this keeps its least-squares
//! fit by real spherical harmonics of one order (the convention of `harmonics.rs`:
//! order 5 is 36 coefficients, order 15 is 256) instead of its values. A light sample
//! then costs `shells * (order + 1)^2` RGB coefficients instead of `shells *
//! directions` values (48 shells of 2562 directions: 256 coefficients are a tenth).
//!
//! A read rebuilds the values at the three directions of the hit's triangle on its two
//! shells, from a table of the basis at every direction of the shells, and interpolates
//! them with the full table's weights: the only difference from the full table is the
//! fit, which blurs what varies faster over the directions than the order holds (the
//! paper found 5th order "unconvincing"). The rebuild is a dot product of
//! `(order + 1)^2` terms per cell read, six per lookup.

use std::borrow::Cow;
use std::sync::Arc;

use glam::Vec3;
use rayon::prelude::*;

use super::cell_table::CellStorage;
use super::harmonics;
use super::layout::{CellWeights, ShellLayout};

/// Per light sample and shell, the harmonic coefficients of the values over the
/// shell's directions.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ShellHarmonics {
    order: u32,
    shells: usize,
    directions: usize,
    /// `tables * shells * (order + 1)^2` RGB coefficients, table-major, then shell.
    coefficients: Vec<[f32; 3]>,
    /// `directions * (order + 1)^2`: every `Y_lm` at each direction of the shells.
    basis: Arc<Vec<f32>>,
}

/// The basis table of `order` at every direction of `layout`'s shells, or why the
/// directions cannot determine that order.
pub(crate) fn basis_table(order: u32, layout: &ShellLayout) -> Result<Arc<Vec<f32>>, String> {
    check_order(order, layout)?;
    Ok(Arc::new(
        layout
            .shell_directions()
            .iter()
            .flat_map(|&d| harmonics::basis(order, d))
            .collect(),
    ))
}

fn check_order(order: u32, layout: &ShellLayout) -> Result<(), String> {
    let (count, directions) = (harmonics::coefficient_count(order), layout.directions_per_shell());
    if !(1..=harmonics::MAX_ORDER).contains(&order) || directions < count {
        return Err(format!(
            "shell harmonics of order {order} ({count} coefficients) over {directions} directions per shell \
             (orders 1 to 15, at most one coefficient per direction)"
        ));
    }
    Ok(())
}

/// The coefficients of `tables` (each `shells * directions` values, shell-major) fitted
/// per shell at `order`: `tables * shells * (order + 1)^2` RGB coefficients.
pub(crate) fn fit(order: u32, layout: &ShellLayout, tables: &[Cow<'_, [[f32; 3]]>]) -> Result<Vec<[f32; 3]>, String> {
    check_order(order, layout)?;
    let directions = layout.directions_per_shell();
    let projection = harmonics::projection(order, layout.shell_directions())?;
    let count = harmonics::coefficient_count(order);
    let shells = layout.radii().len();
    Ok((0..tables.len() * shells)
        .into_par_iter()
        .flat_map_iter(|table_shell| {
            let (table, shell) = (table_shell / shells, table_shell % shells);
            let values = &tables[table][shell * directions..(shell + 1) * directions];
            let projection = &projection;
            (0..count).map(move |k| {
                let row = &projection[k * directions..(k + 1) * directions];
                let sum: Vec3 = row.iter().zip(values).map(|(&p, &v)| Vec3::from(v) * p).sum();
                sum.to_array()
            })
        })
        .collect())
}

impl ShellHarmonics {
    /// Coefficients of `order` for `layout` (as [`fit`] makes them), reading with
    /// `basis` (from [`basis_table`], shared by the values and vectors of a volume).
    pub fn new(
        order: u32,
        layout: &ShellLayout,
        coefficients: Vec<[f32; 3]>,
        basis: Arc<Vec<f32>>,
    ) -> Result<Self, String> {
        check_order(order, layout)?;
        let (count, shells, directions) = (
            harmonics::coefficient_count(order),
            layout.radii().len(),
            layout.directions_per_shell(),
        );
        if !coefficients.len().is_multiple_of(shells * count) || basis.len() != directions * count {
            return Err(format!(
                "{} shell-harmonic coefficients are not whole tables of {shells} shells of {count}",
                coefficients.len()
            ));
        }
        if !coefficients.iter().flatten().all(|c| c.is_finite()) {
            return Err("a shell-harmonic coefficient is not finite".into());
        }
        Ok(Self {
            order,
            shells,
            directions,
            coefficients,
            basis,
        })
    }

    /// The coefficients as stored: per table, per shell, `(order + 1)^2` of them.
    pub fn coefficients(&self) -> &[[f32; 3]] {
        &self.coefficients
    }

    /// Bytes of the basis table, shared by a volume's values and vectors.
    pub fn basis_bytes(&self) -> usize {
        self.basis.len() * 4
    }

    fn count(&self) -> usize {
        harmonics::coefficient_count(self.order)
    }

    /// The rebuilt value at `direction` of `shell` of table `table`.
    #[inline(always)]
    fn rebuilt(&self, table: usize, shell: usize, direction: usize) -> Vec3 {
        let count = self.count();
        let start = (table * self.shells + shell) * count;
        let coefficients = &self.coefficients[start..start + count];
        let basis = &self.basis[direction * count..(direction + 1) * count];
        coefficients.iter().zip(basis).map(|(&c, &y)| Vec3::from(c) * y).sum()
    }
}

impl CellStorage for ShellHarmonics {
    fn cell_count(&self) -> usize {
        self.coefficients.len() / self.count() * self.directions
    }

    fn memory_bytes(&self) -> usize {
        self.coefficients.len() * 12
    }

    fn value(&self, index: usize) -> [f32; 3] {
        let cells = self.shells * self.directions;
        let (table, cell) = (index / cells, index % cells);
        self.rebuilt(table, cell / self.directions, cell % self.directions)
            .to_array()
    }

    #[inline]
    fn weighted_sum(&self, sample: usize, _first: usize, weights: &CellWeights) -> Vec3 {
        weights
            .iter()
            .map(|(cell, w)| {
                let cell = cell as usize;
                self.rebuilt(sample, cell / self.directions, cell % self.directions) * w
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3A;

    use super::*;

    /// Two tables of 3 shells of level-2 directions (162) whose values on every shell
    /// are harmonics of order 3 with coefficients that differ per table, shell and
    /// channel.
    fn low_order_field(layout: &ShellLayout) -> Vec<Vec<[f32; 3]>> {
        (0..2)
            .map(|table| {
                (0..layout.radii().len())
                    .flat_map(|shell| {
                        layout.shell_directions().iter().map(move |&d| {
                            let y = harmonics::basis(3, d);
                            std::array::from_fn(|c| {
                                y.iter()
                                    .enumerate()
                                    .map(|(i, y)| y * ((i + 3 * shell + 7 * table + 11 * c) as f32 * 0.61).sin())
                                    .sum()
                            })
                        })
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_field_of_lower_order_on_every_shell_reads_back_exactly() {
        let layout = ShellLayout::new(vec![0.5, 1.0, 2.0], 2).expect("valid shells");
        let tables = low_order_field(&layout);
        let borrowed: Vec<Cow<'_, [[f32; 3]]>> = tables.iter().map(|t| Cow::Borrowed(&t[..])).collect();
        let order = 5;
        let coefficients = fit(order, &layout, &borrowed).expect("162 directions determine order 5");
        assert_eq!(coefficients.len(), 2 * 3 * 36);
        let basis = basis_table(order, &layout).expect("order 5");
        let storage = ShellHarmonics::new(order, &layout, coefficients, basis).expect("consistent");
        let cells = layout.cell_count();
        assert_eq!(storage.cell_count(), 2 * cells);
        assert_eq!(storage.memory_bytes(), 2 * 3 * 36 * 12);
        for (table, values) in tables.iter().enumerate() {
            for (cell, expected) in values.iter().enumerate() {
                let back = storage.value(table * cells + cell);
                for c in 0..3 {
                    assert!(
                        (back[c] - expected[c]).abs() < 2e-4,
                        "table {table} cell {cell}: {back:?} vs {expected:?}"
                    );
                }
            }
        }
        // A lookup's read equals the weighted sum of the rebuilt cells.
        let weights = layout
            .interpolation(Vec3A::new(0.3, 0.9, -0.4))
            .expect("inside the outer shell");
        let expected: Vec3 = weights
            .iter()
            .map(|(cell, w)| Vec3::from(tables[1][cell as usize]) * w)
            .sum();
        let read = storage.weighted_sum(1, cells, &weights);
        assert!((read - expected).abs().max_element() < 1e-4, "{read} vs {expected}");
    }

    #[test]
    fn a_sharp_field_is_blurred_and_orders_the_directions_cannot_hold_are_refused() {
        // One bright direction per shell: order 5 spreads it, order 11 less so.
        let layout = ShellLayout::new(vec![1.0, 2.0], 2).expect("valid shells");
        let directions = layout.directions_per_shell();
        let spike: Vec<[f32; 3]> = (0..layout.cell_count())
            .map(|cell| if cell % directions == 7 { [1.0; 3] } else { [0.0; 3] })
            .collect();
        let tables = [Cow::Borrowed(&spike[..])];
        let peak_of = |order: u32| {
            let storage = ShellHarmonics::new(
                order,
                &layout,
                fit(order, &layout, &tables).expect("fits"),
                basis_table(order, &layout).expect("order"),
            )
            .expect("consistent");
            storage.value(7)[0]
        };
        let (coarse, fine) = (peak_of(5), peak_of(11));
        assert!(coarse < fine && fine < 1.0, "peaks {coarse} and {fine} of 1");
        for order in [0, 12, 16] {
            let error = fit(order, &layout, &tables).expect_err("162 directions hold orders 1 to 11");
            assert!(error.contains("shell harmonics of order"), "{error}");
        }
        let short = vec![[0.0; 3]; 35];
        assert!(ShellHarmonics::new(5, &layout, short, basis_table(5, &layout).expect("order 5")).is_err());
        let bad = vec![[f32::NAN; 3]; 2 * 36];
        assert!(ShellHarmonics::new(5, &layout, bad, basis_table(5, &layout).expect("order 5")).is_err());
    }
}
