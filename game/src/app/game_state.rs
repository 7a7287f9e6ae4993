//! The demo's state without the window: the engine runtime with the current scene,
//! the camera rig, the sun, the render switches, the background bake that brings the
//! scene's caustics, and the photon-map reference of the current view. Input arrives
//! as [`GameInput`] values (from the window, the panel or a test); [`GameState::tick`]
//! advances one fixed step and traces the frame.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::representation::Representation;
use anyhow::Result;
use bevy_ecs::prelude::{ChildOf, Entity, Name, With, World};
use engine::caustics::{BakedEmitter, CausticEmitter, CausticVolume, LightInterpolation, OutsidePolicy, PartialVolume};
use engine::import::ObjectKind;
use engine::prelude::*;
use engine::render::PhotonMapSettings;
use glam::Vec3;

use super::camera_rig::CameraRig;

/// The scenes of the picker (and the number keys), in order.
pub const SCENES: [&str; 9] = [
    "sphere", "cube", "prism", "ring", "bunny", "building", "terrain", "showcase", "tiles",
];

/// Frame times kept for the panel's graph.
const FRAME_HISTORY: usize = 120;

/// Smallest traced image side (pixels).
const MIN_TRACE_SIDE: u32 = 16;

/// What the player can ask for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GameInput {
    /// Stop or restart the simulation clock (frames keep rendering).
    TogglePause,
    /// Advance one fixed step while paused.
    Step,
    /// Switch between the Whitted image and the normals view.
    ToggleNormals,
    /// Open the n-th scene of [`SCENES`].
    SelectScene(usize),
    /// Turn the camera about its target (radians).
    Orbit {
        /// About the vertical.
        yaw: f32,
        /// Up and down.
        pitch: f32,
    },
    /// Turn the view about the eye (radians).
    Look {
        /// About the vertical.
        yaw: f32,
        /// Up and down.
        pitch: f32,
    },
    /// Multiply the orbit distance.
    Zoom(f32),
    /// Move eye and target (metres along the view, across it, up).
    Fly {
        /// Along the view, flattened to the ground.
        forward: f32,
        /// Across the view.
        right: f32,
        /// Vertically.
        up: f32,
    },
    /// Move the sun (radians of azimuth and elevation).
    TurnSun {
        /// About the vertical.
        azimuth: f32,
        /// Up and down.
        elevation: f32,
    },
    /// Let the sun orbit the vertical by itself, or hold it.
    SetSunOrbit(bool),
    /// The sun's angular radius (radians, 0 to 0.5): caustics blur over its cone.
    SetSunSize(f32),
    /// Caustics on or off.
    SetCaustics(bool),
    /// Camera rays' first hits by rasterization (true) or by tracing.
    SetRasterizedCameraHits(bool),
    /// How light samples are combined.
    SetInterpolation(LightInterpolation),
    /// What the emitters read: the baked volumes or one made from them in memory.
    SetRepresentation(Representation),
    /// Points outside a volume's region.
    SetOutside(OutsidePolicy),
    /// Traced image size as a fraction of the window (0.1 to 1).
    SetResolutionScale(f32),
    /// Hold this frame rate by lowering the resolution (None: fixed resolution).
    SetTargetFps(Option<f32>),
    /// Render threads (1 to the machine's count).
    SetThreads(usize),
    /// Select the glass or metal object under the point `(u, v)` of the image (0 to 1
    /// from the top left), or nothing when none is there.
    Pick {
        /// Horizontal position, 0 left to 1 right.
        u: f32,
        /// Vertical position, 0 top to 1 bottom.
        v: f32,
    },
    /// Move the selected object (metres along the view flattened to the ground,
    /// across it, up); it stops following its animation.
    MoveSelected {
        /// Along the view.
        forward: f32,
        /// Across the view.
        right: f32,
        /// Vertically.
        up: f32,
    },
    /// Start a photon-map render of the current view in the background.
    RenderReference,
    /// What the window shows.
    SetView(View),
}

/// What the window shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// The live traced frame.
    Live,
    /// The last photon-map reference.
    Reference,
    /// |live - reference| as a heat map (when both have the same size).
    Error,
}

/// A caustic volume as the panel lists it.
#[derive(Clone, Debug)]
pub struct EmitterInfo {
    /// The objects using it.
    pub objects: String,
    /// Light samples baked.
    pub light_samples: usize,
    /// Layout in words.
    pub layout: String,
    /// Bytes in memory.
    pub bytes: usize,
    /// The representation read, or why the chosen one does not apply.
    pub representation: String,
}

/// Where the scene's caustics stand.
#[derive(Clone, Debug, Default)]
pub enum BakeState {
    /// Loading from the cache or baking: (light samples done, total) per object.
    Running(Vec<(usize, usize)>),
    /// Attached.
    #[default]
    Ready,
    /// The bake failed; the scene renders without caustics.
    Failed(String),
}

