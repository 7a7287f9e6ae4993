//! `game quality`: the paper's figure 11 made quantitative. For one scene and view, each
//! caustic representation at several sizes (grids of 32^3 to 128^3 cells, shells of
//! 162 to 2562 directions, multi-resolution bricks of 64^3 to 512^3 grids at several
//! tolerances or budgets, spherical harmonics of orders 5 to 11 over the light samples
//! and of orders 5 to 15 per shell per light sample, and the directional storage) is baked, rendered
//! and compared with the photon map: bytes per light sample, bake seconds, lookup
//! nanoseconds per hit, frame time, and the relative L1 error of the caustic, in the
//! view and on the receiver under the object (`floor_map.rs`). Writes
//! `quality.md` and a memory-against-error plot `quality.png` (see `chart.rs`).

use anyhow::{Context, Result};
use engine::caustics::{
    BakeSettings, CacheOutcome, ComponentSettings, DepositQuantity, HarmonicsSettings, LayoutSettings,
    LightInterpolation, MultiresolutionSettings, OutsidePolicy, ValueEncoding, WaveletSettings, attach_emitters,
};
use engine::prelude::*;
use glam::Vec3A;
use std::fmt::Write as _;

use crate::chart::{Chart, PALETTE, Series, write_charts};
use crate::cli::QualityArgs;
use crate::floor_map::{FloorMap, FloorScore};
use crate::metrics::CausticRegion;
use crate::strip::{Source, render};
use crate::timing::median_frame_seconds;

/// One representation at one size.
struct Config {
    name: String,
    layout: LayoutSettings,
    quantity: DepositQuantity,
    multiresolution: Option<MultiresolutionSettings>,
    /// Interpolating wavelets (grids only).
    wavelets: Option<WaveletSettings>,
    /// Spherical harmonics of this order over the light samples (grids only).
    harmonics: Option<u32>,
    /// This many principal components across the light samples (grids only).
    components: Option<u32>,
    /// Spherical harmonics of this order per shell per light sample (shells only).
    shell_harmonics: Option<u32>,
    /// 8-bit cells (bricks only; the full tables are timed and measured in f32).
    eight_bit: bool,
}

