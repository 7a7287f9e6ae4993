//! `game bench scaling`: how the frame time grows with pixels, triangles, emitters and
//! light samples, with caustics on and off in the same run. The scene is
//! built in code: a noise terrain (the receiver), glass balls floating over it with
//! one shared baked volume, a camera and a sun. Light-sample counts use a glass cube
//! (a ball needs one sample) baked at geodesic levels 0 to 4 on a small grid, because
//! the paper's claim is that the count does not change the frame time while the data
//! fits in memory. Prints Markdown tables (or JSON) and draws a PNG with one chart per
//! axis.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Args;
use engine::caustics::{
    BakeSettings, CausticEmitter, CausticVolume, LayoutSettings, LightSampleSet, SamplePlacement, bake_caustic_volume,
};
use engine::geometry::{Mesh, TerrainSettings, heightfield, shapes, terrain_height};
use engine::prelude::*;
use engine::scene::MeshStore;
use glam::Vec3;

use crate::chart::{Chart, PALETTE, Series, write_charts};
use crate::timing::median_frame_seconds;

/// Options of `bench scaling`.
#[derive(Args, Debug)]
pub struct ScalingArgs {
    /// Timed frames per measurement (the median is reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub runs: u32,
    /// Also write the tables to this Markdown file.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Also draw the charts into this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Also save the base scene (360x360, one ball, caustics on) as this PNG, to look at.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Print the results as JSON on stdout instead of the tables (--markdown still
    /// writes them).
    #[arg(long)]
    pub json: bool,
}

/// The glass of every emitter.
const GLASS: Material = Material::Dielectric {
    ior: 1.5,
    absorption: Vec3::ZERO,
};

/// One scene to time.
struct Setup<'a> {
    width: u32,
    height: u32,
    /// Quads per side of the terrain (2 cells^2 triangles).
    terrain_cells: u32,
    emitters: usize,
    /// The emitter mesh and its baked volume (`None`: no caustics).
    emitter: (&'a Mesh, Option<&'a Arc<CausticVolume>>),
}

/// The runtime of `setup`, before its first frame.
fn build(setup: &Setup) -> Runtime {
    let mut runtime = Runtime::new(RenderSettings {
        width: setup.width,
        height: setup.height,
        ..RenderSettings::default()
    });
    let terrain = TerrainSettings {
        half_size: 8.0,
        cells: setup.terrain_cells,
        amplitude: 0.4,
        ..TerrainSettings::default()
    };
    let add = |runtime: &mut Runtime, mesh: Mesh, material: Material, transform: Transform| {
        let id = runtime.world.resource_mut::<MeshStore>().add(mesh);
        runtime.world.spawn((transform, MeshRef(id), material)).id()
    };
    add(
        &mut runtime,
        heightfield("terrain", &terrain),
        Material::Diffuse {
            albedo: Vec3::splat(0.7),
        },
        Transform::IDENTITY,
    );
    // Up to 16 emitters on a 4 x 4 lattice 2 m apart, 1.2 m above the ground, the
    // ones nearest the centre first.
    let mut lattice: Vec<(f32, f32)> = (0..16)
        .map(|i| ((i % 4) as f32 * 2.0 - 3.0, (i / 4) as f32 * 2.0 - 3.0))
        .collect();
    lattice.sort_by(|a, b| (a.0.hypot(a.1)).total_cmp(&b.0.hypot(b.1)));
    let (mesh, volume) = setup.emitter;
    for &(x, z) in lattice.iter().take(setup.emitters) {
        let at = Vec3::new(x, terrain_height(&terrain, x, z) + 1.2, z);
        let entity = add(&mut runtime, mesh.clone(), GLASS, Transform::from_translation(at));
        if let Some(volume) = volume {
            runtime
                .world
                .entity_mut(entity)
                .insert(CausticEmitter::new(volume.clone()));
        }
    }
    let eye = Vec3::new(0.0, 6.0, 7.5);
    runtime.world.spawn((
        Transform::looking_at(eye, Vec3::new(0.0, 0.0, -0.5), Vec3::Y),
        Camera {
            vertical_fov: 45f32.to_radians(),
        },
        MainCamera,
    ));
    let to_light = Vec3::new(0.3, 0.9, 0.2).normalize();
    runtime.world.spawn((
        Transform::looking_at(to_light, Vec3::ZERO, Vec3::Y),
        DirectionalLight {
            irradiance: 3.0,
            color: Vec3::ONE,
        },
    ));
    runtime
}

/// Median frame seconds of `setup` after two warm-up frames (BVH build, flattening).
fn time(setup: &Setup, runs: u32) -> f64 {
    let mut runtime = build(setup);
    runtime.run_frame();
    runtime.run_frame();
    median_frame_seconds(&mut runtime, runs)
}

/// One measured axis: its points as (x, ms off, ms on).
struct Axis {
    title: &'static str,
    x_label: &'static str,
    rows: Vec<(f64, f64, f64)>,
}

fn bake(
    mesh: &Mesh,
    light_samples: LightSampleSet,
    layout: LayoutSettings,
    photons: u64,
) -> Result<Arc<CausticVolume>> {
    let settings = BakeSettings {
        light_samples: Some(light_samples),
        layout,
        photons_per_sample: photons,
        ..BakeSettings::default()
    };
    bake_caustic_volume(mesh, GLASS, &settings, &|_| {})
        .map(Arc::new)
        .with_context(|| format!("baking {}", mesh.name))
}

