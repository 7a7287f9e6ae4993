//! `game bench lookup`: the per-hit caustic lookup alone (paper sec. 5.1 step 2), in
//! nanoseconds per hit, for each layout (the sidecar's shells and a 64^3 grid, each also
//! in 8-bit codes, and the grid as multi-resolution bricks and as wavelets) and
//! interpolation mode, one
//! thread. Three point orders over the floor under the
//! object: scanline (coherent, like pixels), shuffled (every lookup a cache miss), and
//! a 2 cm cluster (the cells stay in L1: the compute bound). Ratios to the bound say
//! how much the memory costs. A last column times what a frame adds when the light
//! moves: selecting the light samples again and summing them
//! ([`engine::caustics`]' per-frame sums), on the frame's threads.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use engine::caustics::{
    BakeSettings, DepositQuantity, LayoutSettings, LightInterpolation, MultiresolutionSettings, OutsidePolicy,
    PreparedEmitter, ValueEncoding, WaveletSettings, attach_emitters,
};
use engine::prelude::*;
use glam::{Vec3, Vec3A};
use serde::Serialize;

use crate::cli::BenchArgs;
use crate::timing::{median, median_frame_seconds, median_frame_seconds_turning_lights};

/// Lookups per measurement.
const POINTS: usize = 1 << 20;
/// The bricks' tolerance (a fraction of each light sample's peak).
const BRICK_TOLERANCE: f32 = 0.003;
/// The wavelets' tolerance (a fraction of the square root of each light sample's
/// peak, on the light's square root): near the bricks' memory on the sphere.
const WAVELET_TOLERANCE: f32 = 0.03;

/// Median ns per lookup of `emitter` over `points` (floor normal +Y).
pub fn time_lookups(emitter: &PreparedEmitter, points: &[Vec3A], runs: u32) -> f64 {
    let times = (0..runs)
        .map(|_| {
            let start = Instant::now();
            let mut sum = Vec3::ZERO;
            for &p in points {
                sum += emitter.irradiance(0, p, Vec3A::Y, Vec3::ONE);
            }
            std::hint::black_box(sum);
            start.elapsed().as_secs_f64() * 1e9 / points.len() as f64
        })
        .collect();
    median(times)
}

/// Median milliseconds `runtime`'s frame gains when its lights turn before every
/// frame, so that each frame selects and sums its light samples anew: the median frame
/// under turning lights less the median under still ones.
fn moving_light_ms(runtime: &mut Runtime, runs: u32) -> f64 {
    let still = median_frame_seconds(runtime, runs);
    (median_frame_seconds_turning_lights(runtime, runs) - still) * 1e3
}

/// Floor points in a square of side `2 half` around `centre`: scanline order.
pub fn scanline(centre: Vec3A, half: f32) -> Vec<Vec3A> {
    let side = (POINTS as f64).sqrt() as usize;
    (0..side * side)
        .map(|k| {
            let (i, j) = (k / side, k % side);
            let u = (j as f32 + 0.5) / side as f32 * 2.0 - 1.0;
            let v = (i as f32 + 0.5) / side as f32 * 2.0 - 1.0;
            Vec3A::new(centre.x + u * half, 0.0, centre.z + v * half)
        })
        .collect()
}

/// The same points in a fixed pseudo-random order.
fn shuffled(mut points: Vec<Vec3A>) -> Vec<Vec3A> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    for i in (1..points.len()).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        points.swap(i, (state % (i as u64 + 1)) as usize);
    }
    points
}

/// One row of `bench lookup`: a layout and mode on a scene.
#[derive(Serialize)]
struct LookupRow {
    scene: PathBuf,
    layout: &'static str,
    mode: &'static str,
    cells_per_sample: usize,
    kb_per_sample: f64,
    scanline_ns: f64,
    shuffled_ns: f64,
    cluster_ns: f64,
    scanline_over_bound: f64,
    shuffled_over_bound: f64,
    moving_light_ms_per_frame: f64,
}

impl LookupRow {
    fn markdown(&self) -> String {
        format!(
            "| {} | {} | {} | {} | {:.0} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} |",
            self.scene.display(),
            self.layout,
            self.mode,
            self.cells_per_sample,
            self.kb_per_sample,
            self.scanline_ns,
            self.shuffled_ns,
            self.cluster_ns,
            self.scanline_over_bound,
            self.shuffled_over_bound,
            self.moving_light_ms_per_frame
        )
    }
}