fn configs() -> Vec<Config> {
    // Directional storage is named after the rest of the name.
    let suffix = |quantity: DepositQuantity, separator: &str| {
        if quantity == DepositQuantity::Directional {
            format!("{separator}directional")
        } else {
            String::new()
        }
    };
    let grid = |resolution: u32, quantity: DepositQuantity| Config {
        name: format!("grid {resolution}^3{}", suffix(quantity, " ")),
        layout: LayoutSettings::Grid { resolution },
        quantity,
        multiresolution: None,
        wavelets: None,
        harmonics: None,
        components: None,
        shell_harmonics: None,
        eight_bit: false,
    };
    let harmonics = |order: u32, resolution: u32, quantity: DepositQuantity| Config {
        name: format!("harmonics {order} grid {resolution}^3{}", suffix(quantity, " ")),
        harmonics: Some(order),
        ..grid(resolution, quantity)
    };
    let components = |count: u32, resolution: u32, quantity: DepositQuantity| Config {
        name: format!("components {count} grid {resolution}^3{}", suffix(quantity, " ")),
        components: Some(count),
        ..grid(resolution, quantity)
    };
    let shells = |count: u32, direction_level: u32, quantity: DepositQuantity| Config {
        name: format!(
            "shells {count} x {}{}",
            10 * 4u32.pow(direction_level) + 2,
            suffix(quantity, " ")
        ),
        layout: LayoutSettings::Shells {
            count,
            direction_level,
            radii: None,
        },
        quantity,
        multiresolution: None,
        wavelets: None,
        harmonics: None,
        components: None,
        shell_harmonics: None,
        eight_bit: false,
    };
    let shell_harmonics = |order: u32, count: u32, direction_level: u32, quantity: DepositQuantity| {
        let fitted = shells(count, direction_level, quantity);
        Config {
            name: fitted.name.replacen("shells", &format!("shell SH {order} of"), 1),
            shell_harmonics: Some(order),
            ..fitted
        }
    };
    let bricks_of = |resolution: u32, what: String, multiresolution, eight_bit, quantity| Config {
        name: format!("bricks {resolution}^3{what}{}", suffix(quantity, ", ")),
        layout: LayoutSettings::Grid { resolution },
        quantity,
        multiresolution: Some(multiresolution),
        wavelets: None,
        harmonics: None,
        components: None,
        shell_harmonics: None,
        eight_bit,
    };
    let bricks = |resolution: u32, eight_bit: bool, tolerance: f32, quantity: DepositQuantity| {
        let what = format!("{}, tolerance {tolerance}", if eight_bit { " 8-bit" } else { "" });
        let multiresolution = MultiresolutionSettings {
            tolerance,
            max_kilobytes_per_sample: None,
        };
        bricks_of(resolution, what, multiresolution, eight_bit, quantity)
    };
    // 8-bit bricks as fine as a memory budget allows (tolerance from 0.0001 up).
    let budgeted = |resolution: u32, kilobytes: f32, quantity: DepositQuantity| {
        let multiresolution = MultiresolutionSettings {
            tolerance: 0.0001,
            max_kilobytes_per_sample: Some(kilobytes),
        };
        bricks_of(
            resolution,
            format!(" 8-bit, {kilobytes} kB budget"),
            multiresolution,
            true,
            quantity,
        )
    };
    // Wavelets as fine as a memory budget allows (tolerance from 0.0001 up).
    let wavelets = |resolution: u32, kilobytes: f32, quantity: DepositQuantity| Config {
        name: format!(
            "wavelets {resolution}^3, {kilobytes} kB budget{}",
            suffix(quantity, ", ")
        ),
        wavelets: Some(WaveletSettings {
            tolerance: 0.0001,
            max_kilobytes_per_sample: Some(kilobytes),
        }),
        ..grid(resolution, quantity)
    };
    let paper = DepositQuantity::FacingCentre;
    let directional = DepositQuantity::Directional;
    vec![
        grid(32, paper),
        grid(64, paper),
        grid(128, paper),
        bricks(64, false, 0.0003, paper),
        bricks(64, false, 0.001, paper),
        bricks(64, false, 0.003, paper),
        bricks(128, false, 0.0003, paper),
        bricks(128, false, 0.001, paper),
        bricks(128, true, 0.0001, paper),
        bricks(128, true, 0.0003, paper),
        bricks(256, false, 0.0003, paper),
        bricks(256, true, 0.0001, paper),
        bricks(256, true, 0.0003, paper),
        bricks(256, true, 0.001, paper),
        budgeted(256, 1500.0, paper),
        // 512^3 bakes hold about 11 GB (one 3.2 GB table per thread, the dense sample
        // and its per-cell data); directional storage would need about twice that.
        budgeted(512, 1500.0, paper),
        wavelets(512, 1500.0, paper),
        wavelets(512, 250.0, paper),
        shells(16, 2, paper),
        shells(32, 3, paper),
        shells(48, 4, paper),
        // The paper's five shell steps (see `PAPER_STEPS`).
        shells(12, 2, paper),
        shells(48, 2, paper),
        shells(48, 3, paper),
        shells(192, 4, paper),
        // Harmonics need geodesic light samples, at least (order + 1)^2 of them.
        harmonics(5, 32, paper),
        harmonics(8, 32, paper),
        harmonics(11, 32, paper),
        harmonics(5, 64, paper),
        // Components need more light samples than their count.
        components(8, 64, paper),
        components(16, 64, paper),
        components(32, 64, paper),
        // The paper's SH per shell per light sample (orders up to sqrt(directions) - 1).
        shell_harmonics(5, 48, 3, paper),
        shell_harmonics(11, 48, 3, paper),
        shell_harmonics(15, 48, 4, paper),
        grid(64, directional),
        shells(32, 3, directional),
        shells(48, 4, directional),
        shell_harmonics(11, 48, 3, directional),
        shell_harmonics(15, 48, 4, directional),
        bricks(128, false, 0.0003, directional),
        bricks(128, true, 0.0003, directional),
        bricks(256, false, 0.0003, directional),
        bricks(256, true, 0.0001, directional),
        bricks(256, true, 0.0003, directional),
        bricks(256, true, 0.001, directional),
        budgeted(256, 1500.0, directional),
        budgeted(512, 1500.0, directional),
        // At equal memory: wavelets and bricks of the same bakes within smaller budgets.
        budgeted(512, 500.0, directional),
        budgeted(512, 250.0, directional),
        wavelets(256, 1500.0, directional),
        wavelets(512, 1500.0, directional),
        wavelets(512, 500.0, directional),
        wavelets(512, 250.0, directional),
        wavelets(512, 100.0, directional),
    ]
}

