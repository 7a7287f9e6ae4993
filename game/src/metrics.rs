//! Image error metrics of a test image against a reference: RMSE, relative mean
//! absolute error and PSNR, over all pixels or a region (the caustic region).

use glam::Vec3;

/// Image error metrics over a set of pixels.
pub struct ErrorMetrics {
    /// Root mean square error per channel.
    pub rmse: f64,
    /// Sum of absolute errors over the sum of reference magnitudes.
    pub relative_mae: f64,
    /// 20 log10(reference peak / RMSE), dB.
    pub psnr: f64,
    /// Pixels included.
    pub pixels: usize,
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