/// What the background bake sends.
enum BakeMessage {
    /// Some light samples of one volume are done (nearest the sun first).
    Partial(PartialVolume),
    /// Every volume, complete (from the cache or baked), or why not.
    Done(Result<Vec<BakedEmitter>, String>),
}

/// A bake running on a background thread, and where its volumes go.
struct PendingBake {
    messages: Receiver<BakeMessage>,
    progress: Arc<Mutex<Vec<(usize, usize)>>>,
    spawned: engine::scene::SpawnedScene,
    /// Set when the bake is no longer wanted (another scene opened, the bake ended or
    /// the game closed): the thread stops before its next light sample.
    cancel: Arc<AtomicBool>,
}

impl Drop for PendingBake {
    fn drop(&mut self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}

/// The demo's state.
pub struct GameState {
    runtime: Runtime,
    description: SceneDescription,
    scene: PathBuf,
    paused: bool,
    status: String,
    rig: CameraRig,
    camera: Entity,
    vertical_fov: f32,
    /// Entities whose rotation aims the lights (the lights or their root nodes).
    sun_carriers: Vec<Entity>,
    sun_azimuth: f32,
    sun_elevation: f32,
    sun_orbits: bool,
    sun_size: f32,
    interpolation: LightInterpolation,
    outside: OutsidePolicy,
    window: (u32, u32),
    resolution_scale: f32,
    dynamic_scale: f32,
    target_fps: Option<f32>,
    threads: usize,
    pool: rayon::ThreadPool,
    frame_times: VecDeque<f32>,
    bake: BakeState,
    pending: Option<PendingBake>,
    emitters: Vec<EmitterInfo>,
    representation: Representation,
    /// The entities of each baked volume, and the volume as baked.
    baked: Vec<(Vec<Entity>, Arc<CausticVolume>)>,
    reference_job: Option<Receiver<Framebuffer>>,
    reference: Option<Framebuffer>,
    view: View,
    error_image: Framebuffer,
    /// The selected object's placing entity (its root node) and name.
    selected: Option<(Entity, String)>,
}

/// The assets folder: `./assets` when run from the repository root, else next to the crate.
pub fn assets_dir() -> PathBuf {
    let local = PathBuf::from("assets");
    if local.is_dir() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| anyhow::anyhow!("starting the render threads: {e}"))
}

impl GameState {
    /// Loads `scene` (default: the glass sphere) for a window of `width x height`.
    pub fn new(scene: Option<PathBuf>, width: u32, height: u32) -> Result<Self> {
        let scene = scene.unwrap_or_else(|| assets_dir().join("sphere.glb"));
        let threads = rayon::current_num_threads();
        let mut state = Self {
            runtime: Runtime::default(),
            description: SceneDescription::default(),
            scene: scene.clone(),
            paused: false,
            status: String::new(),
            rig: CameraRig::from_view(Vec3::new(0.0, 3.0, 6.0), Vec3::NEG_Z, 6.0),
            camera: Entity::PLACEHOLDER,
            vertical_fov: 40f32.to_radians(),
            sun_carriers: Vec::new(),
            sun_azimuth: 0.0,
            sun_elevation: 1.0,
            sun_orbits: true,
            sun_size: 0.0,
            interpolation: LightInterpolation::Blend,
            outside: OutsidePolicy::Fade { margin: 0.1 },
            window: (width.max(1), height.max(1)),
            resolution_scale: 0.5,
            dynamic_scale: 1.0,
            target_fps: None,
            threads,
            pool: thread_pool(threads)?,
            frame_times: VecDeque::new(),
            bake: BakeState::Ready,
            pending: None,
            emitters: Vec::new(),
            representation: Representation::AsBaked,
            baked: Vec::new(),
            reference_job: None,
            reference: None,
            view: View::Live,
            error_image: Framebuffer::default(),
            selected: None,
        };
        state.load(&scene)?;
        Ok(state)
    }

    fn trace_size(&self) -> (u32, u32) {
        let scale = (self.resolution_scale * self.dynamic_scale).clamp(0.05, 1.0);
        let side = |window: u32| ((window as f32 * scale).round() as u32).max(MIN_TRACE_SIDE);
        (side(self.window.0), side(self.window.1))
    }