/// One measured row.
struct Row {
    name: String,
    directional: bool,
    bytes_per_sample: usize,
    samples: usize,
    bake_seconds: Option<f64>,
    lookup_ns: f64,
    frame_ms: f64,
    error: f64,
    energy: f64,
    /// The same on the receiver under the object (see [`FloorMap`]).
    floor: FloorScore,
    /// Its irradiance at the floor map's points.
    floor_values: Vec<f32>,
}

/// The scene tracing `size x size` pixels with the view's lights and `emitters`
/// attached (blend interpolation, fading outside their region), after one frame.
pub fn measured_scene(
    args: &QualityArgs,
    description: &SceneDescription,
    emitters: &[engine::caustics::BakedEmitter],
    size: u32,
) -> Result<Runtime> {
    let mut runtime = Runtime::new(RenderSettings {
        width: size,
        height: size,
        ..RenderSettings::default()
    });
    let spawned = runtime.spawn(description);
    attach_emitters(
        &mut runtime.world,
        &spawned,
        emitters,
        LightInterpolation::Blend,
        OutsidePolicy::Fade { margin: 0.1 },
    );
    crate::overrides::set_light(&mut runtime.world, args.view.light_dir, None)?;
    crate::overrides::set_light_size(&mut runtime.world, args.view.light_angle)?;
    runtime.run_frame();
    Ok(runtime)
}

/// Median frame time (ms) and scanline lookup time (ns per hit) with `emitters`.
fn timings(
    description: &SceneDescription,
    emitters: &[engine::caustics::BakedEmitter],
    args: &QualityArgs,
) -> Result<(f64, f64)> {
    let mut runtime = measured_scene(args, description, emitters, args.view.size)?;
    let frame_ms = median_frame_seconds(&mut runtime, args.runs) * 1e3;
    let scene = runtime.world.resource::<RenderScene>();
    let emitter = scene.caustics.first().context("the emitter was not prepared")?;
    let first = &emitters[0];
    let object = description.objects[first.objects[0]].world.translation;
    let points = crate::lookup_bench::scanline(Vec3A::new(object.x, 0.0, object.z), first.volume.layout().radius());
    let lookup = crate::lookup_bench::time_lookups(emitter, &points, 3);
    Ok((frame_ms, lookup))
}

