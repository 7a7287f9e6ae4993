//! Camera-ray first hits by rasterization: every triangle of the frame is projected
//! through the pinhole camera once, binned to the pixel loop's tiles, and each tile
//! keeps, per pixel centre, the nearest triangle covering it. The pixel's ray is then
//! intersected with that one triangle by the same test the BVH leaves run, so the hit
//! is the one the closest-hit traversal would report whenever that triangle is the
//! nearest (the same bits). This replaces the traversal of the camera rays, which the
//! paper traces like every other ray (Wyman, Hansen and Shirley 2004, sec. 5); the
//! secondary rays, shadow rays and caustic lookups are unchanged.
//!
//! Where the rasterizer's answer could be wrong, the ray is traced instead: a pixel
//! no triangle covers (a crack between triangles, or the background) and a pixel
//! whose candidate its ray misses (coverage is tested with a margin of
//! [`COVERAGE_MARGIN`] pixels, so a triangle whose edge passes within it of the pixel
//! centre claims it and the ray test decides). What remains is the choice of the
//! nearest of two triangles whose depths at a pixel are within rounding of each
//! other (surfaces that touch or cross), where either answer is a near-tie of the
//! traversal too.

use glam::{Affine3A, Vec3A};
use rayon::prelude::*;

use super::RenderScene;
use super::camera::PreparedCamera;
use super::scene::TopLevel;
use crate::geometry::Mesh;

/// Pixels a triangle's coverage extends beyond its edges: far more than the rounding
/// of the edge functions (in f64, on coordinates within the image), far less than a
/// pixel.
const COVERAGE_MARGIN: f64 = 1e-3;

/// Camera-space depth (m) triangles are clipped at: geometry nearer the eye than this
/// is not rasterized. The side planes of the view bound the projected coordinates, so
/// this can be tiny.
const NEAR_DEPTH: f64 = 1e-6;

/// How far (as a fraction of the half-width of the view) beyond the image's edges the
/// clip planes lie, so clipping never cuts a polygon where a pixel centre lies.
const GUARD_BAND: f64 = 0.02;

/// A triangle of a top-level entry: `entry` as the top level numbers it (merged groups
/// flagged with [`TopLevel::MERGED`]) and `triangle` in its mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct TriangleRef {
    pub entry: u32,
    pub triangle: u32,
}

/// A projected triangle (or a piece of a clipped one): three edge functions over pixel
/// coordinates, positive inside, each scaled to pixels of distance, and the plane of
/// inverse depth.
#[derive(Clone, Copy, Debug)]
struct ScreenTriangle {
    source: TriangleRef,
    /// `a x + b y + c`: the signed distance (pixels) of `(x, y)` inside edge `i`, with
    /// `(x, y)` counted from the corner `(pixels[0], pixels[1])`: so the terms stay as
    /// small as the triangle, and in single precision their rounding stays far below
    /// [`COVERAGE_MARGIN`].
    edges: [[f32; 3]; 3],
    /// `a x + b y + c`: the inverse camera depth `1 / z` at `(x, y)` (larger is nearer).
    inverse_depth: [f64; 3],
    /// Pixel bounds `[x0, x1) x [y0, y1)` of the centres it may cover.
    pixels: [u32; 4],
}

/// The frame's triangles projected and binned to tiles of `tile` pixels. Its buffers
/// are kept from frame to frame ([`Self::rebuild`]): fresh ones cost a page fault per
/// 4 kB written.
#[derive(Default)]
pub(crate) struct PrimaryVisibility {
    tile: u32,
    tiles_x: u32,
    /// Per tile (row-major), the triangles whose bounds overlap it, as (task, index in
    /// the task's part), in the order they were projected (entry by entry, triangle by
    /// triangle): the nearest-first choice keeps the first of equal depths, so the
    /// answer does not depend on the thread count. Tile `i`'s are
    /// `bin_triangles[bin_starts[i]..bin_starts[i + 1]]`.
    bin_starts: Vec<u32>,
    bin_triangles: Vec<(u32, u32)>,
    /// Each task's triangles.
    parts: Vec<ProjectedPart>,
    /// Work space of [`Self::rebuild`]: each top-level entry's vertices, and the next
    /// free place in each tile's bin.
    vertices: Vec<Vec<ProjectedVertex>>,
    filled: Vec<u32>,
}

