//! The demo window: winit 0.30 + softbuffer 0.4. The handler owns only the window and
//! its surface; the game state (the engine's world and schedule) knows nothing of the
//! window and is the same one the CLI and the tests drive.

mod game_state;
mod present;

use std::num::NonZeroU32;
use std::rc::Rc;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use winit::application::ApplicationHandler;
use winit::dpi::LogicalSize;
use winit::event::{ElementState, KeyEvent, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use crate::cli::PlayArgs;
pub use game_state::{GameInput, GameState};

/// Runs the demo until the window closes (or `--frames` have run).
pub fn run(args: &PlayArgs) -> Result<()> {
    let state = GameState::new(args.scene.clone())?;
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
        error: None,
        last_present: Instant::now(),
        frames_left: args.frames,
        screenshot: args.screenshot.clone(),
        pixels: Vec::new(),
    };
    event_loop.run_app(&mut app).context("the event loop failed")?;
    match app.error {
        Some(error) => Err(error),
        None => Ok(()),
    }
}

type Surface = softbuffer::Surface<Rc<Window>, Rc<Window>>;

struct App {
    state: GameState,
    window: Option<Rc<Window>>,
    surface: Option<Surface>,
    error: Option<anyhow::Error>,
    last_present: Instant,
    frames_left: Option<u64>,
    screenshot: Option<std::path::PathBuf>,
    /// The last presented window image, 0x00RRGGBB.
    pixels: Vec<u32>,
}

impl App {
    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let attributes = Window::default_attributes()
            .with_title("caustics")
            .with_inner_size(LogicalSize::new(720.0, 720.0));
        let window = Rc::new(event_loop.create_window(attributes)?);
        let context = softbuffer::Context::new(window.clone()).map_err(|e| anyhow!("softbuffer context: {e}"))?;
        let surface = Surface::new(&context, window.clone()).map_err(|e| anyhow!("softbuffer surface: {e}"))?;
        self.window = Some(window);
        self.surface = Some(surface);
        Ok(())
    }

    fn redraw(&mut self) -> Result<()> {
        let (Some(window), Some(surface)) = (&self.window, &mut self.surface) else {
            return Ok(());
        };
        self.state.tick();
        let size = window.inner_size();
        let (Some(width), Some(height)) = (NonZeroU32::new(size.width), NonZeroU32::new(size.height)) else {
            return Ok(());
        };
        surface
            .resize(width, height)
            .map_err(|e| anyhow!("resizing the surface: {e}"))?;
        let mut buffer = surface.buffer_mut().map_err(|e| anyhow!("surface buffer: {e}"))?;
        present::blit(self.state.framebuffer(), &mut buffer, size.width, size.height);
        self.pixels.clear();
        self.pixels.extend_from_slice(&buffer);
        buffer.present().map_err(|e| anyhow!("presenting: {e}"))?;
        let frame_ms = self.last_present.elapsed().as_secs_f64() * 1e3;
        self.last_present = Instant::now();
        window.set_title(&format!("caustics - {} - {frame_ms:.0} ms/frame", self.state.status()));
        if let Some(left) = self.frames_left.as_mut() {
            *left -= 1;
            if *left == 0 {
                if let Some(path) = &self.screenshot {
                    present::save_png(path, &self.pixels, size.width, size.height)?;
                    println!("saved {}", path.display());
                }
                return Err(Finished.into());
            }
        }
        Ok(())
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
            WindowEvent::KeyboardInput {
                event:
                    KeyEvent {
                        logical_key,
                        state: ElementState::Pressed,
                        ..
                    },
                ..
            } => match logical_key {
                Key::Named(NamedKey::Escape) => event_loop.exit(),
                Key::Named(NamedKey::Space) => self.state.handle(GameInput::TogglePause),
                Key::Character(c) => match c.as_str() {
                    "n" => self.state.handle(GameInput::ToggleNormals),
                    digit => {
                        if let Some(index) = digit.parse::<usize>().ok().and_then(|d| d.checked_sub(1)) {
                            self.state.handle(GameInput::SelectScene(index));
                        }
                    }
                },
                _ => {}
            },
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(window) = &self.window {
            window.request_redraw();
        }
    }
}
