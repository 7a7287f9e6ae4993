//! Timing the benchmarks share: the median of repeated measurements, of repeated
//! runs of some work, and of frames of the real schedule.

use std::time::Instant;

use bevy_ecs::query::With;
use engine::Runtime;
use engine::prelude::{DirectionalLight, Transform};
use glam::Quat;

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

/// Median seconds of `runs` frames of `runtime` with its lights turned by a fifth of a
/// degree about +Y before every frame, as the demo's orbiting sun turns them: each
/// frame selects (and sums) its light samples anew.
pub fn median_frame_seconds_turning_lights(runtime: &mut Runtime, runs: u32) -> f64 {
    let turn = Quat::from_rotation_y(0.2f32.to_radians());
    median_run_seconds(runs, || {
        let mut lights = runtime.world.query_filtered::<&mut Transform, With<DirectionalLight>>();
        for mut transform in lights.iter_mut(&mut runtime.world) {
            transform.rotation = turn * transform.rotation;
        }
        runtime.run_frame();
    })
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