    /// Opens a scene at once; its caustic volumes load from the cache, or bake, on a
    /// background thread and appear when ready.
    fn load(&mut self, path: &Path) -> Result<()> {
        let (width, height) = self.trace_size();
        let settings = RenderSettings {
            width,
            height,
            caustics: self.runtime.world.resource::<RenderSettings>().caustics,
            ..RenderSettings::default()
        };
        let mut runtime = Runtime::new(settings);
        let description =
            engine::import::import_gltf(path).map_err(|e| anyhow::anyhow!("opening {}: {e}", path.display()))?;
        for warning in &description.warnings {
            tracing::warn!("{}: {warning}", path.display());
        }
        let spawned = runtime.spawn(&description);
        let bake_settings = engine::caustics::BakeSettings::for_model(path)?;
        let to_light = scene_sun_direction(&description);
        let (sender, messages) = std::sync::mpsc::channel();
        let progress = Arc::new(Mutex::new(Vec::new()));
        let model = path.to_owned();
        let bake_description = description.clone();
        let bake_progress = progress.clone();
        let cancel = Arc::new(AtomicBool::new(false));
        let bake_cancel = cancel.clone();
        std::thread::spawn(move || {
            let report = |index: usize, total: usize, p: engine::caustics::BakeProgress| {
                if let Ok(mut objects) = bake_progress.lock() {
                    objects.resize(total, (0, 0));
                    if let Some(slot) = objects.get_mut(index) {
                        *slot = (p.samples_done, p.samples_total);
                    }
                }
            };
            // Send errors mean another scene was opened meanwhile: nothing to do.
            let partial = |volume: PartialVolume| {
                sender.send(BakeMessage::Partial(volume)).ok();
            };
            let baked = engine::caustics::bake_scene_watched(
                &bake_description,
                &model,
                &bake_settings,
                false,
                &report,
                Some((to_light.into(), &partial)),
                Some(&bake_cancel),
            );
            sender.send(BakeMessage::Done(baked.map_err(|e| e.to_string()))).ok();
        });
        // Replacing the pending bake cancels the previous scene's.
        self.pending = Some(PendingBake {
            messages,
            progress,
            spawned,
            cancel,
        });
        self.bake = BakeState::Running(Vec::new());
        self.emitters.clear();
        self.reference = None;
        self.reference_job = None;
        self.view = View::Live;
        self.selected = None;
        self.runtime = runtime;
        self.scene = path.to_owned();
        self.place_camera(&description);
        self.find_sun(&description);
        self.description = description;
        self.update_status();
        Ok(())
    }

    /// Replaces the scene's cameras by the rig's, starting from the scene's view.
    fn place_camera(&mut self, description: &SceneDescription) {
        let camera = description.objects.iter().find_map(|o| match o.kind {
            ObjectKind::Camera(c) => Some((o.world, c)),
            _ => None,
        });
        if let Some((world, camera)) = camera {
            let eye = Vec3::from(world.translation);
            let forward = -Vec3::from(world.matrix3.z_axis).normalize_or(Vec3::Z);
            // Orbit the point where the view meets the ground, or 6 m ahead.
            let distance = if forward.y < -0.05 {
                (eye.y / -forward.y).clamp(0.5, 50.0)
            } else {
                6.0
            };
            self.rig = CameraRig::from_view(eye, forward, distance);
            self.vertical_fov = camera.vertical_fov;
        }
        let world = &mut self.runtime.world;
        let cameras: Vec<Entity> = world.query_filtered::<Entity, With<MainCamera>>().iter(world).collect();
        for entity in cameras {
            world.entity_mut(entity).remove::<MainCamera>();
        }
        self.camera = world
            .spawn((
                self.rig.transform(),
                Camera {
                    vertical_fov: self.vertical_fov,
                },
                MainCamera,
            ))
            .id();
    }

    /// Takes the sun direction from the scene's first light; the demo aims every
    /// light from then on.
    fn find_sun(&mut self, description: &SceneDescription) {
        let world = &mut self.runtime.world;
        let mut lights = world.query_filtered::<(Entity, Option<&ChildOf>), With<DirectionalLight>>();
        self.sun_carriers = lights
            .iter(world)
            .map(|(e, parent)| parent.map_or(e, |p| p.parent()))
            .collect();
        let to_light = scene_sun_direction(description);
        self.sun_azimuth = to_light.x.atan2(to_light.z);
        self.sun_elevation = to_light.y.clamp(-1.0, 1.0).asin();
    }

    /// Direction toward the sun.
    pub fn sun_direction(&self) -> Vec3 {
        let (sin_az, cos_az) = self.sun_azimuth.sin_cos();
        let (sin_el, cos_el) = self.sun_elevation.sin_cos();
        Vec3::new(cos_el * sin_az, sin_el, cos_el * cos_az)
    }

    /// Gives `objects` an emitter reading `volume` (replacing a partial one).
    fn attach(&mut self, objects: &[usize], volume: &Arc<CausticVolume>) {
        let Some(pending) = &self.pending else {
            return;
        };
        for &object in objects {
            if let Some(&entity) = pending.spawned.entities.get(object) {
                let mut emitter = CausticEmitter::new(volume.clone());
                emitter.interpolation = self.interpolation;
                emitter.outside = self.outside;
                self.runtime.world.entity_mut(entity).insert(emitter);
            }
        }
    }

