//! `game bake`: the caustic volumes of a scene's glass and metal objects, with
//! progress bars (light samples done, photons per second, ETA) and a cost summary.

use std::sync::Mutex;

use anyhow::Result;
use engine::caustics::{BakeSettings, CacheOutcome, LayoutSettings, LightSampleSet, SamplePlacement, bake_scene};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use crate::cli::{BakeArgs, LayoutArg, SymmetryArg};

/// The model's settings with the command line's overrides applied, validated.
fn settings(args: &BakeArgs) -> Result<BakeSettings> {
    let mut settings = BakeSettings::for_model(&args.scene)?;
    if let Some(photons) = args.photons {
        settings.photons_per_sample = photons;
    }
    let current = settings.light_samples;
    let current_level = match current {
        Some(LightSampleSet::Geodesic { level, .. }) => level,
        _ => 2,
    };
    let current_count = match current {
        Some(LightSampleSet::Axial { count, .. }) => count,
        _ => engine::caustics::AXIAL_SAMPLES,
    };
    let current_axis = match current {
        Some(LightSampleSet::Axial { axis, .. }) => axis,
        _ => None,
    };
    settings.light_samples = match (args.symmetry, current) {
        (Some(SymmetryArg::Sphere), _) | (None, Some(LightSampleSet::Sphere)) => Some(LightSampleSet::Sphere),
        (Some(SymmetryArg::Axial), _) | (None, Some(LightSampleSet::Axial { .. })) => Some(LightSampleSet::Axial {
            count: args.axial_count.unwrap_or(current_count),
            axis: current_axis,
        }),
        (Some(SymmetryArg::None), _) => Some(LightSampleSet::Geodesic {
            level: args.level.unwrap_or(current_level),
            placement: SamplePlacement::Vertices,
        }),
        (None, Some(LightSampleSet::Geodesic { placement, .. })) => Some(LightSampleSet::Geodesic {
            level: args.level.unwrap_or(current_level),
            placement,
        }),
        // Chosen per object from its symmetry, unless the command line picks a set.
        (None, None) => match (args.level, args.axial_count) {
            (Some(level), _) => Some(LightSampleSet::Geodesic {
                level,
                placement: SamplePlacement::Vertices,
            }),
            (None, Some(count)) => Some(LightSampleSet::Axial { count, axis: None }),
            (None, None) => None,
        },
    };
    let (count, direction_level) = match &settings.layout {
        LayoutSettings::Shells {
            count, direction_level, ..
        } => (*count, *direction_level),
        LayoutSettings::Grid { .. } | LayoutSettings::Adaptive { .. } => (32, 3),
    };
    let layout = args
        .layout
        .or(match (args.resolution, args.shells.or(args.directions_level)) {
            (Some(_), _) => Some(LayoutArg::Grid),
            (None, Some(_)) => Some(LayoutArg::Shells),
            _ => None,
        });
    match layout {
        Some(LayoutArg::Grid) => {
            settings.layout = LayoutSettings::Grid {
                resolution: args.resolution.unwrap_or(match settings.layout {
                    LayoutSettings::Grid { resolution } => resolution,
                    _ => 64,
                }),
            }
        }
        Some(LayoutArg::Shells) => {
            settings.layout = LayoutSettings::Shells {
                count: args.shells.unwrap_or(count),
                direction_level: args.directions_level.unwrap_or(direction_level),
                radii: None,
            }
        }
        None => {}
    }
    if let Some(factor) = args.radius_factor {
        settings.radius_factor = factor;
    }
    if let Some(bounces) = args.max_bounces {
        settings.max_bounces = bounces;
    }
    settings.validate()?;
    Ok(settings)
}

/// The model's bake settings with the shell layout of its sidecar (or the paper's 32 x
/// 642 shells when it asks for another layout), and the same with a grid of
/// `grid_resolution` cells per axis: the two layouts the comparisons put side by side.
pub fn shells_and_grid(model: &std::path::Path, grid_resolution: u32) -> Result<(BakeSettings, BakeSettings)> {
    let sidecar = BakeSettings::for_model(model)?;
    let shells = match sidecar.layout {
        LayoutSettings::Shells { .. } => sidecar.clone(),
        LayoutSettings::Grid { .. } | LayoutSettings::Adaptive { .. } => BakeSettings {
            layout: BakeSettings::PAPER_SHELLS,
            ..sidecar.clone()
        },
    };
    let grid = BakeSettings {
        layout: LayoutSettings::Grid {
            resolution: grid_resolution,
        },
        ..sidecar
    };
    grid.validate()?;
    Ok((shells, grid))
}

