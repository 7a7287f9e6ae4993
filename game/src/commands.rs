//! The headless subcommands `inspect`, `compare`, `bench rays` and `bench frame`, and
//! the scene loading they and `render` share.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use engine::caustics::BakedEmitter;
use engine::import::ObjectKind;
use engine::prelude::*;
use engine::render::film::read_hdr;
use engine::render::integrators::NormalsIntegrator;
use engine::render::{MAX_PACKET_RAYS, RenderScene, SurfaceHit, render_image};
use engine::scene::SpawnedScene;
use glam::Vec3A;
use rayon::prelude::*;
use serde::Serialize;

use crate::cli::{BenchArgs, CompareArgs, InspectArgs, InterpolationArg, OutsideArg, Switch};
use crate::incoherent_rays::{PhotonRays, photon_rays, specular_path_packets};
use crate::metrics::{BlurredCausticError, CausticRegion, ErrorMetrics, metrics};
use crate::timing::{median_frame_seconds_turning_lights, median_run_seconds, median_seconds_in_turn};

/// Imports `path` and prints its warnings.
pub fn import_scene(path: &Path) -> Result<SceneDescription> {
    let description = engine::import::import_gltf(path)?;
    for warning in &description.warnings {
        tracing::warn!("{}: {warning}", path.display());
    }
    Ok(description)
}

/// When `caustics` is on, every glass and metal object's baked volume (baked through
/// the cache first where needed, with progress bars); none when off.
pub fn bake_emitters(description: &SceneDescription, path: &Path, caustics: Switch) -> Result<Vec<BakedEmitter>> {
    match caustics {
        Switch::On => {
            let bake_settings = engine::caustics::BakeSettings::for_model(path)?;
            crate::bake::bake_with_progress(description, path, &bake_settings, false)
        }
        Switch::Off => Ok(Vec::new()),
    }
}

/// A fresh runtime with `settings` holding `description`, its objects given the
/// volumes of `emitters`.
pub fn runtime_with(
    description: &SceneDescription,
    emitters: &[BakedEmitter],
    settings: RenderSettings,
    interpolation: InterpolationArg,
    outside: OutsideArg,
) -> (Runtime, SpawnedScene) {
    let mut runtime = Runtime::new(settings);
    let spawned = runtime.spawn(description);
    let interpolation = match interpolation {
        InterpolationArg::Nearest => engine::caustics::LightInterpolation::Nearest,
        InterpolationArg::Blend => engine::caustics::LightInterpolation::Blend,
        InterpolationArg::Aligned => engine::caustics::LightInterpolation::Aligned,
    };
    let outside = match outside {
        OutsideArg::Clamp => engine::caustics::OutsidePolicy::Clamp,
        OutsideArg::Fade => engine::caustics::OutsidePolicy::Fade { margin: 0.1 },
    };
    engine::caustics::attach_emitters(&mut runtime.world, &spawned, emitters, interpolation, outside);
    (runtime, spawned)
}

/// Imports `path` into a fresh runtime with `settings` and, when `caustics` is on,
/// gives every glass and metal object its baked volume.
fn load_with_caustics(
    path: &Path,
    settings: RenderSettings,
    caustics: Switch,
    interpolation: InterpolationArg,
    outside: OutsideArg,
) -> Result<(Runtime, SceneDescription)> {
    let description = import_scene(path)?;
    let emitters = bake_emitters(&description, path, caustics)?;
    let (runtime, _) = runtime_with(&description, &emitters, settings, interpolation, outside);
    Ok((runtime, description))
}