/// Runs `game quality`.
pub fn quality(args: &QualityArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out_dir).with_context(|| format!("creating {}", args.out_dir.display()))?;
    let description = engine::import::import_gltf(&args.scene)?;
    let sidecar = BakeSettings::for_model(&args.scene)?;
    let reference = render(&args.view, &description, &Source::PhotonMap)?;
    let off = render(&args.view, &description, &Source::Off)?;
    let region = CausticRegion::new(&reference, &off, args.view.threshold);
    anyhow::ensure!(!region.pixels.is_empty(), "no caustic above --threshold in this view");
    let mut rows = Vec::new();
    // Placed under the first baked object, so made with the first row.
    let mut floor_map: Option<FloorMap> = None;
    for config in configs() {
        if !args.only.is_empty() && !args.only.iter().any(|part| config.name.contains(part.as_str())) {
            continue;
        }
        let cells = match &config.layout {
            LayoutSettings::Grid { resolution } => (*resolution as usize).pow(3),
            LayoutSettings::Shells {
                count, direction_level, ..
            } => *count as usize * (10 * 4usize.pow(*direction_level) + 2),
            LayoutSettings::Adaptive { coarse_resolution, .. } => (*coarse_resolution as usize).pow(3),
        };
        let copies = if config.quantity == DepositQuantity::Directional {
            2
        } else {
            1
        };
        let megabytes = (cells * 12 * copies * sidecar.samples_without_symmetry().len()) as f64 / 1e6;
        // Bricks are made one light sample at a time and hold a fraction of the table.
        if megabytes > f64::from(args.max_megabytes) && config.multiresolution.is_none() && config.wavelets.is_none() {
            tracing::info!("{}: skipped, {megabytes:.0} MB is above --max-megabytes", config.name);
            continue;
        }
        tracing::info!("{}", config.name);
        let settings = BakeSettings {
            layout: config.layout,
            quantity: config.quantity,
            multiresolution: config.multiresolution,
            wavelets: config.wavelets,
            harmonics: config.harmonics.map(|order| HarmonicsSettings { order }),
            components: config.components.map(|count| ComponentSettings { count }),
            shell_harmonics: config.shell_harmonics.map(|order| HarmonicsSettings { order }),
            encoding: if config.eight_bit {
                ValueEncoding::U8
            } else {
                ValueEncoding::F16
            },
            ..sidecar.clone()
        };
        // Harmonics and components need enough (geodesic) light samples: the settings'
        // own checks say when the scene's sidecar has too few.
        if let Err(why) = settings.validate() {
            tracing::info!("{}: skipped, {why}", config.name);
            continue;
        }
        let emitters = crate::bake::bake_with_progress(&description, &args.scene, &settings, false)?;
        let first = emitters.first().context("the scene has no glass or metal object")?;
        let directional = config.quantity == DepositQuantity::Directional;
        let samples = first.volume.sample_count();
        let image = render(
            &args.view,
            &description,
            &Source::Baked(&emitters, LightInterpolation::Blend),
        )?;
        let error = region.relative_l1(&image, &reference);
        let energy = region.energy(&image, &off);
        let floor_map = match floor_map.take() {
            Some(map) => floor_map.insert(map),
            None => floor_map.insert(FloorMap::reference(args, &description, &emitters)?),
        };
        let (floor, floor_values) = floor_map.score(args, &description, &emitters)?;
        let (frame_ms, lookup_ns) = timings(&description, &emitters, args)?;
        rows.push(Row {
            name: config.name,
            directional,
            bytes_per_sample: first.volume.memory_bytes() / samples.max(1),
            samples,
            bake_seconds: (first.outcome != CacheOutcome::Hit).then_some(first.seconds),
            lookup_ns,
            frame_ms,
            error,
            energy,
            floor,
            floor_values,
        });
    }
    let mut table = String::new();
    writeln!(
        table,
        "{} at {size}x{size}, light {}; reference: photon map, {} photons, radius {} m; caustic region {} px",
        args.scene.display(),
        args.view.light_dir.map_or_else(
            || "the scene's own".to_owned(),
            |d| format!("toward ({}, {}, {})", d.x, d.y, d.z)
        ),
        args.view.photons,
        args.view.photon_radius,
        region.pixels.len(),
        size = args.view.size
    )?;
    if let Some(map) = &floor_map {
        writeln!(
            table,
            "\nThe floor columns compare the caustic irradiance on the receiver under the object ({STEPS}^2 points \
             over a {side:.2} m square, straight down through glass and metal) with the same photon map: the error \
             over the {} points where it exceeds 5% of the sunlight's irradiance, the energy over the whole \
             square.",
            map.region_len(),
            side = map.side(),
            STEPS = crate::floor_map::STEPS,
        )?;
    }
    writeln!(table)?;
    writeln!(
        table,
        "| representation | kB per light sample in memory (f32; f16 files are half the full tables) | light samples | bake s | \
         lookup ns per hit | frame ms | relative L1 of the caustic | caustic energy / reference | floor: relative L1 | \
         floor: energy / reference |"
    )?;
    writeln!(table, "|---|---|---|---|---|---|---|---|---|---|")?;
    for row in &rows {
        writeln!(
            table,
            "| {} | {:.0} | {} | {} | {:.0} | {:.1} | {:.3} | {:.3} | {:.3} | {:.3} |",
            row.name,
            row.bytes_per_sample as f64 / 1e3,
            row.samples,
            row.bake_seconds.map_or("cached".into(), |s| format!("{s:.1}")),
            row.lookup_ns,
            row.frame_ms,
            row.error,
            row.energy,
            row.floor.error,
            row.floor.energy
        )?;
    }
    paper_steps(&mut table, &rows)?;
    let best_on_floor = rows.iter().min_by(|a, b| a.floor.error.total_cmp(&b.floor.error));
    if let Some(best) = best_on_floor {
        writeln!(
            table,
            "\n`floor.png`: the floor under the object, photon map, {} (the lowest floor error) and their difference.",
            best.name
        )?;
    }
    print!("{table}");
    let table_path = args.out_dir.join("quality.md");
    std::fs::write(&table_path, &table).with_context(|| format!("writing {}", table_path.display()))?;
    let plot_path = args.out_dir.join("quality.png");
    plot(&rows, &plot_path)?;
    println!("wrote {} and {}", table_path.display(), plot_path.display());
    if let (Some(map), Some(best)) = (&floor_map, best_on_floor) {
        let floor_path = args.out_dir.join("floor.png");
        map.write_image(&floor_path, &best.floor_values)?;
        println!("wrote {} (photon map, {}, difference)", floor_path.display(), best.name);
    }
    Ok(())
}

