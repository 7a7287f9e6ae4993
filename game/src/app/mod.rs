//! The demo window: winit 0.30 + softbuffer 0.4, with the egui panel drawn over the
//! traced image by `egui_software_backend`. The handler owns only the window, its
//! surface and the egui plumbing, and turns events into [`GameInput`]s; the game
//! state (the engine's world and schedule) knows nothing of the window and is the same
//! one the tests drive.

mod camera_rig;
mod game_state;
mod panel;
mod present;
mod representation;

use std::collections::HashSet;
use std::num::NonZeroU32;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use egui_software_backend::{BufferMutRef, ColorFieldOrder, EguiSoftwareRender};
use winit::application::ApplicationHandler;
use winit::dpi::LogicalSize;
use winit::event::{DeviceEvent, DeviceId, ElementState, KeyEvent, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, KeyCode, NamedKey, PhysicalKey};
use winit::window::{CursorGrabMode, Window, WindowId};

use crate::cli::{PlayArgs, ReadArg};
pub use game_state::{GameInput, GameState};
use representation::Representation;

/// Initial window size (logical pixels).
const WINDOW_SIZE: (u32, u32) = (960, 720);
/// Radians per pixel of mouse drag or mouse look.
const TURN_PER_PIXEL: f32 = 0.006;
/// Fly speed (m/s) and sun-key speed (rad/s).
const FLY_SPEED: f32 = 2.5;
const SUN_KEY_SPEED: f32 = 0.8;

/// Runs the demo until the window closes (or `--frames` have run).
pub fn run(args: &PlayArgs) -> Result<()> {
    let mut state = GameState::new(args.scene.clone(), WINDOW_SIZE.0, WINDOW_SIZE.1)?;
    if args.paused {
        state.handle(GameInput::TogglePause);
    }
    state.handle(GameInput::SetCaustics(args.caustics == crate::cli::Switch::On));
    let [
        as_baked,
        eight_bit,
        bricks,
        wavelets,
        harmonics,
        components,
        shell_harmonics,
    ] = Representation::CHOICES;
    state.handle(GameInput::SetRepresentation(match args.read {
        ReadArg::AsBaked => as_baked,
        ReadArg::EightBit => eight_bit,
        ReadArg::Bricks => bricks,
        ReadArg::Wavelets => wavelets,
        ReadArg::Sh5 => harmonics,
        ReadArg::Pca16 => components,
        ReadArg::ShellSh11 => shell_harmonics,
    }));
    let event_loop = EventLoop::new().map_err(|e| {
        anyhow!(
            "cannot open a window: {e}.\nThe demo needs a display (X11 or Wayland). Without one, use the headless CLI, \
             e.g. `cargo run --release -p game -- render assets/sphere.glb --out sphere.png` (see `game --help`)"
        )
    })?;
    let mut app = App {
        state,
        window: None,
        surface: None,
        egui: None,
        error: None,
        last_frame: Instant::now(),
        frames_left: args.frames,
        screenshot: args.screenshot.clone(),
        screenshots_taken: 0,
        held_keys: HashSet::new(),
        dragging: None,
        drag_distance: 0.0,
        last_cursor: None,
        mouse_look: false,
    };
    event_loop.run_app(&mut app).context("the event loop failed")?;
    match app.error {
        Some(error) => Err(error),
        None => Ok(()),
    }
}

type Surface = softbuffer::Surface<Rc<Window>, Rc<Window>>;

/// egui's context, its winit input state and the software renderer.
struct Egui {
    context: egui::Context,
    input: egui_winit::State,
    renderer: EguiSoftwareRender,
}

struct App {
    state: GameState,
    window: Option<Rc<Window>>,
    surface: Option<Surface>,
    egui: Option<Egui>,
    error: Option<anyhow::Error>,
    last_frame: Instant,
    frames_left: Option<u64>,
    screenshot: Option<PathBuf>,
    screenshots_taken: u32,
    held_keys: HashSet<KeyCode>,
    /// The mouse button held over the image (not over the panel), and how far the
    /// cursor has moved since it was pressed (a click selects; a drag turns).
    dragging: Option<MouseButton>,
    drag_distance: f64,
    last_cursor: Option<(f64, f64)>,
    /// Tab: the cursor is captured and mouse motion turns the view.
    mouse_look: bool,
}