/// `game inspect`: what the import produced, as text or JSON.
pub fn inspect(args: &InspectArgs) -> Result<()> {
    let path = &args.scene;
    let description = engine::import::import_gltf(path)?;
    let cameras = crate::overrides::cameras(&description);
    let caster_objects: Vec<_> = description
        .objects
        .iter()
        .filter_map(|o| match o.kind {
            ObjectKind::Mesh { mesh, material } if description.materials[material].material.is_specular() => {
                Some((o.name.as_str(), mesh))
            }
            _ => None,
        })
        .collect();
    let casters: Vec<&str> = caster_objects.iter().map(|(name, _)| *name).collect();
    // The symmetry the bake uses when the sidecar gives no light samples.
    let symmetries: Vec<String> = caster_objects
        .iter()
        .map(|(_, mesh)| engine::caustics::symmetry::detect_symmetry(&description.meshes[*mesh].mesh).describe())
        .collect();
    let animation = crate::render::animation_seconds(&description);
    if args.json {
        return print_json(&inspect_json(
            &description,
            &cameras,
            (&casters, &symmetries),
            animation,
        ));
    }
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
            ObjectKind::Camera(c) => format!(
                "camera {}, vertical fov {:.1} deg",
                cameras.iter().position(|&o| o == i).unwrap_or_default(),
                c.vertical_fov.to_degrees()
            ),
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
    println!(
        "cameras ({}, for render --camera): {}",
        cameras.len(),
        cameras
            .iter()
            .enumerate()
            .map(|(n, &o)| format!("{n} = {}", description.objects[o].name))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "animation: {}",
        animation.map_or_else(|| "none".to_owned(), |s| format!("{s} s, looping"))
    );
    let described: Vec<String> = casters
        .iter()
        .zip(&symmetries)
        .map(|(name, symmetry)| format!("{name} (symmetry: {symmetry})"))
        .collect();
    println!("caustic casters ({}): {}", casters.len(), described.join(", "));
    println!("triangles (instanced): {}", description.instanced_triangle_count());
    println!("warnings ({}):", description.warnings.len());
    for warning in &description.warnings {
        println!("  {warning}");
    }
    Ok(())
}

/// `inspect --json`: the same as the text, with every position and index as numbers.
fn inspect_json(
    description: &SceneDescription,
    cameras: &[usize],
    (casters, symmetries): (&[&str], &[String]),
    animation: Option<f32>,
) -> serde_json::Value {
    use serde_json::json;
    let meshes: Vec<_> = description
        .meshes
        .iter()
        .map(|m| {
            json!({
                "origin": m.origin,
                "triangles": m.mesh.triangles.len(),
                "vertices": m.mesh.positions.len(),
            })
        })
        .collect();
    let materials: Vec<_> = description
        .materials
        .iter()
        .map(|m| {
            let kind = match m.material {
                Material::Diffuse { .. } => "diffuse",
                Material::Metal { .. } => "metal",
                Material::Dielectric { .. } => "dielectric",
            };
            json!({
                "origin": m.origin,
                "kind": kind,
                "casts_caustics": m.material.is_specular(),
                "mapping": m.mapping,
            })
        })
        .collect();
    let entities: Vec<_> = description
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let mut entity = json!({
                "name": o.name,
                "origin": o.origin,
                "parent": o.parent,
                "position": o.world.translation.to_array(),
                "animation_seconds": o.animation.as_ref().map(|a| a.duration),
            });
            let kind = match &o.kind {
                ObjectKind::Group => json!({"kind": "group"}),
                ObjectKind::Mesh { mesh, material } => json!({"kind": "mesh", "mesh": mesh, "material": material}),
                ObjectKind::Camera(c) => json!({
                    "kind": "camera",
                    "camera": cameras.iter().position(|&c| c == i),
                    "vertical_fov_degrees": c.vertical_fov.to_degrees(),
                }),
                ObjectKind::Light(l) => json!({
                    "kind": "directional light",
                    "irradiance": l.irradiance,
                    "color": l.color.to_array(),
                    "toward": glam::Vec3::from(o.world.matrix3.z_axis).normalize_or_zero().to_array(),
                }),
            };
            if let (Some(entity), Some(kind)) = (entity.as_object_mut(), kind.as_object()) {
                entity.extend(kind.clone());
            }
            entity
        })
        .collect();
    let cameras: Vec<_> = cameras
        .iter()
        .map(|&o| json!({"entity": o, "name": description.objects[o].name}))
        .collect();
    json!({
        "file": description.source,
        "meshes": meshes,
        "materials": materials,
        "entities": entities,
        "cameras": cameras,
        "animation_seconds": animation,
        "caustic_casters": casters,
        "caustic_caster_symmetry": symmetries,
        "instanced_triangles": description.instanced_triangle_count(),
        "warnings": description.warnings,
    })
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