/// A camera-space vertex `(x, y, z)`: right, up and forward of the eye.
type CameraPoint = [f64; 3];

/// A vertex as the triangles read it: its camera-space point, the clip planes it is
/// outside of (bits of [`Projection::plane_sides`]), and where it is inside them all,
/// its pixel coordinates and inverse depth.
type ProjectedVertex = (CameraPoint, u8, [f64; 3]);

/// Triangles one parallel task projects.
const TRIANGLES_PER_TASK: usize = 8192;

/// What one task projected: its triangles, and the tile of each of their bins.
#[derive(Default)]
struct ProjectedPart {
    triangles: Vec<ScreenTriangle>,
    /// `(tile, index in triangles)`, in the order the triangles were projected.
    binned: Vec<(u32, u32)>,
}

impl PrimaryVisibility {
    /// Projects every triangle of `scene` through `camera` onto a `width x height`
    /// image cut into tiles of `tile` pixels (the pixel loop's), in parallel, in place
    /// of what the buffers held.
    pub fn rebuild(&mut self, scene: &RenderScene, camera: &PreparedCamera, (width, height): (u32, u32), tile: u32) {
        let tiles_x = width.div_ceil(tile);
        let tile_count = (tiles_x * height.div_ceil(tile)) as usize;
        (self.tile, self.tiles_x) = (tile, tiles_x);
        let entries: &[u32] = scene.tlas.as_ref().map_or(&[], |tlas| &tlas.entries);
        let projection = Projection::new(camera, width, height);
        let meshes: Vec<(u32, &Mesh, Affine3A)> = entries
            .iter()
            .map(|&entry| {
                let (mesh, world_from_mesh) = entry_mesh(scene, entry);
                (entry, mesh, world_from_mesh)
            })
            .collect();
        self.vertices.resize_with(meshes.len(), Vec::new);
        for (vertices, &(_, mesh, world_from_mesh)) in self.vertices.iter_mut().zip(&meshes) {
            vertices.clear();
            vertices.par_extend(mesh.positions.par_iter().map(|&p| {
                let point = projection.camera_point(world_from_mesh.transform_point3a(Vec3A::from(p)));
                let outside = projection.outside_planes(point);
                let projected = if outside == 0 {
                    projection.project(point)
                } else {
                    [0.0; 3]
                };
                (point, outside, projected)
            }));
        }
        let tasks: Vec<(usize, usize)> = meshes
            .iter()
            .enumerate()
            .flat_map(|(mesh_index, (_, mesh, _))| {
                (0..mesh.triangles.len())
                    .step_by(TRIANGLES_PER_TASK)
                    .map(move |first| (mesh_index, first))
            })
            .collect();
        let tiling = Tiling {
            tile,
            tiles_x,
            width,
            height,
        };
        self.parts.resize_with(tasks.len(), ProjectedPart::default);
        let vertices = &self.vertices;
        self.parts
            .par_iter_mut()
            .zip(&tasks)
            .for_each(|(part, &(mesh_index, first))| {
                let (entry, mesh, _) = meshes[mesh_index];
                let vertices = &vertices[mesh_index];
                part.triangles.clear();
                part.binned.clear();
                let last = (first + TRIANGLES_PER_TASK).min(mesh.triangles.len());
                for (index, corners) in mesh.triangles[first..last].iter().enumerate() {
                    let source = TriangleRef {
                        entry,
                        triangle: (first + index) as u32,
                    };
                    let [a, b, c] = corners.map(|v| &vertices[v as usize]);
                    if a.1 & b.1 & c.1 != 0 {
                        // Wholly outside one plane.
                        continue;
                    }
                    if a.1 | b.1 | c.1 == 0 {
                        part.add(source, [a.2, b.2, c.2], &tiling);
                    } else {
                        projection.clip_and_project([a.0, b.0, c.0], |screen| part.add(source, screen, &tiling));
                    }
                }
            });
        // The parts' bins tile by tile, each in task order: a counting sort by tile.
        self.bin_starts.clear();
        self.bin_starts.resize(tile_count + 1, 0);
        for part in &self.parts {
            for &(tile, _) in &part.binned {
                self.bin_starts[tile as usize + 1] += 1;
            }
        }
        for i in 0..tile_count {
            self.bin_starts[i + 1] += self.bin_starts[i];
        }
        self.bin_triangles.clear();
        self.bin_triangles.resize(self.bin_starts[tile_count] as usize, (0, 0));
        self.filled.clear();
        self.filled.extend_from_slice(&self.bin_starts);
        for (task, part) in self.parts.iter().enumerate() {
            for &(tile, index) in &part.binned {
                self.bin_triangles[self.filled[tile as usize] as usize] = (task as u32, index);
                self.filled[tile as usize] += 1;
            }
        }
    }

