//! Timing the benchmarks share: the median of repeated measurements, of repeated
//! runs of some work, and of frames of the real schedule.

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
    median_run_seconds(runs, || runtime.run_frame())
}

/// Median seconds of `runs` calls of `work` (at least one); what it returns is kept
/// from being optimised away.
pub fn median_run_seconds<T>(runs: u32, mut work: impl FnMut() -> T) -> f64 {
    median(
        (0..runs.max(1))
            .map(|_| {
                let start = Instant::now();
                std::hint::black_box(work());
                start.elapsed().as_secs_f64()
            })
            .collect(),
    )
}