/// The paper's shell data (sec. 6): 5.7, 22.5, 90.1, 360 and 1440 kB per light sample
/// at 3 bytes per cell, which is (about) these shell counts and directions.
const PAPER_STEPS: [(f64, &str); 5] = [
    (5.7, "shells 12 x 162"),
    (22.5, "shells 48 x 162"),
    (90.1, "shells 48 x 642"),
    (360.0, "shells 48 x 2562"),
    (1440.0, "shells 192 x 2562"),
];

/// Appends, for each of the paper's shell steps, the error of the same shells here and
/// the smallest representation (of the paper's quantity) that is at least as good.
fn paper_steps(table: &mut String, rows: &[Row]) -> Result<()> {
    let measured: Vec<_> = PAPER_STEPS
        .iter()
        .filter_map(|&(kb, name)| rows.iter().find(|r| r.name == name && !r.directional).map(|r| (kb, r)))
        .collect();
    if measured.is_empty() {
        return Ok(());
    }
    writeln!(table)?;
    writeln!(
        table,
        "At the quality of the paper's shell steps (its kB are 3 bytes per cell, as our 8-bit tables; the same \
         shells here, and the smallest row of the paper's quantity with an error at most theirs, its kB as kept in \
         memory: f32 for full tables and f32 bricks, 8 bits for 8-bit bricks):"
    )?;
    writeln!(table)?;
    writeln!(
        table,
        "| paper kB per light sample | shells | relative L1 | smallest as good here | its kB per light sample | its \
         relative L1 |"
    )?;
    writeln!(table, "|---|---|---|---|---|---|")?;
    for (kb, step) in measured {
        let best = rows
            .iter()
            .filter(|r| !r.directional && r.error <= step.error)
            .min_by_key(|r| r.bytes_per_sample)
            .unwrap_or(step);
        writeln!(
            table,
            "| {kb} | {} | {:.3} | {} | {:.1} | {:.3} |",
            step.name,
            step.error,
            best.name,
            best.bytes_per_sample as f64 / 1e3,
            best.error
        )?;
    }
    Ok(())
}

/// Whether no other row of `family` has both less memory and less error.
fn on_front(row: &Row, family: &[&Row]) -> bool {
    !family.iter().any(|other| {
        other.bytes_per_sample <= row.bytes_per_sample
            && other.error <= row.error
            && (other.bytes_per_sample < row.bytes_per_sample || other.error < row.error)
    })
}

/// A row's name without its family's words, for a label beside its point.
fn short_name(row: &Row) -> String {
    row.name
        .replace("bricks ", "")
        .replace("wavelets ", "")
        .replace(", directional", "")
        .replace(" directional", "")
        .replace("tolerance ", "tol ")
}

/// Draws error against kB per light sample (log axis) into a PNG: the paper's
/// centre-facing quantity and the directional storage side by side, one colour per
/// layout; only the points no other of their layout beats on both axes are labelled.
fn plot(rows: &[Row], path: &std::path::Path) -> Result<()> {
    let families = [
        ("grid", PALETTE[0]),
        ("shells", PALETTE[2]),
        ("bricks", PALETTE[3]),
        ("harmonics", PALETTE[1]),
        ("components", PALETTE[4]),
        ("shell SH", PALETTE[5]),
        ("wavelets", PALETTE[6]),
    ];
    let chart = |directional: bool| {
        let series = families
            .iter()
            .map(|&(family, colour)| {
                let members: Vec<&Row> = rows
                    .iter()
                    .filter(|r| r.directional == directional && r.name.starts_with(family))
                    .collect();
                Series {
                    name: family.into(),
                    colour,
                    points: members
                        .iter()
                        .map(|r| (r.bytes_per_sample as f64 / 1e3, r.error))
                        .collect(),
                    labels: members
                        .iter()
                        .map(|r| {
                            if on_front(r, &members) {
                                short_name(r)
                            } else {
                                String::new()
                            }
                        })
                        .collect(),
                    joined: false,
                }
            })
            .collect();
        Chart {
            title: format!(
                "relative L1 of the caustic vs the photon map: {}",
                if directional {
                    "directional"
                } else {
                    "centre-facing (paper)"
                }
            ),
            x_label: "kB per light sample in memory (log)".into(),
            log_x: true,
            // Past 1.6 a representation has failed; its value is printed instead.
            y_max: Some(1.6),
            series,
        }
    };
    write_charts(path, &[chart(false), chart(true)], 2)
}