    /// Attaches partial volumes as light samples finish, and the complete ones when
    /// the background bake delivers them.
    fn collect_bake(&mut self) {
        loop {
            let Some(pending) = &self.pending else {
                return;
            };
            let message = match pending.messages.try_recv() {
                Ok(message) => message,
                Err(TryRecvError::Empty) => {
                    if let Ok(progress) = pending.progress.lock() {
                        self.bake = BakeState::Running(progress.clone());
                    }
                    return;
                }
                Err(TryRecvError::Disconnected) => {
                    BakeMessage::Done(Err("the caustic bake stopped unexpectedly".into()))
                }
            };
            match message {
                BakeMessage::Partial(partial) => self.attach(&partial.objects, &partial.volume),
                BakeMessage::Done(result) => {
                    self.finish_bake(result);
                    return;
                }
            }
        }
    }

    fn finish_bake(&mut self, result: Result<Vec<BakedEmitter>, String>) {
        match result {
            Ok(emitters) => {
                for emitter in &emitters {
                    self.attach(&emitter.objects, &emitter.volume);
                }
                self.baked = match &self.pending {
                    Some(pending) => emitters
                        .iter()
                        .map(|e| {
                            let entities = e
                                .objects
                                .iter()
                                .filter_map(|&o| pending.spawned.entities.get(o).copied());
                            (entities.collect(), e.volume.clone())
                        })
                        .collect(),
                    None => Vec::new(),
                };
                self.emitters = emitters
                    .iter()
                    .map(|e| EmitterInfo {
                        objects: e
                            .objects
                            .iter()
                            .map(|&o| self.description.objects[o].name.as_str())
                            .collect::<Vec<_>>()
                            .join(", "),
                        light_samples: e.volume.sample_count(),
                        layout: e.volume.header().layout.summary(),
                        bytes: e.volume.memory_bytes(),
                        representation: Representation::AsBaked.name(),
                    })
                    .collect();
                self.bake = BakeState::Ready;
                self.read_representation(self.representation);
            }
            Err(error) => {
                tracing::error!("caustics unavailable: {error}");
                self.bake = BakeState::Failed(error);
            }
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
            "{name} {}x{}{}{}{}",
            settings.width,
            settings.height,
            if settings.integrator == IntegratorKind::Normals {
                " normals"
            } else {
                ""
            },
            if self.paused { " paused" } else { "" },
            if matches!(self.bake, BakeState::Running(_)) {
                " baking caustics..."
            } else {
                ""
            }
        );
    }

    /// Makes every baked volume's emitters read it in `representation` (those that
    /// cannot take it keep the baked volume, and the panel says why).
    fn read_representation(&mut self, representation: Representation) {
        self.representation = representation;
        for (index, (entities, baked)) in self.baked.iter().enumerate() {
            let started = Instant::now();
            let (volume, label) = match representation.apply(baked) {
                Ok(volume) => {
                    let label = match representation {
                        Representation::AsBaked => representation.name(),
                        _ => format!(
                            "{}, made in {:.2} s",
                            representation.name(),
                            started.elapsed().as_secs_f64()
                        ),
                    };
                    (volume, label)
                }
                Err(why) => (
                    baked.clone(),
                    format!("as baked ({} n/a: {why})", representation.name()),
                ),
            };
            for &entity in entities {
                let mut emitter = CausticEmitter::new(volume.clone());
                emitter.interpolation = self.interpolation;
                emitter.outside = self.outside;
                if let Ok(mut placed) = self.runtime.world.get_entity_mut(entity) {
                    placed.insert(emitter);
                }
            }
            if let Some(info) = self.emitters.get_mut(index) {
                info.bytes = volume.memory_bytes();
                info.representation = label;
            }
        }
    }

    fn for_each_emitter(&mut self, mut change: impl FnMut(&mut CausticEmitter)) {
        let world = &mut self.runtime.world;
        for mut emitter in world.query::<&mut CausticEmitter>().iter_mut(world) {
            change(&mut emitter);
        }
    }

