//! `game render`: one image at an animation time, or an image sequence, through the
//! real frame schedule, written in the formats the output names ask for.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use engine::prelude::*;
use engine::render::{BlasCache, RenderScene};
use engine::scene::FrameClock;

use crate::cli::{IntegratorArg, RenderArgs, Switch};
use crate::commands::{bake_emitters, import_scene, runtime_with};
use crate::output::{FramePattern, write_image};
use crate::overrides::{camera_object, set_camera, set_light, set_light_size, use_camera};

/// Samples per axis from `--spp` (rounded to the nearest square, with a warning) or
/// `--samples-per-axis`.
fn samples_per_axis(args: &RenderArgs) -> u32 {
    let Some(spp) = args.spp else {
        return args.samples_per_axis;
    };
    let root = f64::from(spp).sqrt().round().max(1.0) as u32;
    if root * root != spp {
        tracing::warn!(
            "--spp {spp} is not a square: rendering {} samples per pixel ({root} x {root})",
            root * root
        );
    }
    root
}

/// One image of a render: its frame number (0 for a still) and animation time.
struct Shot {
    frame: u32,
    seconds: f64,
}

/// The images `--time` or `--frames` ask for, checked against the length of the
/// scene's animation (which loops): a time past its end needs `--loop`.
fn shots(args: &RenderArgs, description: &SceneDescription) -> Result<Vec<Shot>> {
    let shots: Vec<Shot> = match args.frames {
        Some(range) => {
            anyhow::ensure!(
                args.fps.is_finite() && args.fps > 0.0 && args.fps <= 10_000.0,
                "--fps must be in (0, 10000], got {}",
                args.fps
            );
            (range.first..=range.last)
                .map(|frame| Shot {
                    frame,
                    seconds: f64::from(frame) / args.fps,
                })
                .collect()
        }
        None => {
            let seconds = args.time.unwrap_or(0.0);
            anyhow::ensure!(
                seconds.is_finite() && seconds >= 0.0,
                "--time must be a finite number of seconds >= 0, got {seconds}"
            );
            vec![Shot { frame: 0, seconds }]
        }
    };
    let file = args.scene.display();
    let Some(length) = animation_seconds(description) else {
        if shots.len() > 1 || shots.iter().any(|s| s.seconds > 0.0) {
            tracing::warn!("{file} has no animation: every time shows the same still scene");
        }
        return Ok(shots);
    };
    // A time exactly at the end shows the loop's last pose (which starts it again).
    let length = f64::from(length);
    let Some(past) = shots.iter().find(|s| s.seconds > length * (1.0 + 1e-9)) else {
        return Ok(shots);
    };
    if args.wrap {
        return Ok(shots);
    }
    match args.frames {
        Some(range) => anyhow::bail!(
            "--frames {}..{}: frame {} is at {:.3} s, past the end of {file}'s {length} s animation \
             (at {} fps its last frame is {}); animations loop: add --loop to render past the end",
            range.first,
            range.last,
            past.frame,
            past.seconds,
            args.fps,
            (length * args.fps * (1.0 + 1e-9)).floor()
        ),
        None => anyhow::bail!(
            "--time {}: past the end of {file}'s {length} s animation; animations loop: add --loop to \
             render past the end",
            past.seconds
        ),
    }
}

/// The length in seconds of the scene's animation (the file's first, which every
/// keyframed object follows), or `None` when nothing moves.
pub fn animation_seconds(description: &SceneDescription) -> Option<f32> {
    description
        .objects
        .iter()
        .filter_map(|o| o.animation.as_ref().map(|a| a.duration))
        .reduce(f32::max)
        .filter(|&d| d > 0.0)
}

/// A file a render writes: one name, or one per frame of `--frames`.
enum Target {
    File(PathBuf),
    Frames(FramePattern),
}

impl Target {
    /// `path` as `flag` gives it: in a sequence it must hold a frame-number
    /// placeholder, in a still it must not.
    fn new(flag: &str, path: &Path, sequence: bool) -> Result<Self> {
        let pattern = FramePattern::find(path).map_err(|message| anyhow::anyhow!("{flag} {message}"))?;
        let extension = path
            .extension()
            .map_or_else(String::new, |e| e.to_string_lossy().into_owned());
        match (pattern, sequence) {
            (Some(pattern), true) => Ok(Self::Frames(pattern)),
            (None, false) => Ok(Self::File(path.to_owned())),
            (None, true) => anyhow::bail!(
                "--frames needs a frame-number placeholder in {flag} {}, e.g. frame_{{:04}}.{extension}",
                path.display()
            ),
            (Some(_), false) => anyhow::bail!(
                "{flag} {}: a frame-number placeholder needs --frames (a single image has no frame number)",
                path.display()
            ),
        }
    }

    /// Creates the folder the files go in when it does not exist yet.
    fn create_folder(&self, flag: &str) -> Result<()> {
        let file = self.path(0);
        match file.parent().filter(|p| !p.as_os_str().is_empty()) {
            Some(folder) if !folder.is_dir() => std::fs::create_dir_all(folder)
                .with_context(|| format!("{flag} {}: creating {}", file.display(), folder.display())),
            _ => Ok(()),
        }
    }

