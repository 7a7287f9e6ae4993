//! `game quality`: the paper's figure 11 made quantitative. For one scene and view, each
//! caustic representation at several sizes (grids of 32^3 to 128^3 cells, shells of
//! 162 to 2562 directions, and the directional storage of issue 5) is baked, rendered
//! and compared with the photon map: bytes per light sample, bake seconds, lookup
//! nanoseconds per hit, frame time, and the relative L1 error of the caustic. Writes
//! `quality.md` and a memory-against-error plot `quality.png` (drawn with egui's
//! painter into the software renderer, no window).

use anyhow::{Context, Result};
use egui_software_backend::{BufferMutRef, ColorFieldOrder, EguiSoftwareRender};
use engine::caustics::{
    BakeSettings, CacheOutcome, DepositQuantity, LayoutSettings, LightInterpolation, OutsidePolicy, attach_emitters,
};
use engine::prelude::*;
use glam::Vec3A;
use std::fmt::Write as _;

use crate::cli::QualityArgs;
use crate::strip::{Source, render, write_rgb8};
use crate::timing::median_frame_seconds;

/// One representation at one size.
struct Config {
    name: String,
    layout: LayoutSettings,
    quantity: DepositQuantity,
}

fn configs() -> Vec<Config> {
    let grid = |resolution: u32, quantity: DepositQuantity| Config {
        name: format!(
            "grid {resolution}^3{}",
            if quantity == DepositQuantity::Directional {
                " directional"
            } else {
                ""
            }
        ),
        layout: LayoutSettings::Grid { resolution },
        quantity,
    };
    let shells = |count: u32, direction_level: u32, quantity: DepositQuantity| Config {
        name: format!(
            "shells {count} x {}{}",
            10 * 4u32.pow(direction_level) + 2,
            if quantity == DepositQuantity::Directional {
                " directional"
            } else {
                ""
            }
        ),
        layout: LayoutSettings::Shells {
            count,
            direction_level,
            radii: None,
        },
        quantity,
    };
    let paper = DepositQuantity::FacingCentre;
    let directional = DepositQuantity::Directional;
    vec![
        grid(32, paper),
        grid(64, paper),
        grid(128, paper),
        shells(16, 2, paper),
        shells(32, 3, paper),
        shells(48, 4, paper),
        grid(64, directional),
        shells(32, 3, directional),
        shells(48, 4, directional),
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
}

/// Median frame time (ms) and scanline lookup time (ns per hit) with `emitters`.
fn timings(
    description: &SceneDescription,
    emitters: &[engine::caustics::BakedEmitter],
    args: &QualityArgs,
) -> Result<(f64, f64)> {
    let mut runtime = Runtime::new(RenderSettings {
        width: args.view.size,
        height: args.view.size,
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
    runtime.run_frame();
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
    let caustic = |i: usize| (reference[i] - off[i]).element_sum() / 3.0;
    let region: Vec<usize> = (0..reference.len())
        .filter(|&i| caustic(i) > args.view.threshold)
        .collect();
    anyhow::ensure!(!region.is_empty(), "no caustic above --threshold in this view");
    let caustic_sum: f64 = region.iter().map(|&i| f64::from(caustic(i))).sum();
    let mut rows = Vec::new();
    for config in configs() {
        let cells = match &config.layout {
            LayoutSettings::Grid { resolution } => (*resolution as usize).pow(3),
            LayoutSettings::Shells {
                count, direction_level, ..
            } => *count as usize * (10 * 4usize.pow(*direction_level) + 2),
        };
        let copies = if config.quantity == DepositQuantity::Directional {
            2
        } else {
            1
        };
        let megabytes = (cells * 12 * copies * sidecar.light_samples.len()) as f64 / 1e6;
        if megabytes > f64::from(args.max_megabytes) {
            eprintln!("{}: skipped, {megabytes:.0} MB is above --max-megabytes", config.name);
            continue;
        }
        eprintln!("{}", config.name);
        let settings = BakeSettings {
            layout: config.layout,
            quantity: config.quantity,
            ..sidecar.clone()
        };
        let emitters = crate::bake::bake_with_progress(&description, &args.scene, &settings, false)?;
        let first = emitters.first().context("the scene has no glass or metal object")?;
        let directional = config.quantity == DepositQuantity::Directional;
        let samples = first.volume.sample_count();
        let image = render(
            &args.view,
            &description,
            &Source::Baked(&emitters, LightInterpolation::Blend),
        )?;
        let error = region
            .iter()
            .map(|&i| f64::from((image[i] - reference[i]).abs().element_sum() / 3.0))
            .sum::<f64>()
            / caustic_sum;
        let energy = region
            .iter()
            .map(|&i| f64::from((image[i] - off[i]).element_sum() / 3.0))
            .sum::<f64>()
            / caustic_sum;
        let (frame_ms, lookup_ns) = timings(&description, &emitters, args)?;
        rows.push(Row {
            name: config.name,
            directional,
            bytes_per_sample: first.volume.layout().cell_count() * 12 * if directional { 2 } else { 1 },
            samples,
            bake_seconds: (first.outcome != CacheOutcome::Hit).then_some(first.seconds),
            lookup_ns,
            frame_ms,
            error,
            energy,
        });
    }
    let mut table = String::new();
    writeln!(
        table,
        "{} at {size}x{size}, light {:?}; reference: photon map, {} photons, radius {} m; caustic region {} px",
        args.scene.display(),
        args.view.light_dir,
        args.view.photons,
        args.view.photon_radius,
        region.len(),
        size = args.view.size
    )?;
    writeln!(table)?;
    writeln!(
        table,
        "| representation | kB per light sample (f32 in memory; f16 files are half) | light samples | bake s | \
         lookup ns per hit | frame ms | relative L1 of the caustic | caustic energy / reference |"
    )?;
    writeln!(table, "|---|---|---|---|---|---|---|---|")?;
    for row in &rows {
        writeln!(
            table,
            "| {} | {:.0} | {} | {} | {:.0} | {:.1} | {:.3} | {:.3} |",
            row.name,
            row.bytes_per_sample as f64 / 1e3,
            row.samples,
            row.bake_seconds.map_or("cached".into(), |s| format!("{s:.1}")),
            row.lookup_ns,
            row.frame_ms,
            row.error,
            row.energy
        )?;
    }
    print!("{table}");
    let table_path = args.out_dir.join("quality.md");
    std::fs::write(&table_path, &table).with_context(|| format!("writing {}", table_path.display()))?;
    let plot_path = args.out_dir.join("quality.png");
    plot(&rows, &plot_path)?;
    println!("wrote {} and {}", table_path.display(), plot_path.display());
    Ok(())
}

/// Draws error against kB per light sample (log axis) into a PNG, one colour per family.
fn plot(rows: &[Row], path: &std::path::Path) -> Result<()> {
    const WIDTH: usize = 720;
    const HEIGHT: usize = 440;
    let context = egui::Context::default();
    let mut renderer = EguiSoftwareRender::new(ColorFieldOrder::Rgba);
    let mut pixels = vec![[255u8; 4]; WIDTH * HEIGHT];
    let kb: Vec<f64> = rows.iter().map(|r| r.bytes_per_sample as f64 / 1e3).collect();
    let (lo, hi) = kb.iter().fold((f64::MAX, f64::MIN), |(a, b), &k| (a.min(k), b.max(k)));
    let (lo, hi) = ((lo * 0.7).log10(), (hi * 4.0).log10());
    let top = rows.iter().map(|r| r.error).fold(0.0, f64::max).max(0.1) * 1.1;
    // Two passes: the first also uploads the font texture.
    for _ in 0..2 {
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(WIDTH as f32, HEIGHT as f32),
            )),
            ..Default::default()
        };
        let output = context.run_ui(input, |ui| {
            let painter = ui.painter();
            let plot = egui::Rect::from_min_max(
                egui::pos2(70.0, 30.0),
                egui::pos2(WIDTH as f32 - 20.0, HEIGHT as f32 - 50.0),
            );
            let x = |k: f64| plot.left() + plot.width() * ((k.log10() - lo) / (hi - lo)) as f32;
            let y = |e: f64| plot.bottom() - plot.height() * (e / top) as f32;
            let ink = egui::Color32::from_gray(40);
            let font = egui::FontId::proportional(13.0);
            painter.rect_filled(ui.max_rect(), 0.0, egui::Color32::WHITE);
            painter.line_segment([plot.left_bottom(), plot.right_bottom()], (1.0, ink));
            painter.line_segment([plot.left_bottom(), plot.left_top()], (1.0, ink));
            for decade in [10.0, 100.0, 1000.0, 10000.0, 100000.0] {
                if (lo..=hi).contains(&f64::log10(decade)) {
                    let px = x(decade);
                    painter.line_segment(
                        [egui::pos2(px, plot.bottom()), egui::pos2(px, plot.bottom() + 5.0)],
                        (1.0, ink),
                    );
                    painter.text(
                        egui::pos2(px, plot.bottom() + 8.0),
                        egui::Align2::CENTER_TOP,
                        format!("{decade}"),
                        font.clone(),
                        ink,
                    );
                }
            }
            for step in 0..=5 {
                let e = top * f64::from(step) / 5.0;
                painter.text(
                    egui::pos2(plot.left() - 6.0, y(e)),
                    egui::Align2::RIGHT_CENTER,
                    format!("{e:.2}"),
                    font.clone(),
                    ink,
                );
            }
            painter.text(
                egui::pos2(plot.center().x, HEIGHT as f32 - 8.0),
                egui::Align2::CENTER_BOTTOM,
                "kB per light sample (log)",
                font.clone(),
                ink,
            );
            painter.text(
                egui::pos2(8.0, 12.0),
                egui::Align2::LEFT_CENTER,
                "relative L1 of the caustic vs the photon map",
                font.clone(),
                ink,
            );
            for (row, &k) in rows.iter().zip(&kb) {
                let colour = match (row.directional, row.name.starts_with("grid")) {
                    (true, _) => egui::Color32::from_rgb(200, 60, 40),
                    (false, true) => egui::Color32::from_rgb(40, 90, 200),
                    (false, false) => egui::Color32::from_rgb(30, 150, 70),
                };
                let point = egui::pos2(x(k), y(row.error));
                painter.circle_filled(point, 5.0, colour);
                painter.text(
                    point + egui::vec2(7.0, -7.0),
                    egui::Align2::LEFT_BOTTOM,
                    &row.name,
                    font.clone(),
                    colour,
                );
            }
        });
        let primitives = context.tessellate(output.shapes, output.pixels_per_point);
        pixels.fill([255; 4]);
        renderer.render(
            &mut BufferMutRef::new(&mut pixels, WIDTH, HEIGHT),
            &primitives,
            &output.textures_delta,
            output.pixels_per_point,
        );
    }
    let rgb: Vec<u8> = pixels.iter().flat_map(|p| [p[0], p[1], p[2]]).collect();
    write_rgb8(path, WIDTH as u32, HEIGHT as u32, &rgb)
}