/// `game bench scaling`.
pub fn scaling(args: &ScalingArgs) -> Result<()> {
    let threads = rayon::current_num_threads();
    let ball = shapes::icosphere("glass ball", 0.5, 3);
    tracing::info!("baking the ball (1 light sample) ...");
    let ball_volume = bake(&ball, LightSampleSet::Sphere, BakeSettings::default().layout, 200_000)?;
    let base = Setup {
        width: 360,
        height: 360,
        terrain_cells: 100,
        emitters: 1,
        emitter: (&ball, Some(&ball_volume)),
    };
    let pair = |setup: &Setup| {
        let off = time(
            &Setup {
                emitter: (setup.emitter.0, None),
                ..*setup
            },
            args.runs,
        );
        let on = time(setup, args.runs);
        (off * 1e3, on * 1e3)
    };
    if let Some(path) = &args.image {
        let mut runtime = build(&base);
        runtime.run_frame();
        engine::render::film::write_png(path, runtime.framebuffer(), 1.0)?;
        tracing::info!("wrote {}", path.display());
    }
    let mut axes = Vec::new();

    tracing::info!("pixels ...");
    let mut rows = Vec::new();
    for (width, height) in [(360, 360), (640, 480), (960, 540), (1280, 720)] {
        let (off, on) = pair(&Setup { width, height, ..base });
        rows.push((f64::from(width * height), off, on));
    }
    axes.push(Axis {
        title: "frame ms against pixels (20k-triangle terrain, 1 ball)",
        x_label: "pixels",
        rows,
    });

    tracing::info!("triangles ...");
    let mut rows = Vec::new();
    for cells in [22, 71, 224, 707] {
        let (off, on) = pair(&Setup {
            terrain_cells: cells,
            ..base
        });
        let triangles = 2 * cells * cells + ball.triangles.len() as u32;
        rows.push((f64::from(triangles), off, on));
    }
    axes.push(Axis {
        title: "frame ms against triangles (360x360, 1 ball)",
        x_label: "triangles in the scene (log)",
        rows,
    });

    tracing::info!("emitters ...");
    let mut rows = Vec::new();
    for emitters in [1, 2, 4, 8, 16] {
        let (off, on) = pair(&Setup { emitters, ..base });
        rows.push((emitters as f64, off, on));
    }
    axes.push(Axis {
        title: "frame ms against glass balls (360x360)",
        x_label: "emitters (log)",
        rows,
    });

    let cube = shapes::cuboid("glass cube", Vec3::splat(0.4));
    let mut rows = Vec::new();
    for level in 0..=4 {
        let samples = LightSampleSet::Geodesic {
            level,
            placement: SamplePlacement::Vertices,
        };
        tracing::info!("light samples: baking the cube at level {level} ...");
        let volume = bake(&cube, samples, LayoutSettings::Grid { resolution: 16 }, 4_000)?;
        let (off, on) = pair(&Setup {
            emitter: (&cube, Some(&volume)),
            ..base
        });
        rows.push((volume.header().light_samples.len() as f64, off, on));
    }
    axes.push(Axis {
        title: "frame ms against light samples (glass cube, 16^3 grid)",
        x_label: "light samples (log)",
        rows,
    });

    let mut markdown = format!(
        "Frame time (ms), median of {} frames after two warm-up frames, {threads} threads, caustics off and on\n",
        args.runs
    );
    for axis in &axes {
        let _ = writeln!(markdown, "\n{}\n", axis.title);
        let _ = writeln!(
            markdown,
            "| {} | off ms | on ms | caustic overhead |",
            axis.x_label.trim_end_matches(" (log)")
        );
        let _ = writeln!(markdown, "|---|---|---|---|");
        for &(x, off, on) in &axis.rows {
            let _ = writeln!(
                markdown,
                "| {x} | {off:.1} | {on:.1} | {:+.0}% |",
                100.0 * (on / off - 1.0)
            );
        }
    }
    if args.json {
        let axes: Vec<_> = axes
            .iter()
            .map(|axis| {
                serde_json::json!({
                    "title": axis.title,
                    "x": axis.x_label.trim_end_matches(" (log)"),
                    "rows": axis
                        .rows
                        .iter()
                        .map(|&(x, off, on)| serde_json::json!({"x": x, "caustics_off_ms": off, "caustics_on_ms": on}))
                        .collect::<Vec<_>>(),
                })
            })
            .collect();
        crate::commands::print_json(&serde_json::json!({
            "runs": args.runs,
            "threads": threads,
            "axes": axes,
        }))?;
    } else {
        print!("{markdown}");
    }
    if let Some(path) = &args.markdown {
        std::fs::write(path, &markdown).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.plot {
        let charts: Vec<Chart> = axes
            .iter()
            .enumerate()
            .map(|(i, axis)| Chart {
                title: axis.title.into(),
                x_label: axis.x_label.into(),
                log_x: i > 0,
                y_max: None,
                series: [("caustics off", PALETTE[0]), ("caustics on", PALETTE[1])]
                    .into_iter()
                    .enumerate()
                    .map(|(k, (name, colour))| Series {
                        name: name.into(),
                        colour,
                        points: axis
                            .rows
                            .iter()
                            .map(|r| (r.0, if k == 0 { r.1 } else { r.2 }))
                            .collect(),
                        labels: Vec::new(),
                        joined: true,
                    })
                    .collect(),
            })
            .collect();
        write_charts(path, &charts, 2)?;
        tracing::info!("wrote {}", path.display());
    }
    Ok(())
}
