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

mod accessor;
mod animation;
mod buffers;
mod description;
mod error;
mod gltf_scene;
mod images;

pub use description::{MaterialDescription, MeshDescription, ObjectDescription, ObjectKind, SceneDescription};
pub use error::ImportError;
pub use gltf_scene::{import_gltf, import_gltf_slice};

/// Largest element count of one accessor accepted before allocating (64 Mi).
pub const MAX_ACCESSOR_ELEMENTS: usize = 1 << 26;
/// Largest total triangle count of a scene accepted (32 Mi).
pub const MAX_SCENE_TRIANGLES: usize = 1 << 25;
/// Deepest node hierarchy accepted.
pub const MAX_NODE_DEPTH: usize = 256;