impl App {
    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let attributes = Window::default_attributes()
            .with_title("caustics")
            .with_inner_size(LogicalSize::new(WINDOW_SIZE.0 as f64, WINDOW_SIZE.1 as f64));
        let window = Rc::new(event_loop.create_window(attributes)?);
        let context = softbuffer::Context::new(window.clone()).map_err(|e| anyhow!("softbuffer context: {e}"))?;
        let surface = Surface::new(&context, window.clone()).map_err(|e| anyhow!("softbuffer surface: {e}"))?;
        let egui_context = egui::Context::default();
        let input = egui_winit::State::new(
            egui_context.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            None,
        );
        self.egui = Some(Egui {
            context: egui_context,
            input,
            renderer: EguiSoftwareRender::new(ColorFieldOrder::Bgra),
        });
        self.window = Some(window);
        self.surface = Some(surface);
        Ok(())
    }

    /// Keys held this frame move the camera and the sun by speed x frame time.
    fn apply_held_keys(&mut self, seconds: f32) {
        let held = |key: KeyCode| if self.held_keys.contains(&key) { 1.0 } else { 0.0 };
        let forward = held(KeyCode::KeyW) - held(KeyCode::KeyS);
        let right = held(KeyCode::KeyD) - held(KeyCode::KeyA);
        let up = held(KeyCode::KeyE) - held(KeyCode::KeyQ);
        if forward != 0.0 || right != 0.0 || up != 0.0 {
            let step = FLY_SPEED * seconds;
            let (forward, right, up) = (forward * step, right * step, up * step);
            // With an object selected the keys move it, else the camera.
            self.state.handle(if self.state.has_selection() {
                GameInput::MoveSelected { forward, right, up }
            } else {
                GameInput::Fly { forward, right, up }
            });
        }
        let azimuth = held(KeyCode::ArrowRight) - held(KeyCode::ArrowLeft);
        let elevation = held(KeyCode::ArrowUp) - held(KeyCode::ArrowDown);
        if azimuth != 0.0 || elevation != 0.0 {
            self.state.handle(GameInput::TurnSun {
                azimuth: azimuth * SUN_KEY_SPEED * seconds,
                elevation: elevation * SUN_KEY_SPEED * seconds,
            });
        }
    }

    fn redraw(&mut self) -> Result<()> {
        let (Some(window), Some(egui)) = (&self.window, &mut self.egui) else {
            return Ok(());
        };
        let size = window.inner_size();
        let (Some(width), Some(height)) = (NonZeroU32::new(size.width), NonZeroU32::new(size.height)) else {
            return Ok(());
        };
        let seconds = self.last_frame.elapsed().as_secs_f32().min(0.25);
        self.last_frame = Instant::now();

        // The panel first: its inputs apply to this frame.
        let raw_input = egui.input.take_egui_input(window);
        let view = self.state.panel_view();
        let mut inputs = Vec::new();
        let output = egui.context.run_ui(raw_input, |ui| inputs = panel::panel(ui, &view));
        drop(view);
        egui.input.handle_platform_output(window, output.platform_output);
        let primitives = egui.context.tessellate(output.shapes, output.pixels_per_point);
        for input in inputs {
            self.state.handle(input);
        }
        self.apply_held_keys(seconds);
        self.state.set_window_size(size.width, size.height);
        self.state.tick();

        let (Some(window), Some(surface), Some(egui)) = (&self.window, &mut self.surface, &mut self.egui) else {
            return Ok(());
        };
        surface
            .resize(width, height)
            .map_err(|e| anyhow!("resizing the surface: {e}"))?;
        let mut buffer = surface.buffer_mut().map_err(|e| anyhow!("surface buffer: {e}"))?;
        present::blit(self.state.image(), &mut buffer, size.width, size.height);
        let mut target = BufferMutRef::new(
            bytemuck::cast_slice_mut(&mut buffer),
            size.width as usize,
            size.height as usize,
        );
        egui.renderer.render(
            &mut target,
            &primitives,
            &output.textures_delta,
            output.pixels_per_point,
        );
        let shot_requested = self.held_keys.remove(&KeyCode::KeyP);
        let shot_pixels = (shot_requested || self.frames_left == Some(1)).then(|| buffer.to_vec());
        buffer.present().map_err(|e| anyhow!("presenting: {e}"))?;
        window.set_title(&format!("caustics - {}", self.state.status()));
        if shot_requested && let Some(pixels) = &shot_pixels {
            self.screenshots_taken += 1;
            let path = PathBuf::from(format!("screenshot-{}.png", self.screenshots_taken));
            present::save_png(&path, pixels, size.width, size.height)?;
            tracing::info!("saved {}", path.display());
        }
        // `--frames` counts from when the caustic volumes are in.
        if let Some(left) = self.frames_left.as_mut()
            && !self.state.baking()
        {
            *left -= 1;
            if *left == 0 {
                if let (Some(path), Some(pixels)) = (&self.screenshot, &shot_pixels) {
                    present::save_png(path, pixels, size.width, size.height)?;
                    println!("saved {}", path.display());
                }
                return Err(Finished.into());
            }
        }
        Ok(())
    }

    fn set_mouse_look(&mut self, on: bool) {
        self.mouse_look = on;
        if let Some(window) = &self.window {
            let grab = if on {
                CursorGrabMode::Locked
            } else {
                CursorGrabMode::None
            };
            // X11 cannot lock the cursor, only confine it; either is fine for look.
            if window.set_cursor_grab(grab).is_err() && on {
                window.set_cursor_grab(CursorGrabMode::Confined).ok();
            }
            window.set_cursor_visible(!on);
        }
    }

    fn key(&mut self, event_loop: &ActiveEventLoop, event: &KeyEvent) {
        if let PhysicalKey::Code(code) = event.physical_key {
            match event.state {
                ElementState::Pressed => {
                    self.held_keys.insert(code);
                }
                // P stays in the set until the frame saves the screenshot.
                ElementState::Released if code != KeyCode::KeyP => {
                    self.held_keys.remove(&code);
                }
                ElementState::Released => {}
            }
        }
        if event.state != ElementState::Pressed || event.repeat {
            return;
        }
        match &event.logical_key {
            Key::Named(NamedKey::Escape) if self.mouse_look => self.set_mouse_look(false),
            Key::Named(NamedKey::Escape) => event_loop.exit(),
            Key::Named(NamedKey::Tab) => self.set_mouse_look(!self.mouse_look),
            Key::Named(NamedKey::Space) => self.state.handle(GameInput::TogglePause),
            Key::Character(c) => match c.as_str() {
                "n" => self.state.handle(GameInput::ToggleNormals),
                "." => self.state.handle(GameInput::Step),
                digit => {
                    if let Some(index) = digit.parse::<usize>().ok().and_then(|d| d.checked_sub(1)) {
                        self.state.handle(GameInput::SelectScene(index));
                    }
                }
            },
            _ => {}
        }
    }
}

