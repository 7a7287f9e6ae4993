//! Bake on import: every specular object of an imported scene (dielectric or mirror
//! metal) gets its caustic volume from the model's bake cache, baked only on a miss.
//! Objects sharing a mesh and material share one volume.

use std::path::Path;

use bevy_ecs::prelude::*;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use glam::Vec3A;

use super::bake::{BakeProgress, BakeWatch};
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
    bake_scene_watched(description, model, settings, force, progress, None, None)
}

/// A volume still baking: the light samples done so far, for the objects it serves.
#[derive(Clone, Debug)]
pub struct PartialVolume {
    /// Indices of the scene objects that use it.
    pub objects: Vec<usize>,
    /// The volume; [`CausticVolume::is_baked`] tells which samples hold values.
    pub volume: Arc<CausticVolume>,
}

/// [`bake_scene`], progressive: when `progressive` gives the world direction toward
/// the light and a receiver, each bake does the samples nearest that light (in the
/// object's frame at import) first and hands over partial volumes as they fill.
pub fn bake_scene_watched(
    description: &SceneDescription,
    model: &Path,
    settings: &BakeSettings,
    force: bool,
    progress: &(dyn Fn(usize, usize, BakeProgress) + Sync),
    progressive: Option<(Vec3A, &(dyn Fn(PartialVolume) + Sync))>,
    cancel: Option<&AtomicBool>,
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
        let first_toward = progressive.map(|(to_light, _)| {
            let world = description.objects[objects[0]].world;
            (world.matrix3.inverse() * to_light).normalize_or(Vec3A::Y)
        });
        let partial = |volume: CausticVolume| {
            if let Some((_, receive)) = progressive {
                receive(PartialVolume {
                    objects: objects.clone(),
                    volume: Arc::new(volume),
                });
            }
        };
        let watch = BakeWatch {
            progress: &|p| progress(i, total, p),
            first_toward,
            partial: progressive
                .is_some()
                .then_some(&partial as &(dyn Fn(CausticVolume) + Sync)),
            cancel,
        };
        let (volume, outcome) = cache.get_or_bake_watched(
            &description.meshes[mesh].mesh,
            description.materials[material].material,
            settings,
            force,
            &watch,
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
