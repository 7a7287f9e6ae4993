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

/// Median seconds of each of `count` pieces of work, `work(i)` for every `i` in turn
/// for `runs` rounds, so that the host's drift falls on all alike and their ratios
/// hold where their times do not.
pub fn median_seconds_in_turn(count: usize, runs: u32, mut work: impl FnMut(usize)) -> Vec<f64> {
    let mut times = vec![Vec::new(); count];
    for _ in 0..runs.max(1) {
        for (i, times) in times.iter_mut().enumerate() {
            let start = Instant::now();
            work(i);
            times.push(start.elapsed().as_secs_f64());
        }
    }
    times.into_iter().map(median).collect()
}

/// Median seconds per frame of each of `runtimes` (warm them up first), a frame of
/// each in turn (see [`median_seconds_in_turn`]).
pub fn median_frame_seconds_in_turn(runtimes: &mut [Runtime], runs: u32) -> Vec<f64> {
    median_seconds_in_turn(runtimes.len(), runs, |i| runtimes[i].run_frame())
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

#[cfg(test)]
mod tests {
    use engine::prelude::RenderSettings;
    use engine::scene::FrameClock;

    use super::*;

    #[test]
    fn in_turn_runs_each_runtime_once_a_round() {
        let settings = RenderSettings {
            width: 8,
            height: 8,
            ..RenderSettings::default()
        };
        let mut runtimes = vec![Runtime::new(settings.clone()), Runtime::new(settings)];
        let seconds = median_frame_seconds_in_turn(&mut runtimes, 3);
        assert_eq!(seconds.len(), 2);
        assert!(seconds.iter().all(|s| s.is_finite() && *s >= 0.0), "{seconds:?}");
        for runtime in &runtimes {
            assert_eq!(runtime.world.resource::<FrameClock>().frame, 3);
        }
    }
}