/// Raised to end the loop after `--frames`.
#[derive(Debug)]
struct Finished;

impl std::fmt::Display for Finished {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("finished the requested frames")
    }
}

impl std::error::Error for Finished {}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_none()
            && let Err(error) = self.open(event_loop)
        {
            self.error = Some(error);
            event_loop.exit();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let egui_wants = match (&self.window, &mut self.egui) {
            (Some(window), Some(egui)) => {
                let response = egui.input.on_window_event(window, &event);
                response.consumed
            }
            _ => false,
        };
        let (pointer_over_panel, typing) = self.egui.as_ref().map_or((false, false), |e| {
            (e.context.is_pointer_over_egui(), e.context.egui_wants_keyboard_input())
        });
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::RedrawRequested => {
                if let Err(error) = self.redraw() {
                    if !error.is::<Finished>() {
                        self.error = Some(error);
                    }
                    event_loop.exit();
                }
            }
            WindowEvent::KeyboardInput { event, .. } if !typing => self.key(event_loop, &event),
            WindowEvent::MouseInput { state, button, .. } => match state {
                ElementState::Pressed if !pointer_over_panel && !egui_wants => {
                    self.dragging = Some(button);
                    self.drag_distance = 0.0;
                }
                ElementState::Released => {
                    let clicked = self.dragging == Some(MouseButton::Left) && self.drag_distance < 4.0;
                    if let (true, Some(window), Some((x, y))) = (clicked, &self.window, self.last_cursor) {
                        let size = window.inner_size();
                        self.state.handle(GameInput::Pick {
                            u: (x / f64::from(size.width.max(1))) as f32,
                            v: (y / f64::from(size.height.max(1))) as f32,
                        });
                    }
                    self.dragging = None;
                }
                ElementState::Pressed => {}
            },
            WindowEvent::CursorMoved { position, .. } => {
                if let (Some(button), Some((x, y))) = (self.dragging, self.last_cursor) {
                    let (dx, dy) = ((position.x - x) as f32, (position.y - y) as f32);
                    self.drag_distance += f64::from(dx.abs() + dy.abs());
                    let input = match button {
                        MouseButton::Right => GameInput::TurnSun {
                            azimuth: dx * TURN_PER_PIXEL,
                            elevation: -dy * TURN_PER_PIXEL,
                        },
                        _ => GameInput::Orbit {
                            yaw: -dx * TURN_PER_PIXEL,
                            pitch: dy * TURN_PER_PIXEL,
                        },
                    };
                    self.state.handle(input);
                }
                self.last_cursor = Some((position.x, position.y));
            }
            WindowEvent::MouseWheel { delta, .. } if !pointer_over_panel => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.state.handle(GameInput::Zoom(0.9f32.powf(lines)));
            }
            _ => {}
        }
    }

    fn device_event(&mut self, _event_loop: &ActiveEventLoop, _device: DeviceId, event: DeviceEvent) {
        if let (true, DeviceEvent::MouseMotion { delta: (dx, dy) }) = (self.mouse_look, event) {
            self.state.handle(GameInput::Look {
                yaw: -dx as f32 * TURN_PER_PIXEL,
                pitch: -dy as f32 * TURN_PER_PIXEL,
            });
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(window) = &self.window {
            window.request_redraw();
        }
    }
}