    /// The nearest triangle covering each pixel centre of the tile whose top-left pixel
    /// is `(x0, y0)`, row-major over its `width x height` pixels, into `nearest`.
    pub fn rasterize_tile(
        &self,
        (x0, y0): (u32, u32),
        (width, height): (u32, u32),
        nearest: &mut Vec<Option<TriangleRef>>,
    ) {
        nearest.clear();
        nearest.resize((width * height) as usize, None);
        let mut depth = vec![f64::NEG_INFINITY; (width * height) as usize];
        let tile = ((y0 / self.tile) * self.tiles_x + x0 / self.tile) as usize;
        let bin = &self.bin_triangles[self.bin_starts[tile] as usize..self.bin_starts[tile + 1] as usize];
        for &(task, index) in bin {
            let triangle = &self.parts[task as usize].triangles[index as usize];
            let [px0, py0, px1, py1] = triangle.pixels;
            let [e0, e1, e2] = triangle.edges;
            for y in py0.max(y0)..py1.min(y0 + height) {
                let cy = (y - py0) as f32 + 0.5;
                for x in px0.max(x0)..px1.min(x0 + width) {
                    let cx = (x - px0) as f32 + 0.5;
                    // All three tests, without branches (NaN fails them).
                    let inside = |[a, b, c]: [f32; 3]| a * cx + b * cy + c >= -(COVERAGE_MARGIN as f32);
                    if !(inside(e0) & inside(e1) & inside(e2)) {
                        continue;
                    }
                    let [a, b, c] = triangle.inverse_depth;
                    let inverse_depth = a * (f64::from(x) + 0.5) + b * (f64::from(y) + 0.5) + c;
                    let slot = ((y - y0) * width + (x - x0)) as usize;
                    if inverse_depth > depth[slot] {
                        depth[slot] = inverse_depth;
                        nearest[slot] = Some(triangle.source);
                    }
                }
            }
        }
    }
}

/// The image's size and its tiles.
#[derive(Clone, Copy)]
struct Tiling {
    tile: u32,
    tiles_x: u32,
    width: u32,
    height: u32,
}

