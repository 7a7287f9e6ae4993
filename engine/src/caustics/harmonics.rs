//! Spherical harmonics over light directions (paper sec. 4.3, its "SH" data): each cell's caustic as a function of the light direction is fitted by
//! real spherical harmonics, so a volume stores `(order + 1)^2` coefficient tables
//! instead of one table per light sample. Evaluating the basis at the light direction
//! happens once per frame per emitter (in the light-sample selection); per hit the
//! lookup is a weighted sum over the coefficient tables, as over blended samples.
//!
//! Convention: orthonormal real harmonics `Y_lm`, `l <= order`, `-l <= m <= l`, at index
//! `l (l + 1) + m` (order 5 is 36 coefficients, order 15 is 256); polar angle from the
//! object's +Y axis, azimuth `atan2(z, x)`; no Condon-Shortley phase. The coefficients
//! are the least-squares fit to the baked light samples (exact for a field that is
//! itself of that order), and a light with an angular radius is the zonal convolution
//! of the fit with a uniform cap (Funk-Hecke), which keeps the mean (band 0) unchanged.

use glam::Vec3A;

/// Highest order a volume may use (256 coefficients).
pub const MAX_ORDER: u32 = 15;

/// Number of coefficients of an order.
pub fn coefficient_count(order: u32) -> usize {
    ((order + 1) * (order + 1)) as usize
}

/// The band `l` of coefficient `index`.
pub fn band(index: usize) -> u32 {
    (index as f64).sqrt() as u32
}

/// Every `Y_lm` of `order` at the unit direction `d` (index `l (l + 1) + m`), in f64.
fn basis_f64(order: u32, d: Vec3A) -> Vec<f64> {
    let d = d.normalize_or(Vec3A::Y);
    let (x, y, z) = (f64::from(d.x), f64::from(d.y), f64::from(d.z));
    let cos_theta = y.clamp(-1.0, 1.0);
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let phi = z.atan2(x);
    let order = order as usize;
    let mut out = vec![0.0; (order + 1) * (order + 1)];
    // Associated Legendre P_l^m(cos theta) by the standard recurrences, m >= 0.
    let mut legendre = vec![vec![0.0f64; order + 1]; order + 1];
    let mut diagonal = 1.0;
    for m in 0..=order {
        if m > 0 {
            diagonal *= (2 * m - 1) as f64 * sin_theta;
        }
        legendre[m][m] = diagonal;
        if m < order {
            legendre[m + 1][m] = cos_theta * (2 * m + 1) as f64 * diagonal;
        }
        for l in m + 2..=order {
            legendre[l][m] = ((2 * l - 1) as f64 * cos_theta * legendre[l - 1][m]
                - (l + m - 1) as f64 * legendre[l - 2][m])
                / (l - m) as f64;
        }
    }
    for l in 0..=order {
        for m in 0..=l {
            // K_lm = sqrt((2l + 1) / 4 pi * (l - m)! / (l + m)!).
            let ratio: f64 = (l - m + 1..=l + m).map(|k| 1.0 / k as f64).product();
            let k = ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI) * ratio).sqrt();
            if m == 0 {
                out[l * (l + 1)] = k * legendre[l][0];
            } else {
                let scaled = std::f64::consts::SQRT_2 * k * legendre[l][m];
                out[l * (l + 1) + m] = scaled * (m as f64 * phi).cos();
                out[l * (l + 1) - m] = scaled * (m as f64 * phi).sin();
            }
        }
    }
    out
}

/// Every `Y_lm` of `order` at the unit direction `d` (index `l (l + 1) + m`).
pub fn basis(order: u32, d: Vec3A) -> Vec<f32> {
    basis_f64(order, d).into_iter().map(|v| v as f32).collect()
}

/// Per band `l <= order`, the factor by which averaging over a cone of half-angle
/// `angular_radius` (a uniform cap) scales band `l`: `(P_{l-1}(c) - P_{l+1}(c)) / ((2l +
/// 1)(1 - c))` with `c = cos(angular_radius)`, and 1 for band 0 and for a point light.
pub fn cap_factors(order: u32, angular_radius: f32) -> Vec<f32> {
    let c = f64::from(angular_radius).cos();
    if 1.0 - c < 1e-9 {
        return vec![1.0; order as usize + 1];
    }
    // Legendre polynomials P_0 .. P_{order + 1} at c.
    let mut p = vec![1.0, c];
    for l in 2..=order as usize + 1 {
        p.push(((2 * l - 1) as f64 * c * p[l - 1] - (l - 1) as f64 * p[l - 2]) / l as f64);
    }
    (0..=order as usize)
        .map(|l| {
            if l == 0 {
                1.0
            } else {
                ((p[l - 1] - p[l + 1]) / ((2 * l + 1) as f64 * (1.0 - c))) as f32
            }
        })
        .collect()
}

