//! The scene as ECS data: transforms and their propagation, what an entity renders
//! as (mesh, material, base-colour texture and vertex colours), cameras, directional lights, motion (procedural and keyframed), and the resources that
//! hold meshes, settings, the frame clock and the framebuffer.

mod base_color;
mod components;
mod keyframes;
mod motion;
mod resources;
mod spawn;
mod transform;

pub use base_color::{BaseColorTexture, Filter, Texture, TextureError, VertexColors, Wrap};
pub use components::{Camera, DirectionalLight, Emission, MainCamera, Material, MeshRef, SourceElement, SunDisk};
pub use keyframes::{
    KeyframeAnimation, KeyframeInterpolation, KeyframeTrack, KeyframeValue, MAX_KEYFRAMES, apply_keyframes,
};
pub use motion::{Orbit, Spin, advance_clock, apply_motion};
pub use resources::{CameraRayHits, FrameClock, Framebuffer, MeshId, MeshStore, RenderSettings};
pub use spawn::{SpawnedScene, spawn_scene};
pub use transform::{GlobalTransform, Transform, propagate_transforms};
