//! Bake on import: every specular object of an imported scene (dielectric or mirror
//! metal) gets its caustic volume from the model's bake cache, baked only on a miss.
//! Objects sharing a mesh and material share one volume.

use std::path::Path;

use bevy_ecs::prelude::*;
use std::sync::Arc;
use std::time::Instant;

use super::bake::BakeProgress;
use super::cache::{BakeCache, CacheError, CacheOutcome, bake_key};
use super::emitter::{CausticEmitter, LightInterpolation, OutsidePolicy};
use super::settings::BakeSettings;
use super::volume::CausticVolume;
use crate::import::{ObjectKind, SceneDescription};
use crate::scene::SpawnedScene;

/// The volume of one specular mesh of a scene.
#[derive(Clone, Debug)]
pub struct BakedEmitter {
    /// Indices of the scene objects that use it.
    pub objects: Vec<usize>,
    /// Index of the mesh in the description.
    pub mesh: usize,
    /// The cache key.
    pub key: String,
    /// The volume.
    pub volume: Arc<CausticVolume>,
    /// Hit, baked, or re-baked (with why).
    pub outcome: CacheOutcome,
    /// Wall-clock seconds spent (loading or baking).
    pub seconds: f64,
}

/// Gets or bakes the volume of every specular mesh of `description`, with the cache
/// next to `model`. `progress(emitter index, emitters, progress)` follows each bake.
pub fn bake_scene(
    description: &SceneDescription,
    model: &Path,
    settings: &BakeSettings,
    force: bool,
    progress: &(dyn Fn(usize, usize, BakeProgress) + Sync),
) -> Result<Vec<BakedEmitter>, CacheError> {
    let cache = BakeCache::for_model(model);
    let mut emitters: Vec<BakedEmitter> = Vec::new();
    let mut pending: Vec<(usize, usize, usize)> = Vec::new(); // (object, mesh, material)
    for (index, object) in description.objects.iter().enumerate() {
        if let ObjectKind::Mesh { mesh, material } = object.kind
            && description.materials[material].material.is_specular()
        {
            pending.push((index, mesh, material));
        }
    }
    let mut unique: Vec<(String, usize, usize, Vec<usize>)> = Vec::new();
    for (object, mesh, material) in pending {
        let key = bake_key(
            &description.meshes[mesh].mesh,
            &description.materials[material].material,
            settings,
        );
        match unique.iter_mut().find(|u| u.0 == key) {
            Some(entry) => entry.3.push(object),
            None => unique.push((key, mesh, material, vec![object])),
        }
    }
    let total = unique.len();
    for (i, (key, mesh, material, objects)) in unique.into_iter().enumerate() {
        let start = Instant::now();
        let (volume, outcome) = cache.get_or_bake(
            &description.meshes[mesh].mesh,
            description.materials[material].material,
            settings,
            force,
            &|p| progress(i, total, p),
        )?;
        emitters.push(BakedEmitter {
            objects,
            mesh,
            key,
            volume: Arc::new(volume),
            outcome,
            seconds: start.elapsed().as_secs_f64(),
        });
    }
    Ok(emitters)
}

/// Gives every entity of `spawned` that a baked emitter covers a [`CausticEmitter`]
/// reading that volume with `interpolation` and `outside`.
pub fn attach_emitters(
    world: &mut World,
    spawned: &SpawnedScene,
    emitters: &[BakedEmitter],
    interpolation: LightInterpolation,
    outside: OutsidePolicy,
) {
    for emitter in emitters {
        for &object in &emitter.objects {
            let Some(&entity) = spawned.entities.get(object) else {
                continue;
            };
            let mut component = CausticEmitter::new(emitter.volume.clone());
            component.interpolation = interpolation;
            component.outside = outside;
            world.entity_mut(entity).insert(component);
        }
    }
}
