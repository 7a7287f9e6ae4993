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