    /// Applies one input.
    pub fn handle(&mut self, input: GameInput) {
        match input {
            GameInput::TogglePause => self.paused = !self.paused,
            GameInput::Step => {
                if self.paused {
                    self.advance(true);
                }
            }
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
            GameInput::Orbit { yaw, pitch } => self.rig.orbit(yaw, pitch),
            GameInput::Look { yaw, pitch } => self.rig.look(yaw, pitch),
            GameInput::Zoom(factor) if factor.is_finite() && factor > 0.0 => self.rig.zoom(factor),
            GameInput::Zoom(_) => {}
            GameInput::Fly { forward, right, up } => self.rig.fly(forward, right, up),
            GameInput::TurnSun { azimuth, elevation } => {
                self.sun_azimuth += azimuth;
                self.sun_elevation = (self.sun_elevation + elevation).clamp(0.05, 1.55);
            }
            GameInput::SetSunOrbit(on) => self.sun_orbits = on,
            GameInput::SetSunSize(radians) if radians.is_finite() => self.sun_size = radians.clamp(0.0, 0.5),
            GameInput::SetSunSize(_) => {}
            GameInput::SetCaustics(on) => self.runtime.settings_mut().caustics = on,
            GameInput::SetRasterizedCameraHits(on) => {
                self.runtime.settings_mut().camera_hits = if on {
                    CameraRayHits::Rasterized
                } else {
                    CameraRayHits::Traced
                }
            }
            GameInput::SetInterpolation(mode) => {
                self.interpolation = mode;
                self.for_each_emitter(|e| e.interpolation = mode);
            }
            GameInput::SetRepresentation(representation) => self.read_representation(representation),
            GameInput::SetOutside(policy) => {
                self.outside = policy;
                self.for_each_emitter(|e| e.outside = policy);
            }
            GameInput::SetResolutionScale(scale) if scale.is_finite() => {
                self.resolution_scale = scale.clamp(0.1, 1.0);
            }
            GameInput::SetResolutionScale(_) => {}
            GameInput::SetTargetFps(target) => {
                self.target_fps = target.filter(|f| f.is_finite() && *f > 0.0);
                self.dynamic_scale = 1.0;
            }
            GameInput::SetThreads(threads) => {
                let threads = threads.clamp(1, 64);
                match thread_pool(threads) {
                    Ok(pool) => {
                        self.pool = pool;
                        self.threads = threads;
                    }
                    Err(error) => tracing::error!("{error:#}"),
                }
            }
            GameInput::Pick { u, v } => self.pick(u, v),
            GameInput::MoveSelected { forward, right, up } => self.move_selected(forward, right, up),
            GameInput::RenderReference => self.start_reference(),
            GameInput::SetView(view) => self.view = view,
        }
        self.update_status();
    }

    /// Selects the specular object seen at `(u, v)` of the last frame.
    fn pick(&mut self, u: f32, v: f32) {
        let scene = self.runtime.world.resource::<RenderScene>();
        let settings = self.runtime.world.resource::<RenderSettings>();
        let aspect = settings.width as f32 / settings.height.max(1) as f32;
        let hit = scene.camera.and_then(|camera| {
            let direction = camera.direction(u.clamp(0.0, 1.0), v.clamp(0.0, 1.0), aspect);
            scene.intersect(camera.origin, direction, f32::INFINITY)
        });
        let picked = hit
            .map(|hit| &scene.instances[hit.instance as usize])
            .filter(|instance| instance.material.is_specular())
            .map(|instance| instance.entity);
        self.selected = picked.map(|entity| {
            let world = &self.runtime.world;
            let carrier = world.get::<ChildOf>(entity).map_or(entity, |p| p.parent());
            let name = world
                .get::<Name>(carrier)
                .map_or_else(|| format!("{carrier:?}"), |n| n.as_str().to_owned());
            (carrier, name)
        });
    }

    /// Moves the selected object relative to the view; it leaves its animation.
    fn move_selected(&mut self, forward: f32, right: f32, up: f32) {
        let Some((entity, _)) = &self.selected else {
            return;
        };
        let (ahead, side) = self.rig.ground_axes();
        let mut object = self.runtime.world.entity_mut(*entity);
        object.remove::<(KeyframeAnimation, Spin, Orbit)>();
        if let Some(mut transform) = object.get_mut::<Transform>() {
            transform.translation += ahead * forward + side * right + Vec3::Y * up;
        }
    }

    /// Whether an object is selected (the fly keys then move it).
    pub fn has_selection(&self) -> bool {
        self.selected.is_some()
    }

    /// The window's client size changed.
    pub fn set_window_size(&mut self, width: u32, height: u32) {
        self.window = (width.max(1), height.max(1));
    }

