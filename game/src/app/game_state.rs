//! The demo's state without the window: the engine runtime with the current scene,
//! the scene list, and what input does to them. Ticks one fixed step per frame.

use std::path::{Path, PathBuf};

use anyhow::Result;
use bevy_ecs::prelude::*;
use engine::prelude::*;
use glam::Vec3;

/// The scenes the number keys pick, in order.
const SCENES: [&str; 5] = ["sphere", "cube", "prism", "ring", "bunny"];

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

/// The demo's state.
pub struct GameState {
    runtime: Runtime,
    scene: PathBuf,
    paused: bool,
    status: String,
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
        };
        state.load(&scene)?;
        Ok(state)
    }

    fn load(&mut self, path: &Path) -> Result<()> {
        let mut runtime = Runtime::new(self.runtime.world.resource::<RenderSettings>().clone());
        let description =
            anyhow::Context::with_context(runtime.load_gltf(path), || format!("opening {}", path.display()))?;
        for warning in &description.warnings {
            tracing::warn!("{}: {warning}", path.display());
        }
        spin_lights(&mut runtime.world);
        self.runtime = runtime;
        self.scene = path.to_owned();
        self.update_status();
        Ok(())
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
                    IntegratorKind::Whitted => IntegratorKind::Normals,
                    IntegratorKind::Normals => IntegratorKind::Whitted,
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
