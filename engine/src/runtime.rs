//! The world and the frame schedule together: the one object the window, the CLI and
//! the tests all drive, so every front end runs the same systems.

use std::path::Path;

use bevy_ecs::prelude::*;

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
