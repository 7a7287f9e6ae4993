//! Principal components across light samples (a representation beyond the
//! paper, after clustered PCA in later precomputed-transfer work, here with one
//! cluster): a volume's light samples are replaced by their mean table and the `count`
//! tables along which they vary most, and each light sample by its coordinates in that
//! basis. A light sample `i` reads back as `mean + sum_k a_ik component_k`, the best
//! such approximation in the least-squares sense. The per-frame light-sample selection
//! turns its blend weights into weights on the basis tables, so the lookup is a
//! weighted sum over `count + 1` tables, as for harmonics.
//!
//! Computed through the Gram matrix of the centred samples (`N x N`, f64, cyclic Jacobi
//! rotations), which is small next to the tables for the paper's sample counts.
//! Directional volumes fit their values and vectors together: one set of coordinates
//! per sample for both.

use rayon::prelude::*;

/// Most light samples a basis is computed for (the Gram matrix is `N^2`).
pub const MAX_SAMPLES: usize = 2562;

/// The basis tables and coordinates of a set of light samples.
pub struct Basis {
    /// `count + 1` tables, the mean first, table-major (`(count + 1) * cells`).
    pub values: Vec<[f32; 3]>,
    /// The same for the vectors of directional storage (else empty).
    pub vectors: Vec<[f32; 3]>,
    /// Per light sample, its `count + 1` coordinates (1 for the mean first).
    pub coordinates: Vec<f32>,
}

/// Eigenvalues (descending) and unit eigenvectors (`vectors[k * n + i]`) of the
/// symmetric `n x n` matrix `a` (row-major), by cyclic Jacobi rotations. Each vector's
/// largest entry is made positive, so the result does not depend on the rotation order
/// beyond rounding.
fn symmetric_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = vec![0.0f64; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let scale: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt().max(f64::MIN_POSITIVE);
    for _sweep in 0..60 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum::<f64>()
            .sqrt();
        if off <= 1e-13 * scale {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&x, &y| a[y * n + y].total_cmp(&a[x * n + x]));
    let values = order.iter().map(|&k| a[k * n + k]).collect();
    let mut vectors = vec![0.0f64; n * n];
    for (rank, &k) in order.iter().enumerate() {
        let column: Vec<f64> = (0..n).map(|i| v[i * n + k]).collect();
        let largest = column
            .iter()
            .copied()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        let sign = if largest < 0.0 { -1.0 } else { 1.0 };
        for (i, x) in column.into_iter().enumerate() {
            vectors[rank * n + i] = sign * x;
        }
    }
    (values, vectors)
}

/// Dot product of two tables in f64.
fn dot(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            f64::from(x[0]) * f64::from(y[0]) + f64::from(x[1]) * f64::from(y[1]) + f64::from(x[2]) * f64::from(y[2])
        })
        .sum()
}

/// `sum_i weights[i] * tables[i]`, in f64 per cell.
fn combine(tables: &[&[[f32; 3]]], weights: &[f64]) -> Vec<[f32; 3]> {
    let cells = tables.first().map_or(0, |t| t.len());
    (0..cells)
        .into_par_iter()
        .with_min_len(1024)
        .map(|c| {
            let mut sum = [0.0f64; 3];
            for (table, &w) in tables.iter().zip(weights) {
                for channel in 0..3 {
                    sum[channel] += w * f64::from(table[c][channel]);
                }
            }
            sum.map(|x| x as f32)
        })
        .collect()
}