    /// Renders the current view with the photon map on a background thread.
    fn start_reference(&mut self) {
        let (width, height) = self.trace_size();
        let description = self.description.clone();
        let camera = self.rig.transform();
        let fov = self.vertical_fov;
        let to_light = self.sun_direction();
        let sun_size = self.sun_size;
        let clock = *self.runtime.world.resource::<FrameClock>();
        let (sender, receiver) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut runtime = Runtime::new(RenderSettings {
                width,
                height,
                integrator: IntegratorKind::PhotonMap(PhotonMapSettings {
                    photons_per_light: 2_000_000,
                    radius: 0.03,
                    max_bounces: 8,
                }),
                ..RenderSettings::default()
            });
            runtime.spawn(&description);
            let world = &mut runtime.world;
            let cameras: Vec<Entity> = world.query_filtered::<Entity, With<MainCamera>>().iter(world).collect();
            for entity in cameras {
                world.entity_mut(entity).remove::<MainCamera>();
            }
            world.spawn((camera, Camera { vertical_fov: fov }, MainCamera));
            aim_lights(world, to_light, sun_size);
            // The same pose as the live frame: run_frame advances one step first.
            *world.resource_mut::<FrameClock>() = FrameClock {
                frame: clock.frame.saturating_sub(1),
                time_seconds: clock.time_seconds - f64::from(clock.step_seconds),
                ..clock
            };
            runtime.run_frame();
            sender.send(runtime.framebuffer().clone()).ok();
        });
        self.reference_job = Some(receiver);
    }

    /// Advances the clock by one step (or not, when paused) and traces the frame.
    fn advance(&mut self, step: bool) {
        let start = Instant::now();
        let (width, height) = self.trace_size();
        {
            let mut settings = self.runtime.settings_mut();
            if (settings.width, settings.height) != (width, height) {
                settings.width = width;
                settings.height = height;
            }
        }
        let step_seconds = {
            let mut clock = self.runtime.world.resource_mut::<FrameClock>();
            let normal = clock.step_seconds;
            if !step {
                clock.step_seconds = 0.0;
            }
            normal
        };
        if step && self.sun_orbits {
            self.sun_azimuth += 0.5 * step_seconds;
        }
        let to_light = self.sun_direction();
        aim_lights(&mut self.runtime.world, to_light, self.sun_size);
        let camera = self.rig.transform();
        if let Some(mut transform) = self.runtime.world.get_mut::<Transform>(self.camera) {
            *transform = camera;
        }
        let runtime = &mut self.runtime;
        self.pool.install(|| runtime.run_frame());
        self.runtime.world.resource_mut::<FrameClock>().step_seconds = step_seconds;
        let seconds = start.elapsed().as_secs_f32();
        if self.frame_times.len() == FRAME_HISTORY {
            self.frame_times.pop_front();
        }
        self.frame_times.push_back(seconds);
        if let Some(target) = self.target_fps {
            let budget = 1.0 / target;
            if seconds > 1.05 * budget {
                self.dynamic_scale = (self.dynamic_scale * 0.92).max(0.2);
            } else if seconds < 0.75 * budget {
                self.dynamic_scale = (self.dynamic_scale * 1.04).min(1.0);
            }
        }
    }

    /// True while caustic volumes are loading or baking.
    pub fn baking(&self) -> bool {
        matches!(self.bake, BakeState::Running(_))
    }

    /// Collects background results, advances one fixed step (unless paused) and
    /// traces the frame.
    pub fn tick(&mut self) {
        self.collect_bake();
        if let Some(job) = &self.reference_job
            && let Ok(image) = job.try_recv()
        {
            self.reference = Some(image);
            self.reference_job = None;
        }
        self.advance(!self.paused);
        self.update_status();
    }

    /// The image to show, per the view: the live frame, the reference, or the error.
    pub fn image(&mut self) -> &Framebuffer {
        match (self.view, &self.reference) {
            (View::Reference, Some(reference)) => reference,
            (View::Error, Some(reference)) if same_size(reference, self.runtime.framebuffer()) => {
                self.error_image = error_heat(self.runtime.framebuffer(), reference);
                &self.error_image
            }
            _ => self.runtime.framebuffer(),
        }
    }

    /// One line describing the scene and mode.
    pub fn status(&self) -> &str {
        &self.status
    }

    /// What the panel shows.
    pub fn panel_view(&self) -> PanelView<'_> {
        let settings = self.runtime.world.resource::<RenderSettings>();
        PanelView {
            scene: self
                .scene
                .file_stem()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
            caustics: settings.caustics,
            rasterized_camera_hits: settings.camera_hits == CameraRayHits::Rasterized,
            interpolation: self.interpolation,
            representation: self.representation,
            outside: self.outside,
            resolution_scale: self.resolution_scale,
            trace_size: (settings.width, settings.height),
            target_fps: self.target_fps,
            threads: self.threads,
            paused: self.paused,
            sun_orbits: self.sun_orbits,
            sun_azimuth: self.sun_azimuth,
            sun_elevation: self.sun_elevation,
            sun_size: self.sun_size,
            frame_times: &self.frame_times,
            bake: &self.bake,
            emitters: &self.emitters,
            reference_running: self.reference_job.is_some(),
            has_reference: self.reference.is_some(),
            view: self.view,
            selected: self.selected.as_ref().map(|(_, name)| name.as_str()),
            warnings: &self.description.warnings,
        }
    }
}

