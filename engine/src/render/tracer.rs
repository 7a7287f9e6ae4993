//! The pixel loop: tiles of 16x16 pixels traced in parallel with rayon, each pixel a
//! pure function of (pixel, sample) so the image is identical for any thread count.
//! Within a tile, the camera rays of each 4x4 block of pixels (one sample position
//! each) go to the integrator as one packet, which it traces together. With one
//! sample per pixel their first hits can come from the frame's rasterized triangles
//! instead (`visibility.rs`), the same hits the traversal finds.

use arrayvec::ArrayVec;
use bevy_ecs::prelude::*;
use glam::{Vec3, Vec3A};
use rayon::prelude::*;

use super::integrators::{Integrator, IntegratorKind, NormalsIntegrator, WhittedIntegrator};
use super::visibility::{PrimaryVisibility, TriangleRef};
use super::{CausticPhotonMap, MAX_PACKET_RAYS, PreparedCamera, RenderScene, SurfaceHit};
use crate::scene::{CameraRayHits, FrameClock, Framebuffer, RenderSettings};

/// Tile edge in pixels: 256 rays that start together and stay coherent in the BVH.
const TILE: u32 = 16;
/// Edge of the pixel blocks whose camera rays are traced as one packet (16 rays).
const BLOCK: u32 = 4;
const _: () = assert!((BLOCK * BLOCK) as usize <= MAX_PACKET_RAYS);

/// Traces a `width x height` image with `samples_per_axis^2` stratified samples per
/// pixel at fixed positions, the camera rays' first hits found as `camera_hits` says;
/// returns radiance row-major from the top-left. The image is black when the scene
/// has no camera.
pub fn render_image<I: Integrator>(
    integrator: &I,
    scene: &RenderScene,
    (width, height): (u32, u32),
    samples_per_axis: u32,
    camera_hits: CameraRayHits,
) -> Vec<Vec3> {
    let mut pixels = vec![Vec3::ZERO; (width as usize) * (height as usize)];
    let Some(camera) = scene.camera else {
        return pixels;
    };
    let n = samples_per_axis.max(1);
    // One sample per pixel: the camera rays pass through the pixel centres.
    if n == 1 && camera_hits == CameraRayHits::Rasterized {
        VISIBILITY.with(|kept| {
            // A render started from within another on this thread (a rayon worker that
            // took up a second frame's task) gets buffers of its own.
            let mut fresh = PrimaryVisibility::default();
            let mut kept = kept.try_borrow_mut();
            let visibility = kept.as_deref_mut().unwrap_or(&mut fresh);
            visibility.rebuild(scene, &camera, (width, height), TILE);
            trace_tiles(
                integrator,
                scene,
                (&camera, width, height),
                n,
                Some(visibility),
                &mut pixels,
            );
        });
    } else {
        trace_tiles(integrator, scene, (&camera, width, height), n, None, &mut pixels);
    }
    pixels
}

thread_local! {
    /// The rasterizer's buffers, kept on the thread that renders frames.
    static VISIBILITY: std::cell::RefCell<PrimaryVisibility> = std::cell::RefCell::default();
}

/// Traces the tiles of the image into `pixels`, with the camera rays' first hits
/// from `visibility` when it is given.
fn trace_tiles<I: Integrator>(
    integrator: &I,
    scene: &RenderScene,
    (camera, width, height): (&PreparedCamera, u32, u32),
    n: u32,
    visibility: Option<&PrimaryVisibility>,
    pixels: &mut [Vec3],
) {
    let aspect = width as f32 / height as f32;
    let tiles_x = width.div_ceil(TILE);
    let tiles: Vec<(u32, u32)> = (0..tiles_x * height.div_ceil(TILE))
        .map(|i| ((i % tiles_x) * TILE, (i / tiles_x) * TILE))
        .collect();
    let traced: Vec<Vec<Vec3>> = tiles
        .par_iter()
        .map(|&(x0, y0)| {
            let (x1, y1) = ((x0 + TILE).min(width), (y0 + TILE).min(height));
            let tile_width = x1 - x0;
            let mut tile = vec![Vec3::ZERO; (tile_width * (y1 - y0)) as usize];
            let mut pixels = ArrayVec::<(u32, u32), { BLOCK as usize * BLOCK as usize }>::new();
            let mut rays = ArrayVec::<(Vec3A, Vec3A), { BLOCK as usize * BLOCK as usize }>::new();
            let mut radiance = [Vec3::ZERO; (BLOCK * BLOCK) as usize];
            let mut hits = [None; (BLOCK * BLOCK) as usize];
            let mut nearest = Vec::new();
            if let Some(visibility) = visibility {
                visibility.rasterize_tile((x0, y0), (tile_width, y1 - y0), &mut nearest);
            }
            // Each sample position's image-plane coordinate of the tile's columns and
            // of its rows (sample-major): a ray's direction is then one blend of them.
            let plane_coordinates = |count: u32, first: u32, size: u32, coordinate: &dyn Fn(f32) -> f32| {
                (0..n)
                    .flat_map(|s| (first..first + count).map(move |i| (s, i)))
                    .map(|(s, i)| coordinate((i as f32 + (s as f32 + 0.5) / n as f32) / size as f32))
                    .collect::<Vec<f32>>()
            };
            let columns = plane_coordinates(tile_width, x0, width, &|u| camera.image_x(u, aspect));
            let rows = plane_coordinates(y1 - y0, y0, height, &|v| camera.image_y(v));
            for by in (y0..y1).step_by(BLOCK as usize) {
                for bx in (x0..x1).step_by(BLOCK as usize) {
                    pixels.clear();
                    for y in by..(by + BLOCK).min(y1) {
                        for x in bx..(bx + BLOCK).min(x1) {
                            pixels.push((x, y));
                        }
                    }
                    // Each pixel adds its samples in the same order as a lone ray would.
                    for sy in 0..n {
                        for sx in 0..n {
                            rays.clear();
                            let (columns, rows) = (
                                &columns[(sx * tile_width) as usize..],
                                &rows[(sy * (y1 - y0)) as usize..],
                            );
                            rays.extend(pixels.iter().map(|&(x, y)| {
                                let direction =
                                    camera.direction_through(columns[(x - x0) as usize], rows[(y - y0) as usize]);
                                (camera.origin, direction)
                            }));
                            let radiance = &mut radiance[..rays.len()];
                            if nearest.is_empty() {
                                integrator.radiance_packet(scene, &rays, radiance);
                            } else {
                                let candidates = pixels
                                    .iter()
                                    .map(|&(x, y)| nearest[((y - y0) * tile_width + (x - x0)) as usize]);
                                let hits = &mut hits[..rays.len()];
                                camera_ray_hits(scene, &rays, candidates, hits);
                                integrator.radiance_packet_from_hits(scene, &rays, hits, radiance);
                            }
                            for (&(x, y), value) in pixels.iter().zip(radiance.iter()) {
                                tile[((y - y0) * tile_width + (x - x0)) as usize] += *value;
                            }
                        }
                    }
                }
            }
            // One sample's sum is its value (a division by 1 is exact).
            if n > 1 {
                for value in &mut tile {
                    *value /= (n * n) as f32;
                }
            }
            tile
        })
        .collect();
    for (&(x0, y0), tile) in tiles.iter().zip(traced) {
        let tile_width = ((x0 + TILE).min(width) - x0) as usize;
        for (row, values) in tile.chunks_exact(tile_width).enumerate() {
            let start = (y0 as usize + row) * width as usize + x0 as usize;
            pixels[start..start + tile_width].copy_from_slice(values);
        }
    }
}