/// `rays / seconds` in millions, or `None` when there were no rays.
fn rate(rays: usize, seconds: f64) -> Option<f64> {
    (rays > 0 && seconds > 0.0).then(|| rays as f64 / seconds / 1e6)
}

/// A rate with two decimals, or "n/a".
fn rate_text(rate: Option<f64>) -> String {
    rate.map_or_else(|| "n/a".into(), |r| format!("{r:.2}"))
}

/// One scene's row of `bench rays`: rates in millions of rays per second.
#[derive(Serialize)]
struct RaysRow {
    scene: PathBuf,
    triangles: usize,
    primary_hit_percent: f64,
    primary_packets: Option<f64>,
    primary_one_by_one: Option<f64>,
    shadow_rays: usize,
    shadow_packets: Option<f64>,
    shadow_one_by_one: Option<f64>,
    camera_stage_traced: Option<f64>,
    camera_stage_rasterized: Option<f64>,
    path_rays: usize,
    path_as_integrator: Option<f64>,
    path_closest_hit_packets: Option<f64>,
    path_one_by_one: Option<f64>,
    photon_object: Option<String>,
    photon_rays: usize,
    photon_packets: Option<f64>,
    photon_one_by_one: Option<f64>,
}

impl RaysRow {
    fn markdown(&self) -> String {
        let r = |rate: Option<f64>| rate_text(rate);
        format!(
            "| {} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            self.scene.display(),
            self.triangles,
            self.primary_hit_percent,
            r(self.primary_packets),
            r(self.primary_one_by_one),
            self.shadow_rays,
            r(self.shadow_packets),
            r(self.shadow_one_by_one),
            r(self.camera_stage_traced),
            r(self.camera_stage_rasterized),
            self.path_rays,
            r(self.path_as_integrator),
            r(self.path_closest_hit_packets),
            r(self.path_one_by_one),
            self.photon_object.as_deref().unwrap_or("none"),
            self.photon_rays,
            r(self.photon_packets),
            r(self.photon_one_by_one),
        )
    }
}

