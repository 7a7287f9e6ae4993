//! The scene as ECS data: transforms and their propagation, what an entity renders
//! as (mesh, material and base-colour texture), cameras, directional lights, motion (procedural and keyframed), and the resources that
//! hold meshes, settings, the frame clock and the framebuffer.

mod components;
mod keyframes;
mod motion;
mod resources;
mod spawn;
mod texture;
mod transform;

pub use components::{Camera, DirectionalLight, MainCamera, Material, MeshRef, SourceElement, SunDisk};
pub use keyframes::{
    KeyframeAnimation, KeyframeInterpolation, KeyframeTrack, KeyframeValue, MAX_KEYFRAMES, apply_keyframes,
};
pub use motion::{Orbit, Spin, advance_clock, apply_motion};
pub use resources::{FrameClock, Framebuffer, MeshId, MeshStore, RenderSettings};
pub use spawn::{SpawnedScene, spawn_scene};
pub use texture::{BaseColorTexture, Filter, Texture, TextureError, Wrap};
pub use transform::{GlobalTransform, Transform, propagate_transforms};
