//! `game bench table1`: the paper's Table 1 on this machine. Each paper scene renders
//! at 360x360 (by default) without caustics, with a 64^3 grid, with that grid as 8-bit
//! multi-resolution bricks (tolerance [`BRICK_TOLERANCE`] of each sample's peak), with
//! the shells of its sidecar, and with those shells as spherical harmonics of order
//! [`HARMONICS_ORDER`] (scenes with enough geodesic light samples), through the real
//! schedule; frames per second are medians, timed a frame of each column in turn so
//! that the host's drift falls on all of them, and the bake's seconds per light sample
//! are given when the volumes baked in this run.
//! Prints Markdown, and writes it to `--markdown` when given.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use engine::caustics::{
    BakeSettings, BakedEmitter, CacheOutcome, LightInterpolation, MultiresolutionSettings, OutsidePolicy,
    ValueEncoding, attach_emitters,
};
use engine::prelude::*;
use serde::Serialize;

use crate::cli::Table1Args;
use crate::timing::median_frame_seconds_in_turn;

/// The paper's Table 1 (thirty 400 MHz CPUs): grid fps, shell fps, no-caustics fps and
/// seconds per light sample on one CPU, by scene stem.
const PAPER: [(&str, f32, f32, f32, f32); 6] = [
    ("sphere", 15.2, 17.3, 26.9, 1.7),
    ("cube", 12.1, 12.6, 20.2, 2.4),
    ("prism", 12.7, 13.2, 20.3, 2.0),
    ("ring", 9.3, 9.5, 12.9, 1.3),
    ("building", 1.94, 2.01, 2.29, 4.5),
    ("bunny", 2.16, 2.30, 2.55, 25.0),
];

/// The multi-resolution column's tolerance, a fraction of each light sample's peak.
const BRICK_TOLERANCE: f32 = 0.001;
/// The harmonics column's order (36 coefficient tables).
const HARMONICS_ORDER: u32 = 5;

/// `emitters` with their volumes as harmonics, or `None` when a volume cannot take them
/// (symmetric or too few light samples).
fn as_harmonics(emitters: &[BakedEmitter]) -> Option<Vec<BakedEmitter>> {
    emitters
        .iter()
        .map(|e| {
            let volume = e.volume.to_harmonics(HARMONICS_ORDER).ok()?;
            Some(BakedEmitter {
                volume: std::sync::Arc::new(volume),
                ..e.clone()
            })
        })
        .collect()
}

/// The scene's runtime with `emitters` attached (none: no caustics), warmed up by one
/// frame (which builds the BVHs).
fn warmed_runtime(description: &SceneDescription, emitters: Option<&[BakedEmitter]>, args: &Table1Args) -> Runtime {
    let mut runtime = Runtime::new(RenderSettings {
        width: args.size,
        height: args.size,
        caustics: emitters.is_some(),
        ..RenderSettings::default()
    });
    let spawned = runtime.spawn(description);
    if let Some(emitters) = emitters {
        attach_emitters(
            &mut runtime.world,
            &spawned,
            emitters,
            LightInterpolation::Blend,
            OutsidePolicy::Fade { margin: 0.1 },
        );
    }
    runtime.run_frame();
    runtime
}

/// Seconds per light sample of the bakes done in this run (None when all were cached).
fn seconds_per_sample(emitters: &[BakedEmitter]) -> Option<f64> {
    let baked: Vec<&BakedEmitter> = emitters.iter().filter(|e| e.outcome != CacheOutcome::Hit).collect();
    let samples: usize = baked.iter().map(|e| e.volume.sample_count()).sum();
    (samples > 0).then(|| baked.iter().map(|e| e.seconds).sum::<f64>() / samples as f64)
}

/// One scene's row of `bench table1` (`--json`): frames per second, overheads as
/// fractions, the paper's figures and the bake's seconds per light sample (`None` when
/// loaded from the cache).
#[derive(Serialize)]
struct Table1Row {
    scene: &'static str,
    triangles: usize,
    light_samples: usize,
    fps_no_caustics: f64,
    fps_grid: f64,
    fps_bricks: f64,
    fps_shells: f64,
    fps_harmonics: Option<f64>,
    overhead_grid: f64,
    overhead_bricks: f64,
    overhead_shells: f64,
    overhead_harmonics: Option<f64>,
    bricks_kb_per_sample: f64,
    paper_fps_grid: f32,
    paper_fps_shells: f32,
    paper_fps_no_caustics: f32,
    paper_bake_seconds_per_sample: f32,
    bake_seconds_per_sample_grid: Option<f64>,
    bake_seconds_per_sample_shells: Option<f64>,
}