/// `game bench rays`: primary and shadow ray throughput.
pub fn bench_rays(args: &BenchArgs) -> Result<()> {
    let threads = rayon::current_num_threads();
    if !args.json {
        println!(
            "rays at {}x{}, median of {} runs, {threads} threads",
            args.width, args.height, args.runs,
        );
        println!(
            "| scene | triangles | primary hit % | primary Mrays/s, 4x4 packets | primary Mrays/s, one by one | shadow rays | shadow Mrays/s, packets of 16 | shadow Mrays/s, one by one | camera stage Mrays/s, traced | camera stage Mrays/s, rasterized | glass and metal path rays | path Mrays/s, as the integrator traces them | path Mrays/s, closest-hit packets | path Mrays/s, one by one | photons shot at | photon rays | photon Mrays/s, the bake's packets of 16 | photon Mrays/s, one by one |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    }
    let mut rows = Vec::new();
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
        let row = RaysRow {
            scene: path.clone(),
            triangles: description.instanced_triangle_count(),
            primary_hit_percent: 100.0 * hit_count as f64 / rays.len().max(1) as f64,
            primary_packets: rate(rays.len(), packet_seconds),
            primary_one_by_one: rate(rays.len(), single_seconds),
            shadow_rays: shadow_rays.len(),
            shadow_packets: rate(shadow_rays.len(), shadow_packet_seconds),
            shadow_one_by_one: rate(shadow_rays.len(), shadow_single_seconds),
            camera_stage_traced: rate(rays.len(), camera_stage_seconds[0]),
            camera_stage_rasterized: rate(rays.len(), camera_stage_seconds[1]),
            path_rays: path_rays.len(),
            path_as_integrator: rate(path_rays.len(), path_packet_seconds[0]),
            path_closest_hit_packets: rate(path_rays.len(), path_packet_seconds[1]),
            path_one_by_one: rate(path_rays.len(), path_single_seconds),
            photon_object: photons.as_ref().map(|photons| photons.object.clone()),
            photon_rays: photon_rays_traced,
            photon_packets: rate(photon_rays_traced, photon_packet_seconds),
            photon_one_by_one: rate(photon_rays_traced, photon_single_seconds),
        };
        if !args.json {
            println!("{}", row.markdown());
        }
        rows.push(row);
    }
    if args.json {
        print_json(&serde_json::json!({
            "width": args.width,
            "height": args.height,
            "runs": args.runs,
            "threads": threads,
            "unit": "million rays per second",
            "scenes": rows,
        }))?;
    }
    Ok(())
}

/// One scene's row of `bench frame`, caustics off or on; times in milliseconds.
#[derive(Serialize)]
struct FrameRow {
    scene: PathBuf,
    triangles: usize,
    caustics: bool,
    first_frame_ms: f64,
    median_frame_ms: f64,
    fps: f64,
    median_frame_ms_camera_rays_traced: f64,
    traced_over_rasterized: f64,
    median_frame_ms_sun_turning: f64,
    /// The frame's time over the caustics-off frame's, less one (caustics on only).
    caustic_overhead: Option<f64>,
    /// The same with the sun turning, when each frame selects light samples (and
    /// decodes adaptive ones) anew (caustics on only).
    caustic_overhead_sun_turning: Option<f64>,
}

impl FrameRow {
    fn markdown(&self) -> String {
        format!(
            "| {} | {} | {} | {:.1} | {:.2} | {:.1} | {:.2} | {:.2} | {:.2} | {} | {} |",
            self.scene.display(),
            self.triangles,
            if self.caustics { "on" } else { "off" },
            self.first_frame_ms,
            self.median_frame_ms,
            self.fps,
            self.median_frame_ms_camera_rays_traced,
            self.traced_over_rasterized,
            self.median_frame_ms_sun_turning,
            self.caustic_overhead
                .map_or_else(|| "-".to_owned(), |o| format!("{:+.1}%", 100.0 * o)),
            self.caustic_overhead_sun_turning
                .map_or_else(|| "-".to_owned(), |o| format!("{:+.1}%", 100.0 * o)),
        )
    }
}

/// `game bench frame`: frame time of the full schedule, with and without caustics in
/// the same run (caustic volumes must bake first if they are not cached).
pub fn bench_frame(args: &BenchArgs) -> Result<()> {
    let threads = rayon::current_num_threads();
    if !args.json {
        println!(
            "frame time at {}x{}, median of {} frames after one warm-up frame, {threads} threads; \
             caustics off and on and the camera rays' two ways timed a frame each in turn",
            args.width, args.height, args.runs,
        );
        println!(
            "| scene | triangles | caustics | first frame ms (BVH build) | median frame ms | fps | median frame ms, camera rays traced | traced / rasterized | median frame ms, sun turning | caustic overhead | caustic overhead, sun turning |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|");
    }
    let mut rows = Vec::new();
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
        let mut turning_without_caustics = None;
        for (((runtime, description, first), (frame, traced)), caustics) in
            runs.iter_mut().zip(frames).zip([false, true])
        {
            runtime.settings_mut().camera_hits = CameraRayHits::default();
            // As the demo's sun orbits: with caustics, each frame selects and sums anew.
            let turning = median_frame_seconds_turning_lights(runtime, args.runs);
            let turning_overhead = turning_without_caustics.map(|off: f64| turning / off - 1.0);
            turning_without_caustics.get_or_insert(turning);
            let row = FrameRow {
                scene: path.clone(),
                triangles: description.instanced_triangle_count(),
                caustics,
                first_frame_ms: *first * 1e3,
                median_frame_ms: frame * 1e3,
                fps: 1.0 / frame,
                median_frame_ms_camera_rays_traced: traced * 1e3,
                traced_over_rasterized: traced / frame,
                median_frame_ms_sun_turning: turning * 1e3,
                caustic_overhead: caustics.then(|| frame / without_caustics - 1.0),
                caustic_overhead_sun_turning: turning_overhead,
            };
            if !args.json {
                println!("{}", row.markdown());
            }
            rows.push(row);
        }
    }
    if args.json {
        print_json(&serde_json::json!({
            "width": args.width,
            "height": args.height,
            "runs": args.runs,
            "threads": threads,
            "scenes": rows,
        }))?;
    }
    Ok(())
}

