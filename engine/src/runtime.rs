//! The world and the frame schedule together: the one object the window, the CLI and
//! the tests all drive, so every front end runs the same systems.

use std::path::Path;

use bevy_ecs::prelude::*;

use crate::caustics::{
    BakeSettings, CacheError, LightInterpolation, OutsidePolicy, SettingsError, attach_emitters, bake_scene,
};
use crate::import::{ImportError, SceneDescription, import_gltf};
use crate::render::{BlasCache, MergedObjectsCache, RenderScene};
use crate::scene::{FrameClock, Framebuffer, MeshStore, RenderSettings, SpawnedScene, spawn_scene};
use crate::schedule::frame_schedule;

/// An ECS world holding a scene, and the schedule that advances it a frame at a time.
pub struct Runtime {
    /// The scene state: entities and resources.
    pub world: World,
    schedule: Schedule,
}

impl Default for Runtime {
    fn default() -> Self {
        Self::new(RenderSettings::default())
    }
}

impl Runtime {
    /// An empty world with the frame resources and the given settings.
    pub fn new(settings: RenderSettings) -> Self {
        let mut world = World::new();
        world.insert_resource(settings);
        world.init_resource::<MeshStore>();
        world.init_resource::<FrameClock>();
        world.init_resource::<Framebuffer>();
        world.init_resource::<RenderScene>();
        world.init_resource::<BlasCache>();
        world.init_resource::<MergedObjectsCache>();
        Self {
            world,
            schedule: frame_schedule(),
        }
    }

    /// Spawns an imported scene into the world.
    pub fn spawn(&mut self, description: &SceneDescription) -> SpawnedScene {
        spawn_scene(&mut self.world, description)
    }

    /// Imports a glTF file and spawns it; returns the description for reporting.
    pub fn load_gltf(&mut self, path: &Path) -> Result<SceneDescription, ImportError> {
        let description = import_gltf(path)?;
        self.spawn(&description);
        Ok(description)
    }

    /// Imports a glTF file, bakes (or loads from the cache next to it) the caustic
    /// volume of every glass and metal object with the file's sidecar settings or the
    /// defaults, spawns the scene and attaches the volumes: a scene ready for
    /// [`Self::run_frame`].
    pub fn load_gltf_with_caustics(&mut self, path: &Path) -> Result<SceneDescription, LoadError> {
        let description = import_gltf(path)?;
        let settings = BakeSettings::for_model(path)?;
        let emitters = bake_scene(&description, path, &settings, false, &|_, _, _| {})?;
        let spawned = self.spawn(&description);
        attach_emitters(
            &mut self.world,
            &spawned,
            &emitters,
            LightInterpolation::default(),
            OutsidePolicy::Fade { margin: 0.1 },
        );
        Ok(description)
    }

    /// Runs one frame: motion, transforms, acceleration structures, light-sample
    /// selection and the trace.
    pub fn run_frame(&mut self) {
        self.schedule.run(&mut self.world);
    }

    /// The last traced image.
    pub fn framebuffer(&self) -> &Framebuffer {
        self.world.resource::<Framebuffer>()
    }

    /// The render settings, for changing between frames.
    pub fn settings_mut(&mut self) -> Mut<'_, RenderSettings> {
        self.world.resource_mut::<RenderSettings>()
    }
}

/// Why [`Runtime::load_gltf_with_caustics`] could not load a scene.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The glTF file could not be read or imported.
    #[error(transparent)]
    Import(#[from] ImportError),
    /// The bake sidecar is malformed or out of range.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// A caustic volume could not be baked, read or cached.
    #[error(transparent)]
    Bake(#[from] CacheError),
}