    /// The file of frame `frame` (a still's one file whatever the frame).
    fn path(&self, frame: u32) -> PathBuf {
        match self {
            Self::File(path) => path.clone(),
            Self::Frames(pattern) => pattern.path(frame),
        }
    }
}

/// `game render`: one frame of the real schedule at `--time`, or one per frame of
/// `--frames`, each written where `--out` (and `--hdr`) say. Every image comes from a
/// fresh world posed at its time, so a frame of a sequence is bit for bit the image
/// `--time` gives at that frame's time.
pub fn render(args: &RenderArgs) -> Result<()> {
    anyhow::ensure!(
        args.exposure.is_finite() && args.exposure > 0.0,
        "--exposure must be > 0, got {}",
        args.exposure
    );
    anyhow::ensure!(
        args.photon_radius.is_finite() && args.photon_radius > 0.0,
        "--photon-radius must be > 0, got {}",
        args.photon_radius
    );
    let sequence = args.frames.is_some();
    let out = Target::new("--out", &args.out, sequence)?;
    let hdr = args
        .hdr
        .as_deref()
        .map(|hdr| Target::new("--hdr", hdr, sequence))
        .transpose()?;
    let settings = RenderSettings {
        width: args.width,
        height: args.height,
        max_depth: args.max_depth,
        samples_per_axis: samples_per_axis(args),
        integrator: match args.integrator {
            IntegratorArg::Whitted => IntegratorKind::Whitted,
            IntegratorArg::Normals => IntegratorKind::Normals,
            IntegratorArg::Photonmap => IntegratorKind::PhotonMap(engine::render::PhotonMapSettings {
                photons_per_light: args.photons,
                radius: args.photon_radius,
                max_bounces: args.max_depth.max(1),
            }),
        },
        camera_hits: args.camera_hits.into(),
        ..RenderSettings::default()
    };
    // The photon map brings its own caustics: no volumes to bake or look up.
    let caustics = if args.integrator == IntegratorArg::Photonmap {
        Switch::Off
    } else {
        args.caustics
    };
    let description = import_scene(&args.scene)?;
    let camera = camera_object(&description, args.camera)?;
    let shots = shots(args, &description)?;
    let emitters = bake_emitters(&description, &args.scene, caustics)?;
    out.create_folder("--out")?;
    if let Some(hdr) = &hdr {
        hdr.create_folder("--hdr")?;
    }
    // The mesh BVHs depend on the meshes alone: built for the first image, kept.
    let mut mesh_bvhs: Option<BlasCache> = None;
    for (index, shot) in shots.iter().enumerate() {
        let (mut runtime, spawned) = runtime_with(&description, &emitters, settings.clone(), args.interp, args.outside);
        if let Some(built) = mesh_bvhs.take() {
            runtime.world.insert_resource(built);
        }
        use_camera(&mut runtime.world, &spawned, camera)?;
        set_light(&mut runtime.world, args.light_dir, args.light_irradiance)?;
        set_light_size(&mut runtime.world, args.light_angle)?;
        set_camera(
            &mut runtime.world,
            description.objects[camera].world,
            args.camera_pos,
            args.camera_target,
            args.fov,
        )?;
        // The frame's motion stage adds the clock's step: a zero step poses the scene
        // at exactly the shot's time.
        *runtime.world.resource_mut::<FrameClock>() = FrameClock {
            frame: u64::from(shot.frame),
            time_seconds: shot.seconds,
            step_seconds: 0.0,
        };
        let start = Instant::now();
        runtime.run_frame();
        let elapsed = start.elapsed();
        let skipped = runtime.world.resource::<RenderScene>().skipped_instances;
        if skipped > 0 {
            tracing::warn!(
                "{skipped} object(s) with a non-finite or singular transform were not rendered at {} s",
                shot.seconds
            );
        }
        let image = runtime.framebuffer();
        let out = out.path(shot.frame);
        write_image(&out, image, args.exposure)?;
        let hdr = hdr.as_ref().map(|hdr| hdr.path(shot.frame));
        if let Some(hdr) = &hdr {
            write_image(hdr, image, args.exposure)?;
        }
        let what = match sequence {
            true => format!(
                "frame {} ({:.3} s) of {}",
                shot.frame,
                shot.seconds,
                args.scene.display()
            ),
            false if shot.seconds > 0.0 => format!("{} at {} s", args.scene.display(), shot.seconds),
            false => args.scene.display().to_string(),
        };
        println!(
            "rendered {what} at {}x{} in {:.1} ms on {} threads ({}caustics {}) -> {}{}",
            args.width,
            args.height,
            elapsed.as_secs_f64() * 1e3,
            rayon::current_num_threads(),
            if index == 0 {
                "first frame, BVH build included; "
            } else {
                ""
            },
            if args.caustics == Switch::On { "on" } else { "off" },
            out.display(),
            hdr.map(|p| format!(", {}", p.display())).unwrap_or_default()
        );
        mesh_bvhs = runtime.world.remove_resource::<BlasCache>();
    }
    Ok(())
}
