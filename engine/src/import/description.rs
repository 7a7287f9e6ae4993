//! The scene description: what an import produced, element by element, with the
//! source of each and the warnings met on the way. Spawning entities from it is
//! [`crate::scene::spawn_scene`].

use std::path::PathBuf;

use std::sync::Arc;

use glam::{Affine3A, Vec2, Vec3};

use crate::geometry::Mesh;
use crate::scene::{Camera, DirectionalLight, KeyframeAnimation, Material, Texture, Transform};

/// A triangle mesh read from one glTF primitive.
#[derive(Clone, Debug)]
pub struct MeshDescription {
    /// Where it came from, e.g. "mesh 0 'Bunny' primitive 0".
    pub origin: String,
    /// The geometry.
    pub mesh: Mesh,
    /// Per triangle of `mesh`, the texture coordinates of its corners in the set its
    /// material's base-colour texture reads, if it has one.
    pub corner_uvs: Option<Arc<[[Vec2; 3]]>>,
    /// Per triangle of `mesh`, the linear `COLOR_0` of its corners, if the primitive
    /// has vertex colours.
    pub corner_colors: Option<Arc<[[Vec3; 3]]>>,
}

/// A material and how it was mapped.
#[derive(Clone, Debug)]
pub struct MaterialDescription {
    /// Where it came from, e.g. "material 2 'Glass'" or "default material".
    pub origin: String,
    /// The material the renderer uses.
    pub material: Material,
    /// How the glTF parameters were mapped, in words.
    pub mapping: String,
    /// The base-colour texture, which scales a diffuse albedo or a metal's reflectance.
    pub base_color_texture: Option<Arc<Texture>>,
    /// Emitted radiance (W/m^2/sr), zero for most materials.
    pub emission: Vec3,
}

/// What an object is.
#[derive(Clone, Debug)]
pub enum ObjectKind {
    /// A node that only places its children.
    Group,
    /// A rendered mesh with a material (indices into the description's lists).
    Mesh {
        /// Index into [`SceneDescription::meshes`].
        mesh: usize,
        /// Index into [`SceneDescription::materials`].
        material: usize,
    },
    /// A camera.
    Camera(Camera),
    /// A directional light.
    Light(DirectionalLight),
}

/// One object of the scene: a glTF node, or a primitive, camera or light attached to
/// one (those become children of their node).
#[derive(Clone, Debug)]
pub struct ObjectDescription {
    /// Display name.
    pub name: String,
    /// Where it came from, e.g. "node 3 'Ball'" or "default camera".
    pub origin: String,
    /// Index of the parent object, if any (always lower than this object's index).
    pub parent: Option<usize>,
    /// Placement relative to the parent.
    pub transform: Transform,
    /// Placement in the world, at import time.
    pub world: Affine3A,
    /// What it is.
    pub kind: ObjectKind,
    /// Keyframed motion from the file's first animation, if it moves this node.
    pub animation: Option<KeyframeAnimation>,
}

/// Everything an import produced.
#[derive(Clone, Debug, Default)]
pub struct SceneDescription {
    /// The file it came from.
    pub source: PathBuf,
    /// Meshes, each used by one or more objects.
    pub meshes: Vec<MeshDescription>,
    /// Materials.
    pub materials: Vec<MaterialDescription>,
    /// Objects, parents before children.
    pub objects: Vec<ObjectDescription>,
    /// Things skipped or defaulted, in words (each says how many).
    pub warnings: Vec<String>,
}

impl SceneDescription {
    /// Total triangle count over all mesh objects (instances counted each time).
    pub fn instanced_triangle_count(&self) -> usize {
        self.objects
            .iter()
            .filter_map(|o| match o.kind {
                ObjectKind::Mesh { mesh, .. } => Some(self.meshes[mesh].mesh.triangles.len()),
                _ => None,
            })
            .sum()
    }
}