/// The first hits of a packet of camera rays, given the nearest triangle the
/// rasterizer found at each one's pixel: the ray's hit on it where it hits it, and
/// where it does not, or no triangle covers the pixel, the hit the traversal finds.
fn camera_ray_hits(
    scene: &RenderScene,
    rays: &[(Vec3A, Vec3A)],
    candidates: impl Iterator<Item = Option<TriangleRef>>,
    hits: &mut [Option<SurfaceHit>],
) {
    let mut traced = ArrayVec::<usize, MAX_PACKET_RAYS>::new();
    for ((index, &ray), candidate) in rays.iter().enumerate().zip(candidates) {
        hits[index] = candidate.and_then(|on| scene.hit_on_triangle(ray, on));
        if hits[index].is_none() {
            traced.push(index);
        }
    }
    if traced.is_empty() {
        return;
    }
    let rest: ArrayVec<(Vec3A, Vec3A), MAX_PACKET_RAYS> = traced.iter().map(|&index| rays[index]).collect();
    let mut found = [None; MAX_PACKET_RAYS];
    scene.intersect_packet(&rest, &mut found[..rest.len()]);
    for (&index, hit) in traced.iter().zip(found) {
        hits[index] = hit;
    }
}

/// Angle (radians) between neighbouring camera samples of an image `height` pixels
/// tall with `samples_per_axis^2` samples per pixel, at the image centre; 0 without a
/// camera.
pub fn pixel_spread(scene: &RenderScene, height: u32, samples_per_axis: u32) -> f32 {
    scene.camera.map_or(0.0, |camera| {
        2.0 * camera.tan_half_fov / (height.max(1) * samples_per_axis.max(1)) as f32
    })
}

/// Traces the frame into the [`Framebuffer`] with the integrator the settings select.
pub fn trace_frame(
    scene: Res<RenderScene>,
    settings: Res<RenderSettings>,
    clock: Res<FrameClock>,
    mut framebuffer: ResMut<Framebuffer>,
) {
    let (w, h, n) = (settings.width, settings.height, settings.samples_per_axis);
    let pixel_spread = pixel_spread(&scene, h, n);
    let pixels = match settings.integrator {
        IntegratorKind::Whitted => {
            let integrator = WhittedIntegrator {
                max_depth: settings.max_depth,
                background: settings.background,
                photon_map: None,
                pixel_spread,
                ray_recorder: None,
            };
            render_image(&integrator, &scene, (w, h), n, settings.camera_hits)
        }
        IntegratorKind::PhotonMap(photon_settings) => {
            let map = CausticPhotonMap::build(&scene, &photon_settings);
            let integrator = WhittedIntegrator {
                max_depth: settings.max_depth,
                background: settings.background,
                photon_map: Some(&map),
                pixel_spread,
                ray_recorder: None,
            };
            render_image(&integrator, &scene, (w, h), n, settings.camera_hits)
        }
        IntegratorKind::Normals => render_image(&NormalsIntegrator, &scene, (w, h), n, settings.camera_hits),
    };
    *framebuffer = Framebuffer {
        width: w,
        height: h,
        pixels,
        frame: clock.frame,
    };
}
