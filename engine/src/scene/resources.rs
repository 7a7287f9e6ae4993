//! The scene's resources: the mesh store, render settings, the frame clock and the
//! framebuffer the trace writes.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::Vec3;

use crate::geometry::Mesh;
use crate::render::IntegratorKind;

/// Index of a mesh in the [`MeshStore`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MeshId(pub u32);

/// Every mesh the scene uses, shared by all the entities that instance it.
#[derive(Resource, Default, Debug)]
pub struct MeshStore {
    meshes: Vec<Arc<Mesh>>,
}

impl MeshStore {
    /// Adds a mesh and returns its id.
    pub fn add(&mut self, mesh: Mesh) -> MeshId {
        self.meshes.push(Arc::new(mesh));
        MeshId(self.meshes.len() as u32 - 1)
    }

    /// The mesh with this id, if any.
    pub fn get(&self, id: MeshId) -> Option<&Arc<Mesh>> {
        self.meshes.get(id.0 as usize)
    }

    /// Number of meshes.
    pub fn len(&self) -> usize {
        self.meshes.len()
    }

    /// True when the store holds no mesh.
    pub fn is_empty(&self) -> bool {
        self.meshes.is_empty()
    }
}

/// How the frame is traced.
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Longest chain of specular bounces a camera path may follow.
    pub max_depth: u32,
    /// Radiance (W/m^2/sr, linear RGB) of rays that leave the scene.
    pub background: Vec3,
    /// Pixel samples per axis: `n * n` stratified samples per pixel, at fixed positions.
    pub samples_per_axis: u32,
    /// Which light-transport algorithm shades the rays.
    pub integrator: IntegratorKind,
    /// Whether baked caustics are added at diffuse hits.
    pub caustics: bool,
    /// How the camera rays find their first hits.
    pub camera_hits: CameraRayHits,
}

/// How the camera rays of a frame find their first hits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CameraRayHits {
    /// The triangles are rasterized and each camera ray is intersected with the one
    /// nearest at its pixel centre ([`crate::render`]'s `visibility.rs`), where that is
    /// safe; the others are traced. One sample per pixel only: with more, traced.
    #[default]
    Rasterized,
    /// Every camera ray is traced through the BVH, as the paper does.
    Traced,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            width: 360,
            height: 360,
            max_depth: 8,
            background: Vec3::new(0.03, 0.035, 0.045),
            samples_per_axis: 1,
            integrator: IntegratorKind::Whitted,
            caustics: true,
            camera_hits: CameraRayHits::default(),
        }
    }
}

/// The simulation clock: a fixed step per frame, so a run is reproducible whatever the
/// wall-clock frame rate.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct FrameClock {
    /// Frames simulated so far (the first frame is 1).
    pub frame: u64,
    /// Simulated time in seconds.
    pub time_seconds: f64,
    /// Seconds added each frame.
    pub step_seconds: f32,
}

impl Default for FrameClock {
    fn default() -> Self {
        Self {
            frame: 0,
            time_seconds: 0.0,
            step_seconds: 1.0 / 60.0,
        }
    }
}

/// The traced image: linear radiance (W/m^2/sr per channel), rows top to bottom.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct Framebuffer {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` radiance values, row-major from the top-left.
    pub pixels: Vec<Vec3>,
    /// Frame number of the clock when this image was traced.
    pub frame: u64,
}

impl Framebuffer {
    /// The radiance at pixel (x, y), counted from the top-left.
    pub fn pixel(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }
}