/// Gets or bakes every specular object's volume of `description`, with progress bars
/// (light samples done, photons per second, ETA) unless `-q` hides progress.
pub fn bake_with_progress(
    description: &engine::import::SceneDescription,
    model: &std::path::Path,
    settings: &BakeSettings,
    force: bool,
) -> Result<Vec<engine::caustics::BakedEmitter>> {
    let bars = if crate::logging::show_progress() {
        MultiProgress::new()
    } else {
        MultiProgress::with_draw_target(ProgressDrawTarget::hidden())
    };
    let style = ProgressStyle::with_template(
        "{prefix:>12} [{bar:30}] {pos}/{len} light samples  {msg}  {elapsed_precise} elapsed, ETA {eta_precise}",
    )?
    .progress_chars("=> ");
    let active: Mutex<Vec<ProgressBar>> = Mutex::new(Vec::new());
    Ok(bake_scene(
        description,
        model,
        settings,
        force,
        &|index, total, progress| {
            let Ok(mut active) = active.lock() else {
                return;
            };
            while active.len() <= index {
                let bar = bars.add(ProgressBar::new(progress.samples_total as u64));
                bar.set_style(style.clone());
                bar.set_prefix(format!("object {}/{total}", active.len() + 1));
                active.push(bar);
            }
            let bar = &active[index];
            bar.set_position(progress.samples_done as u64);
            let seconds = bar.elapsed().as_secs_f64().max(1e-9);
            bar.set_message(format!(
                "{:.2} M photons/s",
                progress.photons_done as f64 / seconds / 1e6
            ));
            if progress.samples_done == progress.samples_total {
                bar.finish();
            }
        },
    )?)
}

/// One volume's row of the `game bake` table.
#[derive(Serialize)]
struct BakeRow {
    objects: Vec<String>,
    triangles: usize,
    /// The symmetry found in the mesh (`sphere`, `axial about ...`, `none`).
    symmetry: String,
    light_samples: usize,
    /// "cache hit", "baked" or "re-baked (why)".
    outcome: String,
    seconds: f64,
    /// Baking seconds per light sample (`None` on a cache hit).
    seconds_per_sample: Option<f64>,
    /// Millions of photons per second (`None` on a cache hit).
    mphotons_per_second: Option<f64>,
    kb_per_sample: f64,
    /// Adaptive volumes: the largest decoded form of one light sample, which each
    /// frame holds for the samples it selects (kB).
    decoded_kb_per_sample: Option<f64>,
    file_mb: f64,
}

impl BakeRow {
    fn markdown(&self) -> String {
        let or_dash = |value: Option<f64>, decimals: usize| value.map_or("-".into(), |v| format!("{v:.decimals$}"));
        format!(
            "| {} | {} | {} | {} | {} | {:.2} | {} | {} | {:.1} | {} | {:.2} |",
            self.objects.join(", "),
            self.triangles,
            self.symmetry,
            self.light_samples,
            self.outcome,
            self.seconds,
            or_dash(self.seconds_per_sample, 3),
            or_dash(self.mphotons_per_second, 2),
            self.kb_per_sample,
            or_dash(self.decoded_kb_per_sample, 1),
            self.file_mb
        )
    }
}