impl ProjectedPart {
    /// Adds the projected triangle `screen` (pixel coordinates and inverse depths).
    fn add(&mut self, source: TriangleRef, screen: [[f64; 3]; 3], tiling: &Tiling) {
        let Tiling {
            tile,
            tiles_x,
            width,
            height,
        } = *tiling;
        let [p0, p1, p2] = screen;
        // Centres (i + 0.5, j + 0.5) within the bounds; most triangles of a fine mesh
        // hold none and stop here.
        let (min_x, max_x) = (p0[0].min(p1[0]).min(p2[0]), p0[0].max(p1[0]).max(p2[0]));
        let (min_y, max_y) = (p0[1].min(p1[1]).min(p2[1]), p0[1].max(p1[1]).max(p2[1]));
        let low = |v: f64| first_at_or_above(v - 0.5 - COVERAGE_MARGIN);
        let high = |v: f64, limit: u32| (first_at_or_above((v - 0.5 + COVERAGE_MARGIN).next_up())).min(limit);
        let pixels = [low(min_x), low(min_y), high(max_x, width), high(max_y, height)];
        if pixels[0] >= pixels[2] || pixels[1] >= pixels[3] {
            return;
        }
        let area = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0]);
        if area == 0.0 || area.is_nan() {
            return;
        }
        let sign = area.signum();
        let corner = [f64::from(pixels[0]), f64::from(pixels[1])];
        let edge = |from: [f64; 3], to: [f64; 3]| -> [f32; 3] {
            let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
            let length = (dx * dx + dy * dy).sqrt();
            // Inside (left of from -> to for a counter-clockwise triangle) is positive.
            let (a, b) = (-dy * sign / length, dx * sign / length);
            let c = -(a * (from[0] - corner[0]) + b * (from[1] - corner[1]));
            [a, b, c].map(|v| v as f32)
        };
        // The inverse depth is affine in the pixel coordinates: solve for its plane.
        let (e1, e2) = ([p1[0] - p0[0], p1[1] - p0[1]], [p2[0] - p0[0], p2[1] - p0[1]]);
        let (w1, w2) = (p1[2] - p0[2], p2[2] - p0[2]);
        let a = (w1 * e2[1] - w2 * e1[1]) / area;
        let b = (w2 * e1[0] - w1 * e2[0]) / area;
        let inverse_depth = [a, b, p0[2] - a * p0[0] - b * p0[1]];
        let index = self.triangles.len() as u32;
        self.triangles.push(ScreenTriangle {
            source,
            edges: [edge(p0, p1), edge(p1, p2), edge(p2, p0)],
            inverse_depth,
            pixels,
        });
        for tile_y in pixels[1] / tile..=(pixels[3] - 1) / tile {
            for tile_x in pixels[0] / tile..=(pixels[2] - 1) / tile {
                self.binned.push((tile_y * tiles_x + tile_x, index));
            }
        }
    }
}

/// The mesh of top-level entry `entry` and where it is placed in the world.
fn entry_mesh(scene: &RenderScene, entry: u32) -> (&Mesh, Affine3A) {
    if entry & TopLevel::MERGED != 0 {
        // Merged objects are in world space.
        let group = &scene.merged[(entry & !TopLevel::MERGED) as usize];
        (group.objects.bvh.mesh(), Affine3A::IDENTITY)
    } else {
        let instance = &scene.instances[entry as usize];
        (instance.blas.mesh(), instance.world_from_local)
    }
}

/// The least integer `i >= v`, at least 0 (`v` is within the clip planes' guard band,
/// far inside `u32`). Rounding through an integer: `f64::ceil` is a library call
/// without SSE4.1.
fn first_at_or_above(v: f64) -> u32 {
    if v <= 0.0 {
        return 0;
    }
    let truncated = v as u32;
    truncated + u32::from(f64::from(truncated) < v)
}

/// The camera's frame and the image's scale, for projecting world points to pixels.
struct Projection {
    origin: Vec3A,
    right: Vec3A,
    up: Vec3A,
    forward: Vec3A,
    /// Camera-space `x / z` and `y / z` at the image's right and top edges.
    half_width: f64,
    half_height: f64,
    width: f64,
    height: f64,
}

impl Projection {
    fn new(camera: &PreparedCamera, width: u32, height: u32) -> Self {
        let tan_half_fov = f64::from(camera.tan_half_fov);
        let aspect = f64::from(width) / f64::from(height);
        Self {
            origin: camera.origin,
            right: camera.right,
            up: camera.up,
            forward: camera.forward,
            half_width: aspect * tan_half_fov,
            half_height: tan_half_fov,
            width: f64::from(width),
            height: f64::from(height),
        }
    }

    fn camera_point(&self, world: Vec3A) -> CameraPoint {
        let d = world - self.origin;
        [d.dot(self.right), d.dot(self.up), d.dot(self.forward)].map(f64::from)
    }

    /// Pixel coordinates and inverse depth of a camera-space point in front of the eye
    /// (the inverse of [`PreparedCamera::direction`]'s mapping).
    fn project(&self, [x, y, z]: CameraPoint) -> [f64; 3] {
        let inverse = 1.0 / z;
        [
            (x * inverse / self.half_width + 1.0) * 0.5 * self.width,
            (1.0 - y * inverse / self.half_height) * 0.5 * self.height,
            inverse,
        ]
    }