/// The least-squares projection from values at `directions` onto the harmonics of
/// `order`: a `coefficients x directions` matrix (row-major) `P` with `c = P f`. Fails
/// when the directions are too few or too clustered to determine every coefficient.
pub fn projection(order: u32, directions: &[Vec3A]) -> Result<Vec<f32>, String> {
    let k = coefficient_count(order);
    let n = directions.len();
    if n < k {
        return Err(format!(
            "{n} light samples cannot determine the {k} harmonics of order {order}"
        ));
    }
    let rows: Vec<Vec<f64>> = directions.iter().map(|&d| basis_f64(order, d)).collect();
    // Normal equations A = Y^T Y, factored A = L L^T (Cholesky).
    let mut a = vec![0.0f64; k * k];
    for row in &rows {
        for i in 0..k {
            for j in 0..=i {
                a[i * k + j] += row[i] * row[j];
            }
        }
    }
    let largest = (0..k).map(|i| a[i * k + i]).fold(0.0, f64::max);
    let mut lower = vec![0.0f64; k * k];
    for i in 0..k {
        for j in 0..=i {
            let sum: f64 = a[i * k + j] - (0..j).map(|q| lower[i * k + q] * lower[j * k + q]).sum::<f64>();
            if i == j {
                if sum <= largest * 1e-10 {
                    return Err(format!(
                        "the {n} light samples do not determine the harmonics of order {order} (singular fit)"
                    ));
                }
                lower[i * k + i] = sum.sqrt();
            } else {
                lower[i * k + j] = sum / lower[j * k + j];
            }
        }
    }
    // P = A^-1 Y^T, one column (direction) at a time.
    let mut out = vec![0.0f32; k * n];
    let mut column = vec![0.0f64; k];
    for (s, row) in rows.iter().enumerate() {
        // Forward: L z = y; back: L^T c = z.
        for i in 0..k {
            let sum: f64 = row[i] - (0..i).map(|q| lower[i * k + q] * column[q]).sum::<f64>();
            column[i] = sum / lower[i * k + i];
        }
        for i in (0..k).rev() {
            let sum: f64 = column[i] - (i + 1..k).map(|q| lower[q * k + i] * column[q]).sum::<f64>();
            column[i] = sum / lower[i * k + i];
        }
        for i in 0..k {
            out[i * n + s] = column[i] as f32;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::caustics::geodesic::GeodesicSphere;

    #[test]
    fn each_band_sums_to_its_addition_theorem_value() {
        // sum_m Y_lm(d)^2 = (2l + 1) / 4 pi for every direction: the normalisation of
        // every band up to order 15, poles included.
        for d in [Vec3A::Y, -Vec3A::Y, Vec3A::X, Vec3A::new(0.3, -0.5, 0.81).normalize()] {
            let y = basis_f64(MAX_ORDER, d);
            for l in 0..=MAX_ORDER as usize {
                let sum: f64 = (l * l..(l + 1) * (l + 1)).map(|i| y[i] * y[i]).sum();
                let expected = (2 * l + 1) as f64 / (4.0 * std::f64::consts::PI);
                assert!(
                    (sum - expected).abs() < 1e-9 * expected,
                    "band {l} at {d}: {sum} vs {expected}"
                );
            }
        }
        assert!((basis(0, Vec3A::Z)[0] - 0.282_094_8).abs() < 1e-6);
        assert_eq!(band(0), 0);
        assert_eq!(band(3), 1);
        assert_eq!(band(35), 5);
        assert_eq!(band(255), 15);
    }

    #[test]
    fn a_field_of_the_same_order_is_fitted_exactly() {
        let directions = GeodesicSphere::new(3).vertices().to_vec();
        for order in [5, 15] {
            let k = coefficient_count(order);
            // A field of order 3 (16 arbitrary coefficients), fitted at the higher order.
            let truth: Vec<f32> = (0..k)
                .map(|i| if i < 16 { (i as f32 * 0.37).sin() } else { 0.0 })
                .collect();
            let values: Vec<f32> = directions
                .iter()
                .map(|&d| basis(order, d).iter().zip(&truth).map(|(y, c)| y * c).sum())
                .collect();
            let p = projection(order, &directions).expect("642 directions determine order 15");
            for (i, expected) in truth.iter().enumerate() {
                let fitted: f32 = (0..directions.len())
                    .map(|s| p[i * directions.len() + s] * values[s])
                    .sum();
                assert!(
                    (fitted - expected).abs() < 2e-4,
                    "order {order}, coefficient {i}: {fitted} vs {expected}"
                );
            }
        }
        let error = projection(5, &directions[..20]).expect_err("20 directions, 36 coefficients");
        assert!(error.contains("cannot determine"), "{error}");
    }

    #[test]
    fn cap_factors_keep_the_mean_and_shrink_higher_bands() {
        assert_eq!(cap_factors(5, 0.0), vec![1.0; 6]);
        let factors = cap_factors(15, 0.2);
        assert_eq!(factors[0], 1.0);
        assert!(factors.windows(2).take(10).all(|w| w[1] < w[0]), "{factors:?}");
        // Small caps: 1 - l (l + 1) a^2 / 8 to first order.
        let small = cap_factors(3, 0.01);
        assert!((small[2] - (1.0 - 6.0 * 0.0001 / 8.0)).abs() < 1e-6, "{small:?}");
        // The whole sphere keeps only the mean.
        let sphere = cap_factors(4, std::f32::consts::PI);
        assert!(sphere[1..].iter().all(|f| f.abs() < 1e-5), "{sphere:?}");
    }
}