/// Runs `game bake`.
pub fn bake(args: &BakeArgs) -> Result<()> {
    let settings = settings(args)?;
    let description = engine::import::import_gltf(&args.scene)?;
    let threads = rayon::current_num_threads();
    if !args.json {
        println!(
            "baking {}: light samples {}, layout {:?}, R = {} r, {} photons per sample, {} bounces, {threads} threads",
            args.scene.display(),
            settings
                .light_samples
                .map_or("chosen per object from its symmetry".to_owned(), |set| format!(
                    "{} ({set:?})",
                    set.len()
                )),
            settings.layout,
            settings.radius_factor,
            settings.photons_per_sample,
            settings.max_bounces,
        );
    }
    let emitters = bake_with_progress(&description, &args.scene, &settings, args.force)?;
    let rows: Vec<BakeRow> = emitters
        .iter()
        .map(|emitter| {
            let volume = &emitter.volume;
            let samples = volume.sample_count();
            let photons = volume.header().photons_per_sample * samples as u64;
            let baked = !matches!(emitter.outcome, CacheOutcome::Hit);
            let file = std::fs::metadata(engine::caustics::BakeCache::for_model(&args.scene).path(&emitter.key))
                .map_or(0, |m| m.len());
            BakeRow {
                objects: emitter
                    .objects
                    .iter()
                    .map(|&o| description.objects[o].name.clone())
                    .collect(),
                triangles: description.meshes[emitter.mesh].mesh.triangles.len(),
                symmetry: engine::caustics::symmetry::detect_symmetry(&description.meshes[emitter.mesh].mesh)
                    .describe(),
                light_samples: samples,
                outcome: match &emitter.outcome {
                    CacheOutcome::Hit => "cache hit".to_owned(),
                    CacheOutcome::Baked => "baked".to_owned(),
                    CacheOutcome::Rebaked { reason } => format!("re-baked ({reason})"),
                },
                seconds: emitter.seconds,
                seconds_per_sample: baked.then(|| emitter.seconds / samples.max(1) as f64),
                mphotons_per_second: baked.then(|| photons as f64 / emitter.seconds.max(1e-9) / 1e6),
                kb_per_sample: volume.bytes_per_sample(settings.encoding) as f64 / 1e3,
                decoded_kb_per_sample: volume.adaptive().map(|grid| {
                    (0..volume.sample_count())
                        .filter_map(|sample| grid.decoded(sample))
                        .map(|decoded| decoded.memory_bytes())
                        .max()
                        .unwrap_or(0) as f64
                        / 1e3
                }),
                file_mb: file as f64 / 1e6,
            }
        })
        .collect();
    if !args.json {
        println!(
            "| object | triangles | symmetry | light samples | outcome | seconds | s per light sample | M photons/s | kB per light sample | largest decoded light sample kB | file MB |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|");
        for row in &rows {
            println!("{}", row.markdown());
        }
    }
    let mut slices = Vec::new();
    if let Some(pattern) = &args.slice {
        for (index, emitter) in emitters.iter().enumerate() {
            let path = pattern.to_string_lossy().replace("{}", &index.to_string());
            write_slice(&emitter.volume, std::path::Path::new(&path))?;
            if !args.json {
                println!("wrote {path}");
            }
            slices.push(path);
        }
    }
    if args.json {
        return crate::commands::print_json(&serde_json::json!({
            "scene": args.scene,
            "threads": threads,
            // Null when each object's symmetry chooses (see `volumes`).
            "light_samples": settings.light_samples.map(|set| set.len()),
            "light_sample_set": settings.light_samples.map(|set| format!("{set:?}")),
            "layout": format!("{:?}", settings.layout),
            "radius_factor": settings.radius_factor,
            "photons_per_sample": settings.photons_per_sample,
            "max_bounces": settings.max_bounces,
            "volumes": rows,
            "slices": slices,
        }));
    }
    if emitters.is_empty() {
        println!("the scene has no glass or metal object: nothing to bake");
    }
    Ok(())
}

/// Writes the caustic of the light sample nearest 30 degrees from overhead (from +X; a
/// light straight down an open ring would show nothing) on the horizontal plane
/// touching the bottom of the object's bounding sphere, as the renderer would see it
/// on a floor there (`C * max(0, N_p . N_fixed)`), normalised to its 99.5th percentile.
fn write_slice(volume: &engine::caustics::CausticVolume, path: &std::path::Path) -> Result<()> {
    use glam::{Vec3, Vec3A};
    let size = 256u32;
    let header = volume.header();
    let centre = volume.centre();
    let radius = volume.layout().radius();
    let plane = centre.y - header.bounding_radius;
    let wanted = Vec3A::new(0.5, 0.866, 0.0);
    let sample = header
        .light_samples
        .directions()
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.dot(wanted).total_cmp(&b.1.dot(wanted)))
        .map_or(0, |(i, _)| i);
    let mut pixels = Vec::with_capacity((size * size) as usize);
    for row in 0..size {
        for column in 0..size {
            let x = centre.x + radius * (2.0 * (column as f32 + 0.5) / size as f32 - 1.0);
            let z = centre.z + radius * (2.0 * (row as f32 + 0.5) / size as f32 - 1.0);
            let p = Vec3A::new(x, plane, z);
            let towards_centre = (centre - p).normalize_or(Vec3A::Y);
            let value = volume.value_at(sample, p).unwrap_or(Vec3::ZERO) * Vec3A::Y.dot(towards_centre).max(0.0);
            pixels.push(value);
        }
    }
    let mut sorted: Vec<f32> = pixels.iter().map(|p| p.max_element()).collect();
    sorted.sort_by(f32::total_cmp);
    let scale = sorted[(sorted.len() as f32 * 0.995) as usize].max(1e-12);
    let image = engine::scene::Framebuffer {
        width: size,
        height: size,
        pixels: pixels.into_iter().map(|p| heat(p.max_element() / scale)).collect(),
        frame: 0,
    };
    engine::render::film::write_png(path, &image, 1.0)?;
    Ok(())
}

/// A black-red-yellow-white ramp for values in [0, 1], in linear RGB.
fn heat(t: f32) -> glam::Vec3 {
    let t = t.clamp(0.0, 1.0);
    glam::Vec3::new(
        (3.0 * t).min(1.0),
        (3.0 * t - 1.0).clamp(0.0, 1.0),
        (3.0 * t - 2.0).clamp(0.0, 1.0),
    )
}
