//! A CPU ray tracer for moving caustics, on `bevy_ecs`.
//!
//! It implements, and extends, Wyman, Hansen and Shirley, "Interactive Caustics Using
//! Local Precomputed Irradiance" (Pacific Graphics 2004). Data flows one way:
//!
//! ```text
//! import (glTF) -> scene (ECS entities) -> acceleration update -> light-sample selection -> trace -> film
//! ```
//!
//! - [`import`]: glTF files into a [`import::SceneDescription`], with typed errors.
//! - [`scene`]: components, resources, transform propagation, motion, spawning.
//! - [`schedule`]: the frame's system sets and their order, in one place.
//! - [`render`]: BVHs (obvhs), the prepared scene, the integrators, the pixel loop, film.
//! - [`caustics`]: light-sample geodesics, volume layouts, the photon bake, the
//!   `CausticVolume` asset and its content-hash cache (paper sec. 3 and 4).
//! - [`optics`]: reflection, refraction, Fresnel, Beer: one copy for every code path.
//! - [`geometry`]: meshes and procedural shapes; [`export`]: the GLB writer.
//! - [`Runtime`]: a world plus the schedule, driven by the demo, the CLI and the tests.

pub mod caustics;
pub mod export;
pub mod geometry;
pub mod import;
pub mod optics;
pub mod render;
mod runtime;
pub mod scene;
pub mod schedule;

pub use runtime::{LoadError, Runtime};

/// The types most users need.
pub mod prelude {
    pub use crate::Runtime;
    pub use crate::import::{ImportError, SceneDescription, import_gltf};
    pub use crate::render::{IntegratorKind, RenderScene};
    pub use crate::scene::{
        Camera, CameraRayHits, DirectionalLight, FrameClock, Framebuffer, GlobalTransform, KeyframeAnimation,
        MainCamera, Material, MeshRef, Orbit, RenderSettings, Spin, Transform,
    };
    pub use crate::schedule::FrameSystems;
}