/// A read-only snapshot of the state for the panel.
pub struct PanelView<'a> {
    /// Scene name.
    pub scene: String,
    /// Caustics on.
    pub caustics: bool,
    /// Camera rays' first hits by rasterization.
    pub rasterized_camera_hits: bool,
    /// Light-sample interpolation.
    pub interpolation: LightInterpolation,
    /// What the emitters read.
    pub representation: Representation,
    /// Outside-region policy.
    pub outside: OutsidePolicy,
    /// Traced size as a fraction of the window.
    pub resolution_scale: f32,
    /// Traced image size now (dynamic resolution included).
    pub trace_size: (u32, u32),
    /// Frame-rate target of the dynamic resolution.
    pub target_fps: Option<f32>,
    /// Render threads.
    pub threads: usize,
    /// Clock stopped.
    pub paused: bool,
    /// The sun orbits by itself.
    pub sun_orbits: bool,
    /// Sun azimuth (radians).
    pub sun_azimuth: f32,
    /// Sun elevation (radians).
    pub sun_elevation: f32,
    /// Sun angular radius (radians).
    pub sun_size: f32,
    /// Recent frame times (s).
    pub frame_times: &'a VecDeque<f32>,
    /// Bake state.
    pub bake: &'a BakeState,
    /// The scene's volumes.
    pub emitters: &'a [EmitterInfo],
    /// A reference render is running.
    pub reference_running: bool,
    /// A reference image exists.
    pub has_reference: bool,
    /// What the window shows.
    pub view: View,
    /// The selected object's name.
    pub selected: Option<&'a str>,
    /// What the import of the scene warned about.
    pub warnings: &'a [String],
}

/// Direction toward the scene's first light (or the default sun).
fn scene_sun_direction(description: &SceneDescription) -> Vec3 {
    description
        .objects
        .iter()
        .find(|o| matches!(o.kind, ObjectKind::Light(_)))
        .map_or(Vec3::new(0.35, 1.0, 0.25), |o| Vec3::from(o.world.matrix3.z_axis))
        .normalize_or(Vec3::Y)
}

fn same_size(a: &Framebuffer, b: &Framebuffer) -> bool {
    (a.width, a.height) == (b.width, b.height)
}

/// |test - reference| (channel mean) in false colour: black 0, white at 0.2 W/m^2/sr.
fn error_heat(test: &Framebuffer, reference: &Framebuffer) -> Framebuffer {
    let pixels = test
        .pixels
        .iter()
        .zip(&reference.pixels)
        .map(|(a, b)| {
            let t = ((*a - *b).abs().element_sum() / 3.0 / 0.2).clamp(0.0, 1.0);
            let channel = |start: f32| ((t - start) * 3.0).clamp(0.0, 1.0);
            Vec3::new(channel(0.0), channel(1.0 / 3.0), channel(2.0 / 3.0))
        })
        .collect();
    Framebuffer {
        width: test.width,
        height: test.height,
        pixels,
        frame: test.frame,
    }
}