/// The mean and `count` principal components of `samples` (one table each, equal
/// lengths), fitted together with `vectors` when given. Fails for fewer than `count +
/// 1` samples or more than [`MAX_SAMPLES`].
pub fn principal_components(
    samples: &[&[[f32; 3]]],
    vectors: Option<&[&[[f32; 3]]]>,
    count: usize,
) -> Result<Basis, String> {
    let n = samples.len();
    if count == 0 || count >= n {
        return Err(format!(
            "{count} components of {n} light samples (1 to {})",
            n.saturating_sub(1)
        ));
    }
    if n > MAX_SAMPLES {
        return Err(format!("components of {n} light samples (at most {MAX_SAMPLES})"));
    }
    let uniform = vec![1.0 / n as f64; n];
    let value_mean = combine(samples, &uniform);
    let vector_mean = vectors.map(|v| combine(v, &uniform));
    // Gram matrix of the centred samples, expanded as
    // <x_i - m, x_j - m> = <x_i, x_j> - <x_i, m> - <m, x_j> + <m, m>.
    let gram_of = |tables: &[&[[f32; 3]]], mean: &[[f32; 3]]| -> Vec<f64> {
        let with_mean: Vec<f64> = tables.par_iter().map(|t| dot(t, mean)).collect();
        let mean_mean = dot(mean, mean);
        let rows: Vec<Vec<f64>> = (0..n)
            .into_par_iter()
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if j < i {
                            0.0
                        } else {
                            dot(tables[i], tables[j]) - with_mean[i] - with_mean[j] + mean_mean
                        }
                    })
                    .collect()
            })
            .collect();
        let mut gram = vec![0.0f64; n * n];
        for i in 0..n {
            for j in i..n {
                gram[i * n + j] = rows[i][j];
                gram[j * n + i] = rows[i][j];
            }
        }
        gram
    };
    let mut gram = gram_of(samples, &value_mean);
    if let (Some(vectors), Some(mean)) = (vectors, &vector_mean) {
        for (g, v) in gram.iter_mut().zip(gram_of(vectors, mean)) {
            *g += v;
        }
    }
    let (eigenvalues, eigenvectors) = symmetric_eigen(gram, n);
    let largest = eigenvalues.first().copied().unwrap_or(0.0).max(0.0);
    let mut coordinates = vec![0.0f32; n * (count + 1)];
    let mut values = value_mean.clone();
    let mut vector_tables = vector_mean.clone().unwrap_or_default();
    for k in 0..count {
        let lambda = eigenvalues[k];
        let v = &eigenvectors[k * n..(k + 1) * n];
        // Component k = sum_i v_i (x_i - m) / sqrt(lambda); a_ik = sqrt(lambda) v_i.
        // A direction with no variance gets a zero table.
        let usable = lambda > largest * 1e-12 && lambda > 0.0;
        let scale = if usable { 1.0 / lambda.sqrt() } else { 0.0 };
        let weights: Vec<f64> = v.iter().map(|x| x * scale).collect();
        let offset: f64 = weights.iter().sum();
        let centre = |tables: &[&[[f32; 3]]], mean: &[[f32; 3]]| -> Vec<[f32; 3]> {
            combine(tables, &weights)
                .into_iter()
                .zip(mean)
                .map(|(c, m)| [0, 1, 2].map(|ch| (f64::from(c[ch]) - offset * f64::from(m[ch])) as f32))
                .collect()
        };
        values.extend(centre(samples, &value_mean));
        if let (Some(vectors), Some(mean)) = (vectors, &vector_mean) {
            vector_tables.extend(centre(vectors, mean));
        }
        for i in 0..n {
            coordinates[i * (count + 1) + k + 1] = if usable { (lambda.sqrt() * v[i]) as f32 } else { 0.0 };
        }
    }
    for i in 0..n {
        coordinates[i * (count + 1)] = 1.0;
    }
    Ok(Basis {
        values,
        vectors: if vectors.is_some() { vector_tables } else { Vec::new() },
        coordinates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eigen_solver_diagonalises() {
        let n = 5;
        let a: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                1.0 / (1 + i + j) as f64 + if i == j { 0.5 } else { 0.0 }
            })
            .collect();
        let (values, vectors) = symmetric_eigen(a.clone(), n);
        assert!(values.windows(2).all(|w| w[0] >= w[1]));
        for k in 0..n {
            let v = &vectors[k * n..(k + 1) * n];
            for i in 0..n {
                let av: f64 = (0..n).map(|j| a[i * n + j] * v[j]).sum();
                assert!((av - values[k] * v[i]).abs() < 1e-10, "A v = lambda v for {k}");
            }
        }
    }

    #[test]
    fn samples_of_low_rank_come_back_exactly() {
        // Twelve samples, each the mean plus two fixed patterns in varying amounts.
        let cells = 50;
        let pattern = |p: usize, c: usize| ((c * (p + 3)) as f32 * 0.37).sin();
        let tables: Vec<Vec<[f32; 3]>> = (0..12)
            .map(|i| {
                let (a, b) = ((i as f32 * 0.9).cos(), (i as f32 * 0.4).sin() * 2.0);
                (0..cells)
                    .map(|c| {
                        [
                            1.0 + a * pattern(0, c) + b * pattern(1, c),
                            0.5 * a * pattern(1, c),
                            2.0,
                        ]
                    })
                    .collect()
            })
            .collect();
        let refs: Vec<&[[f32; 3]]> = tables.iter().map(|t| t.as_slice()).collect();
        let basis = principal_components(&refs, None, 2).expect("12 samples, 2 components");
        for (i, table) in tables.iter().enumerate() {
            for (c, value) in table.iter().enumerate() {
                for (ch, &expected) in value.iter().enumerate() {
                    let back: f32 = (0..3)
                        .map(|k| basis.coordinates[i * 3 + k] * basis.values[k * cells + c][ch])
                        .sum();
                    assert!(
                        (back - expected).abs() < 1e-4,
                        "sample {i} cell {c}: {back} vs {expected}"
                    );
                }
            }
        }
        assert!(
            principal_components(&refs, None, 12).is_err(),
            "12 components of 12 samples"
        );
        assert!(principal_components(&refs, None, 0).is_err());
    }
}
