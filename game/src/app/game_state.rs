//! The demo's state without the window: the engine runtime with the current scene,
//! the scene list, what input does to them, and the background bake that brings the
//! scene's caustics. Ticks one fixed step per frame.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, TryRecvError};

use anyhow::Result;
use bevy_ecs::prelude::*;
use engine::prelude::*;
use glam::Vec3;

/// The scenes the number keys pick, in order.
const SCENES: [&str; 6] = ["sphere", "cube", "prism", "ring", "bunny", "terrain"];

/// What the player can ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GameInput {
    /// Stop or restart the simulation clock.
    TogglePause,
    /// Switch between the Whitted image and the normals view.
    ToggleNormals,
    /// Open the n-th scene of the list.
    SelectScene(usize),
}

/// A bake running on a background thread, and where its volumes go when it is done.
struct PendingBake {
    result: Receiver<Result<Vec<engine::caustics::BakedEmitter>, String>>,
    spawned: engine::scene::SpawnedScene,
}

/// The demo's state.
pub struct GameState {
    runtime: Runtime,
    scene: PathBuf,
    paused: bool,
    status: String,
    /// Caustic volumes still loading or baking for the current scene.
    pending: Option<PendingBake>,
}

/// The assets folder: `./assets` when run from the repository root, else next to the crate.
fn assets_dir() -> PathBuf {
    let local = PathBuf::from("assets");
    if local.is_dir() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }
}

impl GameState {
    /// Loads `scene` (default: the glass sphere).
    pub fn new(scene: Option<PathBuf>) -> Result<Self> {
        let scene = scene.unwrap_or_else(|| assets_dir().join("sphere.glb"));
        let mut state = Self {
            runtime: Runtime::default(),
            scene: scene.clone(),
            paused: false,
            status: String::new(),
            pending: None,
        };
        state.load(&scene)?;
        Ok(state)
    }

    /// Opens a scene at once; its caustic volumes load from the cache, or bake, on a
    /// background thread and appear when ready.
    fn load(&mut self, path: &Path) -> Result<()> {
        let mut runtime = Runtime::new(self.runtime.world.resource::<RenderSettings>().clone());
        let description = anyhow::Context::with_context(engine::import::import_gltf(path), || {
            format!("opening {}", path.display())
        })?;
        for warning in &description.warnings {
            tracing::warn!("{}: {warning}", path.display());
        }
        let spawned = runtime.spawn(&description);
        spin_lights(&mut runtime.world);
        let settings = engine::caustics::BakeSettings::for_model(path)?;
        let (sender, result) = std::sync::mpsc::channel();
        let model = path.to_owned();
        std::thread::spawn(move || {
            let baked = engine::caustics::bake_scene(&description, &model, &settings, false, &|_, _, _| {});
            // The receiver is gone when another scene was opened meanwhile.
            sender.send(baked.map_err(|e| e.to_string())).ok();
        });
        self.pending = Some(PendingBake { result, spawned });
        self.runtime = runtime;
        self.scene = path.to_owned();
        self.update_status();
        Ok(())
    }

    /// Attaches the caustic volumes once the background bake has delivered them.
    fn collect_bake(&mut self) {
        let Some(pending) = &self.pending else {
            return;
        };
        match pending.result.try_recv() {
            Err(TryRecvError::Empty) => return,
            Ok(Ok(emitters)) => engine::caustics::attach_emitters(
                &mut self.runtime.world,
                &pending.spawned,
                &emitters,
                engine::caustics::LightInterpolation::Blend,
                engine::caustics::OutsidePolicy::Fade { margin: 0.1 },
            ),
            Ok(Err(error)) => tracing::error!("caustics unavailable: {error}"),
            Err(TryRecvError::Disconnected) => tracing::error!("the caustic bake stopped unexpectedly"),
        }
        self.pending = None;
        self.update_status();
    }

    fn update_status(&mut self) {
        let name = self
            .scene
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        let settings = self.runtime.world.resource::<RenderSettings>();
        self.status = format!(
            "{name} {}x{}{}{}",
            settings.width,
            settings.height,
            if settings.integrator == IntegratorKind::Normals {
                " normals"
            } else {
                ""
            },
            if self.paused { " paused" } else { "" }
        );
    }

    /// Applies one input.
    pub fn handle(&mut self, input: GameInput) {
        match input {
            GameInput::TogglePause => self.paused = !self.paused,
            GameInput::ToggleNormals => {
                let mut settings = self.runtime.settings_mut();
                settings.integrator = match settings.integrator {
                    IntegratorKind::Normals => IntegratorKind::Whitted,
                    _ => IntegratorKind::Normals,
                };
            }
            GameInput::SelectScene(index) => {
                if let Some(name) = SCENES.get(index) {
                    let path = assets_dir().join(format!("{name}.glb"));
                    if let Err(error) = self.load(&path) {
                        tracing::error!("{error:#}");
                    }
                }
            }
        }
        self.update_status();
    }

    /// Advances one fixed step and traces the frame (when not paused, or when nothing
    /// has been traced yet).
    pub fn tick(&mut self) {
        self.collect_bake();
        if !self.paused || self.runtime.framebuffer().pixels.is_empty() {
            self.runtime.run_frame();
        }
    }

    /// The last traced image.
    pub fn framebuffer(&self) -> &Framebuffer {
        self.runtime.framebuffer()
    }

    /// One line describing the scene and mode.
    pub fn status(&self) -> &str {
        &self.status
    }
}

/// Makes every directional light orbit the vertical axis, so the caustics move.
fn spin_lights(world: &mut World) {
    let mut lights = world.query_filtered::<(Entity, Option<&ChildOf>), With<DirectionalLight>>();
    let carriers: Vec<Entity> = lights
        .iter(world)
        .map(|(e, parent)| parent.map_or(e, |p| p.parent()))
        .collect();
    for entity in carriers {
        let base_rotation = world
            .get::<Transform>(entity)
            .map_or(glam::Quat::IDENTITY, |t| t.rotation);
        world.entity_mut(entity).insert(Spin {
            axis: Vec3::Y,
            radians_per_second: 0.5,
            base_rotation,
        });
    }
}