/// Aims every directional light (through its root carrier) toward `to_light` and
/// gives it the angular radius `size` (radians).
fn aim_lights(world: &mut World, to_light: Vec3, size: f32) {
    let rotation = Transform::looking_at(to_light, Vec3::ZERO, Vec3::Y).rotation;
    let mut lights = world.query_filtered::<(Entity, Option<&ChildOf>), With<DirectionalLight>>();
    let (lights, carriers): (Vec<Entity>, Vec<Entity>) = lights
        .iter(world)
        .map(|(e, parent)| (e, parent.map_or(e, |p| p.parent())))
        .unzip();
    for light in lights {
        world
            .entity_mut(light)
            .insert(engine::scene::SunDisk { angular_radius: size });
    }
    for entity in carriers {
        if let Some(mut transform) = world.get_mut::<Transform>(entity) {
            transform.rotation = rotation;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean(image: &Framebuffer) -> f32 {
        image.pixels.iter().map(|p| p.element_sum()).sum::<f32>() / (3 * image.pixels.len()) as f32
    }

    /// The state driven by input alone, headless: the camera moves the image, the sun
    /// moves the shadow, the mode reaches the emitters, pause holds the clock, and
    /// the caustics arrive from the background bake.
    #[test]
    fn input_drives_the_game_headless() {
        let mut state = GameState::new(Some(assets_dir().join("sphere.glb")), 96, 96).expect("open the sphere");
        let started = Instant::now();
        while matches!(state.bake, BakeState::Running(_)) {
            assert!(started.elapsed().as_secs() < 600, "the bake did not finish");
            state.tick();
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(matches!(state.bake, BakeState::Ready), "{:?}", state.bake);
        assert_eq!(state.emitters.len(), 1, "one volume for the glass sphere");
        state.tick();
        let first = state.runtime.framebuffer().clone();
        assert_eq!((first.width, first.height), (48, 48), "half the window by default");

        // Click the ball (the scene camera looks at its middle) and move it: it leaves
        // its place, and the emitter's region moves with it.
        state.handle(GameInput::Pick { u: 0.5, v: 0.5 });
        let (ball, _) = state.selected.clone().expect("the glass ball is under the centre");
        let before = state.runtime.world.get::<Transform>(ball).expect("placed").translation;
        state.handle(GameInput::MoveSelected {
            forward: 0.0,
            right: 0.5,
            up: 0.0,
        });
        state.tick();
        let after = state.runtime.world.get::<Transform>(ball).expect("placed").translation;
        assert!((after - before).length() > 0.49, "moved from {before} to {after}");
        let centre = state.runtime.world.resource::<RenderScene>().caustics[0]
            .region()
            .map(|(c, _)| c);
        assert!(
            centre.is_some_and(|c| (Vec3::from(c) - after).length() < 1.2),
            "the emitter's region follows the ball"
        );
        state.handle(GameInput::Pick { u: 0.5, v: 0.02 });
        assert!(state.selected.is_none(), "the sky selects nothing");

        state.handle(GameInput::Orbit { yaw: 0.8, pitch: 0.2 });
        state.tick();
        assert!(
            state.runtime.framebuffer().pixels != first.pixels,
            "orbiting changes the view"
        );

        state.handle(GameInput::SetSunOrbit(false));
        state.tick();
        let before_sun = state.runtime.framebuffer().clone();
        state.handle(GameInput::TurnSun {
            azimuth: 1.5,
            elevation: -0.3,
        });
        state.tick();
        assert!(
            state.runtime.framebuffer().pixels != before_sun.pixels,
            "moving the sun moves the light"
        );

        state.handle(GameInput::SetInterpolation(LightInterpolation::Nearest));
        let world = &mut state.runtime.world;
        let modes: Vec<LightInterpolation> = world
            .query::<&CausticEmitter>()
            .iter(world)
            .map(|e| e.interpolation)
            .collect();
        assert_eq!(modes, vec![LightInterpolation::Nearest]);

        // The representation switch: 8-bit in memory, then SH (not for the sphere's one
        // symmetric sample: it keeps the baked volume and says why), then as baked.
        let baked_bytes = state.emitters[0].bytes;
        state.handle(GameInput::SetRepresentation(Representation::EightBit));
        state.tick();
        assert!(
            state.emitters[0].bytes * 3 < baked_bytes,
            "{} of {baked_bytes} bytes",
            state.emitters[0].bytes
        );
        assert!(
            state.emitters[0].representation.starts_with("8-bit"),
            "{}",
            state.emitters[0].representation
        );
        state.handle(GameInput::SetRepresentation(Representation::Harmonics(5)));
        assert!(
            state.emitters[0].representation.contains("n/a"),
            "{}",
            state.emitters[0].representation
        );
        assert_eq!(state.emitters[0].bytes, baked_bytes);
        state.handle(GameInput::SetRepresentation(Representation::AsBaked));
        let world = &mut state.runtime.world;
        assert!(
            world
                .query::<&CausticEmitter>()
                .iter(world)
                .all(|e| e.interpolation == LightInterpolation::Nearest)
        );

        state.handle(GameInput::SetCaustics(false));
        state.tick();
        let dark = mean(state.runtime.framebuffer());
        state.handle(GameInput::SetCaustics(true));
        state.tick();
        assert!(mean(state.runtime.framebuffer()) > dark, "caustics add light");

        // Camera hits traced or rasterized: the same frame.
        state.handle(GameInput::TogglePause);
        state.handle(GameInput::SetRasterizedCameraHits(false));
        state.tick();
        let traced = state.runtime.framebuffer().pixels.clone();
        assert!(!state.panel_view().rasterized_camera_hits);
        state.handle(GameInput::SetRasterizedCameraHits(true));
        state.tick();
        assert_eq!(
            state.runtime.framebuffer().pixels,
            traced,
            "rasterized camera hits change the image"
        );
        state.handle(GameInput::TogglePause);

        state.handle(GameInput::TogglePause);
        let clock = state.runtime.world.resource::<FrameClock>().time_seconds;
        state.tick();
        state.tick();
        assert_eq!(
            state.runtime.world.resource::<FrameClock>().time_seconds,
            clock,
            "paused"
        );
        state.handle(GameInput::Step);
        assert!(
            state.runtime.world.resource::<FrameClock>().time_seconds > clock,
            "one step"
        );

        state.handle(GameInput::SetResolutionScale(1.0));
        state.tick();
        assert_eq!(state.runtime.framebuffer().width, 96);
    }
}
