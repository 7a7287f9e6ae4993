//! Turns a [`SceneDescription`] into entities: one per object, parented as in the
//! file, with meshes added to the [`MeshStore`] and base-colour textures and vertex
//! colours attached.

use bevy_ecs::prelude::*;
use glam::Vec3;

use super::{BaseColorTexture, Emission, MainCamera, MeshRef, MeshStore, SourceElement, VertexColors};
use crate::import::{ObjectKind, SceneDescription};

/// The entities a scene spawned, in the description's object order.
#[derive(Clone, Debug, Default)]
pub struct SpawnedScene {
    /// One entity per object.
    pub entities: Vec<Entity>,
}

/// Spawns the scene's objects into `world`. The first camera becomes the
/// [`MainCamera`] unless the world already has one.
pub fn spawn_scene(world: &mut World, description: &SceneDescription) -> SpawnedScene {
    let mut mesh_ids = Vec::with_capacity(description.meshes.len());
    {
        let mut store = world.get_resource_or_insert_with(MeshStore::default);
        for mesh in &description.meshes {
            mesh_ids.push(store.add(mesh.mesh.clone()));
        }
    }
    let mut has_main_camera = world
        .query_filtered::<(), With<MainCamera>>()
        .iter(world)
        .next()
        .is_some();
    let mut entities: Vec<Entity> = Vec::with_capacity(description.objects.len());
    for object in &description.objects {
        let mut entity = world.spawn((
            object.transform,
            Name::new(object.name.clone()),
            SourceElement(object.origin.clone()),
        ));
        if let Some(animation) = &object.animation {
            entity.insert(animation.clone());
        }
        if let Some(parent) = object.parent {
            entity.insert(ChildOf(entities[parent]));
        }
        match &object.kind {
            ObjectKind::Group => {}
            ObjectKind::Mesh { mesh, material } => {
                let material = &description.materials[*material];
                entity.insert((MeshRef(mesh_ids[*mesh]), material.material));
                if material.emission != Vec3::ZERO {
                    entity.insert(Emission(material.emission));
                }
                if let (Some(texture), Some(corner_uvs)) =
                    (&material.base_color_texture, &description.meshes[*mesh].corner_uvs)
                {
                    entity.insert(BaseColorTexture::new(
                        texture.clone(),
                        corner_uvs.clone(),
                        &description.meshes[*mesh].mesh,
                    ));
                }
                if let Some(corner_colors) = &description.meshes[*mesh].corner_colors {
                    entity.insert(VertexColors {
                        corner_colors: corner_colors.clone(),
                    });
                }
            }
            ObjectKind::Camera(camera) => {
                entity.insert(*camera);
                if !has_main_camera {
                    entity.insert(MainCamera);
                    has_main_camera = true;
                }
            }
            ObjectKind::Light(light) => {
                entity.insert(*light);
            }
        }
        entities.push(entity.id());
    }
    SpawnedScene { entities }
}
