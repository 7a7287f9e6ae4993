//! glTF 2.0 import (`.gltf` with `.bin` or data URIs, and `.glb`) into a
//! [`SceneDescription`]: what the file holds, with where each thing came from, before
//! any entity exists. Every read is bounds-checked; errors name the file and the
//! element, and nothing the file holds can make the importer panic.
//!
//! Material mapping: `KHR_materials_transmission` > 0 gives a dielectric with the
//! `KHR_materials_ior` index (default 1.5) and `KHR_materials_volume` absorption;
//! metallic >= 0.5 with roughness <= 0.3 gives a mirror metal reflecting the base
//! colour; everything else is Lambertian with the base colour as albedo. A
//! `baseColorTexture` (PNG or JPEG, in a buffer view, a data URI or a file next to the
//! `.gltf`) scales that colour, read at coordinates moved by `KHR_texture_transform`
//! where given; an image that cannot be read is a warning, and the factor alone is used.
//! Every feature the importer meets, and what it does with it, is in
//! [`GLTF_FEATURES`]; what it does not read is named in a warning.

mod accessor;
mod animation;
mod buffers;
mod description;
mod error;
mod features;
mod gltf_scene;
mod images;

pub use description::{MaterialDescription, MeshDescription, ObjectDescription, ObjectKind, SceneDescription};
pub use error::ImportError;
pub use features::{Feature, GLTF_FEATURES, READ_EXTENSIONS, Support};
pub use gltf_scene::{import_gltf, import_gltf_slice};

/// Largest element count of one accessor accepted before allocating (64 Mi).
pub const MAX_ACCESSOR_ELEMENTS: usize = 1 << 26;
/// Largest total triangle count of a scene accepted (32 Mi).
pub const MAX_SCENE_TRIANGLES: usize = 1 << 25;
/// Deepest node hierarchy accepted.
pub const MAX_NODE_DEPTH: usize = 256;
/// Largest world-space coordinate (m) of a mesh vertex or a camera accepted: a
/// triangle test multiplies three coordinate differences, which must stay finite in
/// f32 (its cube root of f32::MAX is about 7e12).
pub const MAX_COORDINATE: f32 = 1e12;
/// The name and origin of the camera placed in a file that has none.
pub const DEFAULT_CAMERA: &str = "default camera";