/// Runs `game bench table1`.
pub fn table1(args: &Table1Args) -> Result<()> {
    let mut rows = Vec::new();
    let mut out = String::new();
    writeln!(
        out,
        "Table 1 at {size}x{size}, {} threads, median of {} frames after a warm-up frame, the columns timed a frame each in turn (paper: thirty 400 MHz CPUs)",
        rayon::current_num_threads(),
        args.runs,
        size = args.size
    )?;
    writeln!(out)?;
    writeln!(
        out,
        "| scene | triangles | light samples | no caustics fps | grid 64^3 fps | bricks fps | shells fps | SH 5 fps | \
         grid overhead | bricks overhead | shells overhead | SH 5 overhead | bricks kB per sample (grid: 3146) | \
         paper grid / shells / none fps | bake s per sample: grid, shells (paper, 1 CPU) |"
    )?;
    writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")?;
    for (stem, paper_grid, paper_shells, paper_none, paper_bake) in PAPER {
        let path = args.assets.join(format!("{stem}.glb"));
        let description =
            engine::import::import_gltf(&path).with_context(|| format!("the paper scene {}", path.display()))?;
        let (shells, grid) = crate::bake::shells_and_grid(&path, 64)?;
        let bake = |settings: &BakeSettings| {
            crate::bake::bake_with_progress(&description, Path::new(&path), settings, args.rebake)
        };
        let bricks = BakeSettings {
            multiresolution: Some(MultiresolutionSettings {
                tolerance: BRICK_TOLERANCE,
                max_kilobytes_per_sample: None,
            }),
            encoding: ValueEncoding::U8,
            ..grid.clone()
        };
        let (grid_volumes, brick_volumes, shell_volumes) = (bake(&grid)?, bake(&bricks)?, bake(&shells)?);
        let harmonics = as_harmonics(&shell_volumes);
        let representations = [
            Some(&grid_volumes),
            Some(&brick_volumes),
            Some(&shell_volumes),
            harmonics.as_ref(),
        ];
        let mut runtimes = vec![warmed_runtime(&description, None, args)];
        for volumes in representations.into_iter().flatten() {
            runtimes.push(warmed_runtime(&description, Some(volumes), args));
        }
        // A frame of each in turn: the overheads are ratios within one round.
        let fps: Vec<f64> = median_frame_seconds_in_turn(&mut runtimes, args.runs)
            .into_iter()
            .map(|seconds| 1.0 / seconds)
            .collect();
        let [none, with_grid, with_bricks, with_shells] = [fps[0], fps[1], fps[2], fps[3]];
        let brick_kb = brick_volumes
            .iter()
            .map(|e| e.volume.memory_bytes() as f64 / e.volume.sample_count().max(1) as f64 / 1e3)
            .fold(0.0, f64::max);
        let harmonics = fps.get(4).map(|&fps| (fps, none / fps - 1.0));
        let (harmonics_fps, harmonics_overhead) = match harmonics {
            Some((fps, overhead)) => (format!("{fps:.1}"), format!("{:+.0}%", 100.0 * overhead)),
            None => ("n/a".to_owned(), "n/a".to_owned()),
        };
        let samples: usize = shell_volumes.iter().map(|e| e.volume.sample_count()).max().unwrap_or(0);
        let bake_time = |e: &[BakedEmitter]| seconds_per_sample(e).map_or("cached".to_owned(), |s| format!("{s:.2}"));
        writeln!(
            out,
            "| {stem} | {} | {samples} | {none:.1} | {with_grid:.1} | {with_bricks:.1} | {with_shells:.1} | \
             {harmonics_fps} | {:+.0}% | {:+.0}% | {:+.0}% | {harmonics_overhead} | {brick_kb:.0} | \
             {paper_grid} / {paper_shells} / {paper_none} | {}, {} ({paper_bake}) |",
            description.instanced_triangle_count(),
            100.0 * (none / with_grid - 1.0),
            100.0 * (none / with_bricks - 1.0),
            100.0 * (none / with_shells - 1.0),
            bake_time(&grid_volumes),
            bake_time(&shell_volumes),
        )?;
        rows.push(Table1Row {
            scene: stem,
            triangles: description.instanced_triangle_count(),
            light_samples: samples,
            fps_no_caustics: none,
            fps_grid: with_grid,
            fps_bricks: with_bricks,
            fps_shells: with_shells,
            fps_harmonics: harmonics.map(|(fps, _)| fps),
            overhead_grid: none / with_grid - 1.0,
            overhead_bricks: none / with_bricks - 1.0,
            overhead_shells: none / with_shells - 1.0,
            overhead_harmonics: harmonics.map(|(_, overhead)| overhead),
            bricks_kb_per_sample: brick_kb,
            paper_fps_grid: paper_grid,
            paper_fps_shells: paper_shells,
            paper_fps_no_caustics: paper_none,
            paper_bake_seconds_per_sample: paper_bake,
            bake_seconds_per_sample_grid: seconds_per_sample(&grid_volumes),
            bake_seconds_per_sample_shells: seconds_per_sample(&shell_volumes),
        });
    }
    if args.json {
        crate::commands::print_json(&serde_json::json!({
            "size": args.size,
            "runs": args.runs,
            "threads": rayon::current_num_threads(),
            "harmonics_order": HARMONICS_ORDER,
            "brick_tolerance": BRICK_TOLERANCE,
            "scenes": rows,
        }))?;
    } else {
        print!("{out}");
    }
    if let Some(markdown) = &args.markdown {
        std::fs::write(markdown, &out).with_context(|| format!("writing {}", markdown.display()))?;
        tracing::info!("wrote {}", markdown.display());
    }
    Ok(())
}
