//! The headless subcommands: render, inspect, bench and make-assets.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use engine::import::ObjectKind;
use engine::prelude::*;
use engine::render::film::{write_hdr, write_png};
use engine::render::integrators::NormalsIntegrator;
use engine::render::{MAX_PACKET_RAYS, RenderScene, SurfaceHit, render_image};
use glam::Vec3A;
use rayon::prelude::*;

use crate::cli::{BenchArgs, CompareArgs, IntegratorArg, InterpolationArg, OutsideArg, RenderArgs, Switch};
use crate::incoherent_rays::{PhotonRays, photon_rays, specular_path_packets};
use crate::metrics::{CausticRegion, ErrorMetrics, metrics};
use crate::overrides::{set_camera, set_light, set_light_size};
use crate::timing::{median_frame_seconds_turning_lights, median_run_seconds, median_seconds_in_turn};

/// Imports `path` into a fresh runtime with `settings` and, when `caustics` is on,
/// gives every glass and metal object its baked volume (baking through the cache first
/// where needed, with progress bars).
fn load_with_caustics(
    path: &Path,
    settings: RenderSettings,
    caustics: Switch,
    interpolation: InterpolationArg,
    outside: OutsideArg,
) -> Result<(Runtime, SceneDescription)> {
    let mut runtime = Runtime::new(settings);
    let description = engine::import::import_gltf(path)?;
    for warning in &description.warnings {
        eprintln!("warning: {}: {warning}", path.display());
    }
    let spawned = runtime.spawn(&description);
    if caustics == Switch::On {
        let bake_settings = engine::caustics::BakeSettings::for_model(path)?;
        let emitters = crate::bake::bake_with_progress(&description, path, &bake_settings, false)?;
        let interpolation = match interpolation {
            InterpolationArg::Nearest => engine::caustics::LightInterpolation::Nearest,
            InterpolationArg::Blend => engine::caustics::LightInterpolation::Blend,
            InterpolationArg::Aligned => engine::caustics::LightInterpolation::Aligned,
        };
        let outside = match outside {
            OutsideArg::Clamp => engine::caustics::OutsidePolicy::Clamp,
            OutsideArg::Fade => engine::caustics::OutsidePolicy::Fade { margin: 0.1 },
        };
        engine::caustics::attach_emitters(&mut runtime.world, &spawned, &emitters, interpolation, outside);
    }
    Ok((runtime, description))
}