/// Runs `game bench lookup`.
pub fn bench_lookup(args: &BenchArgs) -> Result<()> {
    let threads = rayon::current_num_threads();
    if !args.json {
        println!(
            "caustic lookup, ns per hit, 1 thread, {POINTS} floor points, median of {} runs; ratio = order / cluster",
            args.runs
        );
        println!(
            "| scene | layout | mode | cells per sample | kB in memory per sample | scanline ns | shuffled ns | cluster ns (bound) | scanline / bound | shuffled / bound | ms per frame when the light moves ({threads} threads) |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|");
    }
    let mut rows = Vec::new();
    for path in &args.scenes {
        let description = engine::import::import_gltf(path)?;
        let (shells, grid) = crate::bake::shells_and_grid(path, 64)?;
        // Each layout as 32-bit floats and, where the quantity allows, as 8-bit codes
        // (kept as codes in memory).
        let eight_bit = |s: &BakeSettings| BakeSettings {
            encoding: ValueEncoding::U8,
            ..s.clone()
        };
        let mut configs = vec![shells.clone(), grid.clone()];
        // The model's own adaptive grid (the default without a sidecar) first.
        let own = BakeSettings::for_model(path)?;
        if matches!(own.layout, LayoutSettings::Adaptive { .. }) {
            configs.insert(0, own);
        }
        if shells.quantity != DepositQuantity::Directional {
            configs.extend([eight_bit(&shells), eight_bit(&grid)]);
            configs.push(BakeSettings {
                multiresolution: Some(MultiresolutionSettings {
                    tolerance: BRICK_TOLERANCE,
                    max_kilobytes_per_sample: None,
                }),
                ..grid.clone()
            });
            configs.push(BakeSettings {
                wavelets: Some(WaveletSettings {
                    tolerance: WAVELET_TOLERANCE,
                    max_kilobytes_per_sample: None,
                }),
                ..grid.clone()
            });
        }
        for settings in configs {
            let emitters = crate::bake::bake_with_progress(&description, path, &settings, false)?;
            let first = emitters.first().context("the scene has no glass or metal object")?;
            let cells = first.volume.layout().cell_count();
            let kb = first.volume.memory_bytes() as f64 / first.volume.sample_count().max(1) as f64 / 1e3;
            let layout = match (first.volume.layout(), settings.encoding) {
                _ if first.volume.adaptive().is_some() => "adaptive",
                _ if first.volume.is_wavelets() => "grid, wavelets",
                _ if first.volume.is_multiresolution() => "grid, bricks",
                (engine::caustics::layout::VolumeLayout::Grid(_), ValueEncoding::U8) => "grid, 8-bit",
                (engine::caustics::layout::VolumeLayout::Grid(_), _) => "grid",
                (engine::caustics::layout::VolumeLayout::Shells(_), ValueEncoding::U8) => "shells, 8-bit",
                (engine::caustics::layout::VolumeLayout::Shells(_), _) => "shells",
            };
            for (mode_name, mode) in [
                ("nearest", LightInterpolation::Nearest),
                ("blend", LightInterpolation::Blend),
                ("aligned", LightInterpolation::Aligned),
            ] {
                let mut runtime = Runtime::new(RenderSettings {
                    width: 4,
                    height: 4,
                    ..RenderSettings::default()
                });
                let spawned = runtime.spawn(&description);
                attach_emitters(
                    &mut runtime.world,
                    &spawned,
                    &emitters[..1],
                    mode,
                    OutsidePolicy::Fade { margin: 0.1 },
                );
                runtime.run_frame();
                let moving = moving_light_ms(&mut runtime, args.runs);
                let scene = runtime.world.resource::<RenderScene>();
                let emitter = scene.caustics.first().context("the emitter was not prepared")?;
                let object = description.objects[first.objects[0]].world.translation;
                let centre = Vec3A::new(object.x, 0.0, object.z);
                let reach = first.volume.layout().radius();
                let coherent = scanline(centre, reach);
                let incoherent = shuffled(coherent.clone());
                let cluster = scanline(centre + Vec3A::new(0.3, 0.0, 0.2), 0.01);
                let (a, b, c) = (
                    time_lookups(emitter, &coherent, args.runs),
                    time_lookups(emitter, &incoherent, args.runs),
                    time_lookups(emitter, &cluster, args.runs),
                );
                let row = LookupRow {
                    scene: path.clone(),
                    layout,
                    mode: mode_name,
                    cells_per_sample: cells,
                    kb_per_sample: kb,
                    scanline_ns: a,
                    shuffled_ns: b,
                    cluster_ns: c,
                    scanline_over_bound: a / c,
                    shuffled_over_bound: b / c,
                    moving_light_ms_per_frame: moving,
                };
                if !args.json {
                    println!("{}", row.markdown());
                }
                rows.push(row);
            }
        }
    }
    if args.json {
        crate::commands::print_json(&serde_json::json!({
            "points": POINTS,
            "runs": args.runs,
            "threads_for_moving_light": threads,
            "rows": rows,
        }))?;
    }
    Ok(())
}
