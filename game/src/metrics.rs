//! Image error metrics of a test image against a reference: RMSE, relative mean
//! absolute error and PSNR, over all pixels or a region; and the error of the caustic
//! alone in the caustic region, which `game compare`, `game strip` and `game quality`
//! all report.

use glam::Vec3;
use serde::Serialize;

/// Image error metrics over a set of pixels.
#[derive(Serialize)]
pub struct ErrorMetrics {
    /// Root mean square error per channel.
    pub rmse: f64,
    /// Sum of absolute errors over the sum of reference magnitudes.
    pub relative_mae: f64,
    /// 20 log10(reference peak / RMSE), dB.
    #[serde(rename = "psnr_db")]
    pub psnr: f64,
    /// Pixels included.
    pub pixels: usize,
}

/// The pixels where a reference's caustic, its excess over the caustic-free image
/// `off` (channel mean), is above a threshold, and that caustic's sum over them.
pub struct CausticRegion {
    /// Pixel indices, ascending.
    pub pixels: Vec<usize>,
    /// Sum of the reference's caustic over `pixels`.
    pub caustic_sum: f64,
}

impl CausticRegion {
    /// The region of `reference` over `off` above `threshold` (W/m^2/sr).
    pub fn new(reference: &[Vec3], off: &[Vec3], threshold: f32) -> Self {
        let caustic = |i: usize| (reference[i] - off[i]).element_sum() / 3.0;
        let pixels: Vec<usize> = (0..reference.len()).filter(|&i| caustic(i) > threshold).collect();
        let caustic_sum = pixels.iter().map(|&i| f64::from(caustic(i))).sum();
        Self { pixels, caustic_sum }
    }

    /// The relative L1 error of `test`'s caustic: the sum over the region of
    /// `|test - reference|` (channel mean) over the reference's caustic sum.
    pub fn relative_l1(&self, test: &[Vec3], reference: &[Vec3]) -> f64 {
        self.pixels
            .iter()
            .map(|&i| f64::from((test[i] - reference[i]).abs().element_sum() / 3.0))
            .sum::<f64>()
            / self.caustic_sum
    }

    /// `test`'s caustic (its excess over `off`) summed over the region, over the
    /// reference's.
    pub fn energy(&self, test: &[Vec3], off: &[Vec3]) -> f64 {
        self.pixels
            .iter()
            .map(|&i| f64::from((test[i] - off[i]).element_sum() / 3.0))
            .sum::<f64>()
            / self.caustic_sum
    }
}

/// Metrics over the pixels `include` accepts.
pub fn metrics(test: &[Vec3], reference: &[Vec3], include: impl Fn(usize) -> bool) -> ErrorMetrics {
    let (mut squared, mut absolute, mut magnitude, mut peak, mut pixels) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0);
    for (_, (a, b)) in test.iter().zip(reference).enumerate().filter(|(i, _)| include(*i)) {
        for (x, y) in a.to_array().into_iter().zip(b.to_array()) {
            let d = f64::from(x - y);
            squared += d * d;
            absolute += d.abs();
            magnitude += f64::from(y.abs());
            peak = peak.max(f64::from(y.abs()));
        }
        pixels += 1;
    }
    let rmse = (squared / (3 * pixels.max(1)) as f64).sqrt();
    ErrorMetrics {
        rmse,
        relative_mae: absolute / magnitude.max(1e-30),
        psnr: 20.0 * (peak.max(1e-30) / rmse.max(1e-30)).log10(),
        pixels,
    }
}

/// The caustic error the accuracy targets are stated in: each image's caustic (its
/// excess over the caustic-free image `off`, channel mean) after a 3x3 box blur,
/// compared over the pixels where either caustic exceeds `fraction` of the typical
/// direct light (the median of `off` over its lit pixels).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct BlurredCausticError {
    /// `sum |test - reference| / sum reference` over the region.
    pub relative_l1: f64,
    /// The test's caustic summed over the whole image, over the reference's.
    pub energy_ratio: f64,
    /// Pixels in the region.
    pub pixels: usize,
}

impl BlurredCausticError {
    /// The error of `test`'s caustic against `reference`'s, both over `off`, for
    /// images `width` pixels wide; `None` when neither image has a caustic.
    pub fn new(test: &[Vec3], reference: &[Vec3], off: &[Vec3], width: usize, fraction: f32) -> Option<Self> {
        let mut lit: Vec<f32> = off.iter().map(|p| p.element_sum() / 3.0).filter(|&v| v > 0.0).collect();
        if lit.is_empty() || width == 0 {
            return None;
        }
        let middle = lit.len() / 2;
        let typical = *lit.select_nth_unstable_by(middle, f32::total_cmp).1;
        let ours = box_blur_3x3(&caustic_of(test, off), width);
        let theirs = box_blur_3x3(&caustic_of(reference, off), width);
        let threshold = fraction * typical;
        let (mut difference, mut total, mut pixels) = (0.0f64, 0.0f64, 0);
        for (a, b) in ours.iter().zip(&theirs) {
            if *a > threshold || *b > threshold {
                difference += f64::from((a - b).abs());
                total += f64::from(*b);
                pixels += 1;
            }
        }
        let energy =
            ours.iter().map(|&v| f64::from(v)).sum::<f64>() / theirs.iter().map(|&v| f64::from(v)).sum::<f64>();
        (pixels > 0 && total > 0.0).then_some(Self {
            relative_l1: difference / total,
            energy_ratio: energy,
            pixels,
        })
    }
}

/// The channel mean of `image` minus `off`, per pixel.
fn caustic_of(image: &[Vec3], off: &[Vec3]) -> Vec<f32> {
    image
        .iter()
        .zip(off)
        .map(|(a, b)| (*a - *b).element_sum() / 3.0)
        .collect()
}

/// The mean over each pixel's 3x3 neighbourhood (clipped at the image's edges).
fn box_blur_3x3(values: &[f32], width: usize) -> Vec<f32> {
    let height = values.len() / width;
    let mut out = vec![0.0; values.len()];
    for y in 0..height {
        for x in 0..width {
            let (mut sum, mut count) = (0.0, 0.0);
            for ny in y.saturating_sub(1)..(y + 2).min(height) {
                for nx in x.saturating_sub(1)..(x + 2).min(width) {
                    sum += values[ny * width + nx];
                    count += 1.0;
                }
            }
            out[y * width + x] = sum / count;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_caustic_against_itself_has_no_error_and_double_light_twice_the_energy() {
        let width = 8;
        let off = vec![Vec3::splat(1.0); 64];
        let mut reference = off.clone();
        for i in [18, 19, 26, 27] {
            reference[i] += Vec3::splat(2.0);
        }
        let same = BlurredCausticError::new(&reference, &reference, &off, width, 0.1).expect("a caustic");
        assert_eq!(same.relative_l1, 0.0);
        assert!((same.energy_ratio - 1.0).abs() < 1e-9);
        let doubled: Vec<Vec3> = reference.iter().zip(&off).map(|(r, o)| *o + (*r - *o) * 2.0).collect();
        let twice = BlurredCausticError::new(&doubled, &reference, &off, width, 0.1).expect("a caustic");
        assert!((twice.energy_ratio - 2.0).abs() < 1e-6 && (twice.relative_l1 - 1.0).abs() < 0.05);
        assert!(BlurredCausticError::new(&off, &off, &off, width, 0.1).is_none());
    }
}
