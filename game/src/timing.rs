//! Timing the benchmarks share: the median of repeated measurements, and the median
//! time of a frame of the real schedule.

use std::time::Instant;

use engine::Runtime;

/// The median (the upper one of an even count); `values` must not be empty.
pub fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Median seconds of `runs` frames of `runtime` (warm it up first: the first frame
/// builds the BVHs).
pub fn median_frame_seconds(runtime: &mut Runtime, runs: u32) -> f64 {
    median(
        (0..runs.max(1))
            .map(|_| {
                let start = Instant::now();
                runtime.run_frame();
                start.elapsed().as_secs_f64()
            })
            .collect(),
    )
}