/// `game compare`: error of one linear image against a reference.
pub fn compare(args: &CompareArgs) -> Result<()> {
    let read = |path: &Path, what: &str| read_hdr(path).with_context(|| format!("the {what}"));
    let test = read(&args.test, "test image (TEST)")?;
    let reference = read(&args.reference, "reference image (REFERENCE)")?;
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
    let whole = metrics(&test.pixels, &reference.pixels, |_| true);
    let mut caustic_region = None;
    let mut caustic_alone = None;
    let mut blurred = None;
    if let Some(mask) = &args.mask {
        let base = read(mask, "caustics-off image (--mask)")?;
        anyhow::ensure!(
            (base.width, base.height) == (reference.width, reference.height),
            "--mask {} is {}x{} but the reference is {}x{}",
            mask.display(),
            base.width,
            base.height,
            reference.width,
            reference.height
        );
        let caustic = |i: usize| (reference.pixels[i] - base.pixels[i]).element_sum() / 3.0 > args.threshold;
        caustic_region = Some(metrics(&test.pixels, &reference.pixels, caustic));
        let region = CausticRegion::new(&reference.pixels, &base.pixels, args.threshold);
        if !region.pixels.is_empty() {
            caustic_alone = Some(CausticAlone {
                relative_l1: region.relative_l1(&test.pixels, &reference.pixels),
                energy_ratio: region.energy(&test.pixels, &base.pixels),
            });
        }
        blurred = BlurredCausticError::new(
            &test.pixels,
            &reference.pixels,
            &base.pixels,
            test.width as usize,
            CAUSTIC_FRACTION_OF_DIRECT,
        );
    }
    if args.json {
        return print_json(&serde_json::json!({
            "test": args.test,
            "reference": args.reference,
            "mask": args.mask,
            "threshold": args.threshold,
            "width": test.width,
            "height": test.height,
            "whole_image": whole,
            "caustic_region": caustic_region,
            "caustic_alone": caustic_alone,
            "caustic_blurred": blurred,
        }));
    }
    let print = |name: &str, m: &ErrorMetrics| {
        println!(
            "{name}: {} pixels, RMSE {:.5}, relative MAE {:.4}, PSNR {:.2} dB",
            m.pixels, m.rmse, m.relative_mae, m.psnr
        );
    };
    print("whole image", &whole);
    if let Some(region) = &caustic_region {
        print("caustic region", region);
    }
    if let Some(alone) = &caustic_alone {
        println!(
            "caustic alone (image minus the caustics-off image), in the caustic region: relative L1 {:.3}, \
             energy / reference {:.3}",
            alone.relative_l1, alone.energy_ratio
        );
    }
    if let Some(blurred) = &blurred {
        println!(
            "caustic, 3x3 blur, where either caustic exceeds {:.0}% of the median direct light ({} pixels): \
             relative L1 {:.3}, energy / reference {:.3}",
            100.0 * CAUSTIC_FRACTION_OF_DIRECT,
            blurred.pixels,
            blurred.relative_l1,
            blurred.energy_ratio
        );
    }
    Ok(())
}

/// The caustic level, as a fraction of the median direct light, above which a pixel
/// counts toward the blurred caustic error.
const CAUSTIC_FRACTION_OF_DIRECT: f32 = 0.1;

/// The error of the caustic alone over the caustic region (`compare --mask`).
#[derive(Serialize)]
struct CausticAlone {
    /// Relative L1 of the test's caustic against the reference's.
    relative_l1: f64,
    /// The test's caustic energy over the reference's.
    energy_ratio: f64,
}

/// Prints `value` as pretty JSON on stdout (`--json`).
pub fn print_json(value: &impl Serialize) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}