/// `game render`: one frame of the real schedule, written to PNG (and HDR).
pub fn render(args: &RenderArgs) -> Result<()> {
    anyhow::ensure!(
        args.exposure.is_finite() && args.exposure > 0.0,
        "--exposure must be > 0, got {}",
        args.exposure
    );
    let settings = RenderSettings {
        width: args.width,
        height: args.height,
        max_depth: args.max_depth,
        samples_per_axis: args.samples_per_axis,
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
    anyhow::ensure!(
        args.photon_radius.is_finite() && args.photon_radius > 0.0,
        "--photon-radius must be > 0, got {}",
        args.photon_radius
    );
    // The photon map brings its own caustics: no volumes to bake or look up.
    let caustics = if args.integrator == IntegratorArg::Photonmap {
        Switch::Off
    } else {
        args.caustics
    };
    let (mut runtime, description) = load_with_caustics(&args.scene, settings, caustics, args.interp, args.outside)?;
    set_light(&mut runtime.world, args.light_dir, args.light_irradiance)?;
    set_light_size(&mut runtime.world, args.light_angle)?;
    set_camera(
        &mut runtime.world,
        &description,
        args.camera_pos,
        args.camera_target,
        args.fov,
    )?;
    let start = Instant::now();
    runtime.run_frame();
    let elapsed = start.elapsed();
    let skipped = runtime.world.resource::<RenderScene>().skipped_instances;
    if skipped > 0 {
        eprintln!("warning: {skipped} object(s) with a non-finite or singular transform were not rendered");
    }
    let image = runtime.framebuffer();
    write_png(&args.out, image, args.exposure)?;
    if let Some(hdr) = &args.hdr {
        write_hdr(hdr, image)?;
    }
    println!(
        "rendered {} at {}x{} in {:.1} ms on {} threads (first frame, BVH build included; caustics {}) -> {}{}",
        args.scene.display(),
        args.width,
        args.height,
        elapsed.as_secs_f64() * 1e3,
        rayon::current_num_threads(),
        if args.caustics == Switch::On { "on" } else { "off" },
        args.out.display(),
        args.hdr
            .as_ref()
            .map(|p| format!(", {}", p.display()))
            .unwrap_or_default()
    );
    Ok(())
}

/// `game inspect`: what the import produced.
pub fn inspect(path: &Path) -> Result<()> {
    let description = engine::import::import_gltf(path)?;
    println!("{}", path.display());
    println!("meshes ({}):", description.meshes.len());
    for (i, mesh) in description.meshes.iter().enumerate() {
        println!(
            "  [{i}] {}: {} triangles, {} vertices",
            mesh.origin,
            mesh.mesh.triangles.len(),
            mesh.mesh.positions.len()
        );
    }
    println!("materials ({}):", description.materials.len());
    for (i, material) in description.materials.iter().enumerate() {
        println!("  [{i}] {}: {}", material.origin, material.mapping);
    }
    println!("entities ({}):", description.objects.len());
    for (i, object) in description.objects.iter().enumerate() {
        let depth = std::iter::successors(object.parent, |&p| description.objects[p].parent).count();
        let indent = "  ".repeat(depth + 1);
        let what = match &object.kind {
            ObjectKind::Group => "group".to_owned(),
            ObjectKind::Mesh { mesh, material } => {
                let m = &description.materials[*material].material;
                format!(
                    "mesh [{mesh}] with material [{material}]{}",
                    if m.is_specular() { ", casts caustics" } else { "" }
                )
            }
            ObjectKind::Camera(c) => format!("camera, vertical fov {:.1} deg", c.vertical_fov.to_degrees()),
            ObjectKind::Light(l) => format!(
                "directional light, {} W/m^2, colour {:.2}, toward {:.3}",
                l.irradiance,
                l.color,
                glam::Vec3::from(object.world.matrix3.z_axis).normalize_or_zero()
            ),
        };
        let motion = object
            .animation
            .as_ref()
            .map(|a| format!(", keyframed ({} s loop)", a.duration))
            .unwrap_or_default();
        println!(
            "{indent}[{i}] {} ({}): {what}, at {:.3}{motion}",
            object.name, object.origin, object.world.translation
        );
    }
    let casters: Vec<&str> = description
        .objects
        .iter()
        .filter(|o| matches!(o.kind, ObjectKind::Mesh { material, .. } if description.materials[material].material.is_specular()))
        .map(|o| o.name.as_str())
        .collect();
    println!("caustic casters ({}): {}", casters.len(), casters.join(", "));
    println!("triangles (instanced): {}", description.instanced_triangle_count());
    println!("warnings ({}):", description.warnings.len());
    for warning in &description.warnings {
        println!("  {warning}");
    }
    Ok(())
}

/// Camera rays of every pixel centre in blocks of 4x4 pixels (the pixel loop's
/// packets), the blocks row-major.
fn primary_ray_blocks(scene: &RenderScene, width: u32, height: u32) -> Result<Vec<Vec<(Vec3A, Vec3A)>>> {
    const BLOCK: u32 = 4;
    let camera = scene.camera.context("the scene has no valid camera")?;
    let aspect = width as f32 / height as f32;
    let ray = |x: u32, y: u32| {
        let u = (x as f32 + 0.5) / width as f32;
        let v = (y as f32 + 0.5) / height as f32;
        (camera.origin, camera.direction(u, v, aspect))
    };
    Ok((0..height.div_ceil(BLOCK))
        .flat_map(|by| (0..width.div_ceil(BLOCK)).map(move |bx| (bx * BLOCK, by * BLOCK)))
        .map(|(x0, y0)| {
            (y0..(y0 + BLOCK).min(height))
                .flat_map(|y| (x0..(x0 + BLOCK).min(width)).map(move |x| (x, y)))
                .map(|(x, y)| ray(x, y))
                .collect()
        })
        .collect())
}

/// Writes `DIR/STEM/{triangles,primary,shadow,paths}.f32`, and with `photons`
/// `photon_triangles.f32` and `photons.f32`: 9 floats per triangle (world space; the
/// photons' mesh in its own frame), 6 per ray (origin, direction).
fn dump_rays(
    dir: &Path,
    scene: &Path,
    description: &SceneDescription,
    (primary, shadow, paths): (&[(Vec3A, Vec3A)], &[(Vec3A, Vec3A)], &[(Vec3A, Vec3A)]),
    photons: Option<&PhotonRays>,
) -> Result<()> {
    let stem = scene
        .file_stem()
        .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    let out = dir.join(stem);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let floats = |values: &mut dyn Iterator<Item = f32>| values.flat_map(f32::to_le_bytes).collect::<Vec<u8>>();
    let triangles = floats(&mut description.objects.iter().flat_map(|object| {
        let mesh = match object.kind {
            ObjectKind::Mesh { mesh, .. } => Some(&description.meshes[mesh].mesh),
            _ => None,
        };
        mesh.into_iter().flat_map(move |mesh| {
            mesh.triangles.iter().flat_map(move |t| {
                t.iter()
                    .flat_map(move |&i| object.world.transform_point3(mesh.positions[i as usize]).to_array())
            })
        })
    }));
    let rays = |rays: &[(Vec3A, Vec3A)]| floats(&mut rays.iter().flat_map(|(o, d)| [o.x, o.y, o.z, d.x, d.y, d.z]));
    let mut files = vec![
        ("triangles.f32", triangles),
        ("primary.f32", rays(primary)),
        ("shadow.f32", rays(shadow)),
        ("paths.f32", rays(paths)),
    ];
    if let Some(photons) = photons {
        let photon_rays: Vec<_> = photons.packets.iter().flatten().copied().collect();
        files.push((
            "photon_triangles.f32",
            floats(&mut photons.triangles.iter().flatten().flat_map(|p| p.to_array())),
        ));
        files.push(("photons.f32", rays(&photon_rays)));
    }
    for (name, bytes) in files {
        let file = out.join(name);
        std::fs::write(&file, bytes).with_context(|| format!("writing {}", file.display()))?;
    }
    Ok(())
}

/// The sum of `count(scratch, item)` over `items`, in parallel chunks of `chunk` items
/// that each make one `scratch` (a hit buffer reused by the chunk's packets): what a
/// timed run of `bench rays` does, so it times the rays and not a result per ray.
fn count_in_parallel<T: Sync, S>(
    items: &[T],
    chunk: usize,
    scratch: impl Fn() -> S + Sync,
    count: impl Fn(&mut S, &T) -> usize + Sync,
) -> usize {
    items
        .par_chunks(chunk)
        .map(|chunk| {
            let mut scratch = scratch();
            chunk.iter().map(|item| count(&mut scratch, item)).sum::<usize>()
        })
        .sum()
}

/// A packet's worth of empty hit slots.
fn no_hits() -> [Option<SurfaceHit>; MAX_PACKET_RAYS] {
    [None; MAX_PACKET_RAYS]
}

/// `rays / seconds` in millions with two decimals, or "n/a" when there were no rays.
fn rate_or_none(rays: usize, seconds: f64) -> String {
    if rays == 0 || seconds <= 0.0 {
        "n/a".into()
    } else {
        format!("{:.2}", rays as f64 / seconds / 1e6)
    }
}

/// `game bench rays`: primary and shadow ray throughput.
pub fn bench_rays(args: &BenchArgs) -> Result<()> {
    println!(
        "rays at {}x{}, median of {} runs, {} threads",
        args.width,
        args.height,
        args.runs,
        rayon::current_num_threads()
    );
    println!(
        "| scene | triangles | primary hit % | primary Mrays/s, 4x4 packets | primary Mrays/s, one by one | shadow rays | shadow Mrays/s, packets of 16 | shadow Mrays/s, one by one | camera stage Mrays/s, traced | camera stage Mrays/s, rasterized | glass and metal path rays | path Mrays/s, as the integrator traces them | path Mrays/s, closest-hit packets | path Mrays/s, one by one | photons shot at | photon rays | photon Mrays/s, the bake's packets of 16 | photon Mrays/s, one by one |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for path in &args.scenes {
        let settings = RenderSettings {
            width: args.width,
            height: args.height,
            ..RenderSettings::default()
        };
        let (mut runtime, description) = load_with_caustics(
            path,
            settings.clone(),
            Switch::Off,
            InterpolationArg::Blend,
            OutsideArg::Fade,
        )?;
        // The first frame builds the mesh BVHs; the second flattens what did not move.
        runtime.run_frame();
        runtime.run_frame();
        let scene = runtime.world.resource::<RenderScene>();
        let blocks = primary_ray_blocks(scene, args.width, args.height)?;
        let rays: Vec<(Vec3A, Vec3A)> = blocks.iter().flatten().copied().collect();
        let to_light = scene
            .lights
            .first()
            .map(|l| l.direction_to_light)
            .context("the scene has no light")?;
        // Timed runs only count hits, so the timing is the rays' and not the
        // allocation of a result per ray (as Embree's side measures it).
        let packet_seconds = median_run_seconds(args.runs, || {
            count_in_parallel(&blocks, 16, no_hits, |hits, block| {
                let hits = &mut hits[..block.len()];
                scene.intersect_packet(block, hits);
                hits.iter().flatten().count()
            })
        });
        // The camera stage as the pixel loop runs it: its tiles and blocks, the first
        // hits traced or rasterized (the same hits, one triangle test per pixel), and
        // a shade that only reads the hit (the normals view), into an image.
        let camera_stage_seconds = [CameraRayHits::Traced, CameraRayHits::Rasterized].map(|camera_hits| {
            median_run_seconds(args.runs, || {
                render_image(&NormalsIntegrator, scene, (args.width, args.height), 1, camera_hits)
            })
        });
        let closest_hits_one_by_one = |rays: &[(Vec3A, Vec3A)]| {
            median_run_seconds(args.runs, || {
                count_in_parallel(
                    rays,
                    256,
                    || (),
                    |_, &(o, d)| usize::from(scene.intersect(o, d, f32::INFINITY).is_some()),
                )
            })
        };
        let single_seconds = closest_hits_one_by_one(&rays);
        let hits: Vec<_> = rays
            .iter()
            .map(|&(o, d)| scene.intersect(o, d, f32::INFINITY))
            .collect();
        let shadow_rays: Vec<(Vec3A, Vec3A)> = hits
            .iter()
            .flatten()
            .map(|hit| {
                let n = if hit.geometric_normal.dot(to_light) >= 0.0 {
                    hit.geometric_normal
                } else {
                    -hit.geometric_normal
                };
                (hit.position + n * scene.ray_epsilon, to_light)
            })
            .collect();
        // In packets of 16 in the rays' order (the hits of one block of pixels, mostly).
        let shadow_packets: Vec<_> = shadow_rays.chunks(MAX_PACKET_RAYS).collect();
        let shadow_packet_seconds = median_run_seconds(args.runs, || {
            count_in_parallel(
                &shadow_packets,
                16,
                || (),
                |_, packet| scene.occluded_packet(packet, f32::INFINITY).count_ones() as usize,
            )
        });
        let shadow_single_seconds = median_run_seconds(args.runs, || {
            count_in_parallel(
                &shadow_rays,
                256,
                || (),
                |_, &(o, d)| usize::from(scene.occluded(o, d, f32::INFINITY)),
            )
        });
        // The integrator's glass and metal paths: in its packets as it traces them
        // (knowing which rays start on convex objects), as plain closest-hit packets
        // (what Embree is asked), and one by one.
        let path_packets = specular_path_packets(scene, &blocks, &settings);
        let path_rays: Vec<_> = path_packets
            .iter()
            .flat_map(|packet| packet.rays.iter().copied())
            .collect();
        let path_packet_seconds = [true, false].map(|convex_shortcuts| {
            median_run_seconds(args.runs, || {
                count_in_parallel(&path_packets, 64, no_hits, |hits, packet| {
                    let hits = &mut hits[..packet.rays.len()];
                    if convex_shortcuts {
                        scene.intersect_packet_from_convex(&packet.rays, &packet.convex, hits);
                    } else {
                        scene.intersect_packet(&packet.rays, hits);
                    }
                    hits.iter().flatten().count()
                })
            })
        });
        let path_single_seconds = closest_hits_one_by_one(&path_rays);
        // A bake's photons, through the mesh's BVH alone as the bake traces them.
        let photons = photon_rays(path, &description, to_light)?;
        let (photon_rays_traced, photon_packet_seconds, photon_single_seconds) = match &photons {
            Some(photons) => {
                let rays: Vec<_> = photons.packets.iter().flatten().copied().collect();
                let packet_seconds = median_run_seconds(args.runs, || {
                    count_in_parallel(
                        &photons.packets,
                        64,
                        || (),
                        |_, packet| photons.bvh.packet_hit_count(packet),
                    )
                });
                let single_seconds = median_run_seconds(args.runs, || {
                    count_in_parallel(
                        &rays,
                        256,
                        || (),
                        |_, &(o, d)| usize::from(photons.bvh.closest_hit_distance(o, d).is_some()),
                    )
                });
                (rays.len(), packet_seconds, single_seconds)
            }
            None => (0, 0.0, 0.0),
        };
        if let Some(dir) = &args.dump {
            dump_rays(
                dir,
                path,
                &description,
                (&rays, &shadow_rays, &path_rays),
                photons.as_ref(),
            )?;
        }
        let hit_count = hits.iter().flatten().count();
        println!(
            "| {} | {} | {:.1} | {:.2} | {:.2} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} |",
            path.display(),
            description.instanced_triangle_count(),
            100.0 * hit_count as f64 / rays.len() as f64,
            rays.len() as f64 / packet_seconds / 1e6,
            rays.len() as f64 / single_seconds / 1e6,
            shadow_rays.len(),
            shadow_rays.len() as f64 / shadow_packet_seconds / 1e6,
            shadow_rays.len() as f64 / shadow_single_seconds / 1e6,
            rays.len() as f64 / camera_stage_seconds[0] / 1e6,
            rays.len() as f64 / camera_stage_seconds[1] / 1e6,
            path_rays.len(),
            rate_or_none(path_rays.len(), path_packet_seconds[0]),
            rate_or_none(path_rays.len(), path_packet_seconds[1]),
            rate_or_none(path_rays.len(), path_single_seconds),
            photons.as_ref().map_or("none", |photons| photons.object.as_str()),
            photon_rays_traced,
            rate_or_none(photon_rays_traced, photon_packet_seconds),
            rate_or_none(photon_rays_traced, photon_single_seconds),
        );
    }
    Ok(())
}

/// `game bench frame`: frame time of the full schedule, with and without caustics in
/// the same run (caustic volumes must bake first if they are not cached).
pub fn bench_frame(args: &BenchArgs) -> Result<()> {
    println!(
        "frame time at {}x{}, median of {} frames after one warm-up frame, {} threads; \
         caustics off and on and the camera rays' two ways timed a frame each in turn",
        args.width,
        args.height,
        args.runs,
        rayon::current_num_threads()
    );
    println!(
        "| scene | triangles | caustics | first frame ms (BVH build) | median frame ms | fps | median frame ms, camera rays traced | traced / rasterized | median frame ms, sun turning | caustic overhead |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for path in &args.scenes {
        let settings = RenderSettings {
            width: args.width,
            height: args.height,
            ..RenderSettings::default()
        };
        let mut runs = Vec::new();
        for caustics in [Switch::Off, Switch::On] {
            let (mut runtime, description) = load_with_caustics(
                path,
                settings.clone(),
                caustics,
                InterpolationArg::Blend,
                OutsideArg::Fade,
            )?;
            let start = Instant::now();
            runtime.run_frame();
            runs.push((runtime, description, start.elapsed().as_secs_f64()));
        }
        // Caustics off and on, and the camera rays' two ways, a frame each in turn, so
        // the host's drift falls on all four alike.
        const CAMERA_HITS: [CameraRayHits; 2] = [CameraRayHits::Rasterized, CameraRayHits::Traced];
        let seconds = median_seconds_in_turn(runs.len() * CAMERA_HITS.len(), args.runs, |i| {
            let runtime = &mut runs[i / CAMERA_HITS.len()].0;
            runtime.settings_mut().camera_hits = CAMERA_HITS[i % CAMERA_HITS.len()];
            runtime.run_frame();
        });
        let frames: Vec<(f64, f64)> = seconds.chunks(CAMERA_HITS.len()).map(|s| (s[0], s[1])).collect();
        let without_caustics = frames[0].0;
        for (((runtime, description, first), (frame, traced)), caustics) in
            runs.iter_mut().zip(frames).zip([Switch::Off, Switch::On])
        {
            runtime.settings_mut().camera_hits = CameraRayHits::default();
            // As the demo's sun orbits: with caustics, each frame selects and sums anew.
            let turning = median_frame_seconds_turning_lights(runtime, args.runs);
            let overhead = match caustics {
                Switch::On => format!("{:+.1}%", 100.0 * (frame / without_caustics - 1.0)),
                Switch::Off => "-".to_owned(),
            };
            println!(
                "| {} | {} | {} | {:.1} | {:.2} | {:.1} | {:.2} | {:.2} | {:.2} | {overhead} |",
                path.display(),
                description.instanced_triangle_count(),
                if caustics == Switch::On { "on" } else { "off" },
                *first * 1e3,
                frame * 1e3,
                1.0 / frame,
                traced * 1e3,
                traced / frame,
                turning * 1e3
            );
        }
    }
    Ok(())
}

/// `game compare`: error of one linear image against a reference.
pub fn compare(args: &CompareArgs) -> Result<()> {
    use engine::render::film::read_pfm;
    let test = read_pfm(&args.test)?;
    let reference = read_pfm(&args.reference)?;
    anyhow::ensure!(
        (test.width, test.height) == (reference.width, reference.height),
        "{} is {}x{} but {} is {}x{}",
        args.test.display(),
        test.width,
        test.height,
        args.reference.display(),
        reference.width,
        reference.height
    );
    let print = |name: &str, m: &ErrorMetrics| {
        println!(
            "{name}: {} pixels, RMSE {:.5}, relative MAE {:.4}, PSNR {:.2} dB",
            m.pixels, m.rmse, m.relative_mae, m.psnr
        );
    };
    print("whole image", &metrics(&test.pixels, &reference.pixels, |_| true));
    if let Some(mask) = &args.mask {
        let base = read_pfm(mask)?;
        anyhow::ensure!(
            base.pixels.len() == reference.pixels.len(),
            "{} has another size than the reference",
            mask.display()
        );
        let caustic = |i: usize| (reference.pixels[i] - base.pixels[i]).element_sum() / 3.0 > args.threshold;
        print("caustic region", &metrics(&test.pixels, &reference.pixels, caustic));
        let region = CausticRegion::new(&reference.pixels, &base.pixels, args.threshold);
        if !region.pixels.is_empty() {
            println!(
                "caustic alone (image minus the caustics-off image), in the caustic region: relative L1 {:.3}, \
                 energy / reference {:.3}",
                region.relative_l1(&test.pixels, &reference.pixels),
                region.energy(&test.pixels, &base.pixels)
            );
        }
    }
    Ok(())
}