    /// The signed distances of a camera-space point from the five clip planes (near,
    /// left, right, bottom, top), positive inside.
    fn plane_sides(&self, [x, y, z]: CameraPoint) -> [f64; 5] {
        let (kx, ky) = (
            self.half_width * (1.0 + GUARD_BAND),
            self.half_height * (1.0 + GUARD_BAND),
        );
        [z - NEAR_DEPTH, x + kx * z, kx * z - x, y + ky * z, ky * z - y]
    }

    /// The clip planes a camera-space point is outside of, one bit per plane of
    /// [`Self::plane_sides`].
    fn outside_planes(&self, point: CameraPoint) -> u8 {
        self.plane_sides(point)
            .iter()
            .enumerate()
            .fold(0, |bits, (plane, &side)| bits | (u8::from(side < 0.0) << plane))
    }

    /// Clips a camera-space triangle that crosses a clip plane to the view (widened by
    /// the guard band) and hands the projected pieces (a fan of the clipped polygon)
    /// to `emit`.
    fn clip_and_project(&self, triangle: [CameraPoint; 3], mut emit: impl FnMut([[f64; 3]; 3])) {
        // Sutherland-Hodgman against each plane in turn.
        let mut polygon: Vec<CameraPoint> = triangle.to_vec();
        for plane in 0..5 {
            let mut clipped = Vec::with_capacity(polygon.len() + 1);
            for (i, &current) in polygon.iter().enumerate() {
                let next = polygon[(i + 1) % polygon.len()];
                let (s_current, s_next) = (self.plane_sides(current)[plane], self.plane_sides(next)[plane]);
                if s_current >= 0.0 {
                    clipped.push(current);
                }
                if (s_current >= 0.0) != (s_next >= 0.0) {
                    let t = s_current / (s_current - s_next);
                    clipped.push([0, 1, 2].map(|axis| current[axis] + (next[axis] - current[axis]) * t));
                }
            }
            polygon = clipped;
            if polygon.len() < 3 {
                return;
            }
        }
        let projected: Vec<[f64; 3]> = polygon.iter().map(|&p| self.project(p)).collect();
        for i in 1..projected.len() - 1 {
            emit([projected[0], projected[i], projected[i + 1]]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pixel_ray_projects_back_to_its_pixel() {
        let camera = PreparedCamera {
            origin: Vec3A::new(0.5, 2.0, 3.0),
            forward: Vec3A::new(0.0, -0.6, -0.8),
            right: Vec3A::X,
            up: Vec3A::new(0.0, 0.8, -0.6),
            tan_half_fov: 0.4,
        };
        let (width, height) = (320, 200);
        let projection = Projection::new(&camera, width, height);
        for (x, y) in [(0.5, 0.5), (159.5, 99.5), (319.5, 0.5), (12.25, 187.75)] {
            let direction = camera.direction(x / width as f32, y / height as f32, width as f32 / height as f32);
            let point = projection.camera_point(camera.origin + direction * 7.0);
            assert_eq!(projection.outside_planes(point), 0, "({x}, {y}) is in view");
            let [px, py, inverse_depth] = projection.project(point);
            assert!(
                (px - f64::from(x)).abs() < 1e-3 && (py - f64::from(y)).abs() < 1e-3,
                "({x}, {y}) -> ({px}, {py})"
            );
            assert!((1.0 / inverse_depth - f64::from(7.0 * direction.dot(camera.forward))).abs() < 1e-4);
        }
        // Behind the eye and beyond the image's edges.
        assert_ne!(
            projection.outside_planes(projection.camera_point(camera.origin - camera.forward)),
            0
        );
        assert_ne!(projection.outside_planes([10.0, 0.0, 1.0]), 0);
    }

    #[test]
    fn bounds_round_up_to_the_next_integer() {
        for (v, expected) in [
            (-3.5, 0),
            (0.0, 0),
            (1e-9, 1),
            (0.5, 1),
            (1.0, 1),
            (1.0 + 1e-12, 2),
            (41.9, 42),
        ] {
            assert_eq!(first_at_or_above(v), expected, "{v}");
        }
        assert_eq!(first_at_or_above(f64::NAN), 0);
    }
}
