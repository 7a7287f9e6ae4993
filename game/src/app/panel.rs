//! The egui panel over the traced image: scene picker and import warnings, caustic
//! switches, light, resolution and threads, the frame-time graph, the scene's volumes
//! and bake progress, and the photon-map reference. It reads a [`PanelView`] and returns the
//! [`GameInput`]s the player asked for; it changes nothing itself.

use egui::{Color32, Ui};
use engine::caustics::{LightInterpolation, OutsidePolicy};

use super::game_state::{BakeState, GameInput, PanelView, SCENES, View};
use super::representation::Representation;

/// Draws the panel; returns what the player changed.
pub fn panel(ui: &mut Ui, view: &PanelView) -> Vec<GameInput> {
    let mut inputs = Vec::new();
    egui::Window::new("caustics")
        .default_pos([8.0, 8.0])
        .default_width(250.0)
        .resizable(false)
        .show(ui.ctx(), |ui| {
            scene_section(ui, view, &mut inputs);
            ui.separator();
            caustics_section(ui, view, &mut inputs);
            ui.separator();
            light_section(ui, view, &mut inputs);
            ui.separator();
            performance_section(ui, view, &mut inputs);
            ui.separator();
            reference_section(ui, view, &mut inputs);
            ui.separator();
            match view.selected {
                Some(name) => ui.label(format!(
                    "selected: {name} (WASD/QE move it; click empty space to release)"
                )),
                None => ui.small("click a glass or metal object to select it"),
            };
            ui.small("drag: orbit | right-drag or arrows: sun | wheel: zoom");
            ui.small("WASD/QE: fly | Tab: mouse look | Space: pause | . step | P: screenshot");
        });
    inputs
}

fn scene_section(ui: &mut Ui, view: &PanelView, inputs: &mut Vec<GameInput>) {
    ui.horizontal(|ui| {
        ui.label("scene");
        egui::ComboBox::from_id_salt("scene")
            .selected_text(view.scene.as_str())
            .show_ui(ui, |ui| {
                for (index, name) in SCENES.iter().enumerate() {
                    if ui.selectable_label(view.scene == *name, *name).clicked() {
                        inputs.push(GameInput::SelectScene(index));
                    }
                }
            });
        let pause = if view.paused { "resume" } else { "pause" };
        if ui.button(pause).clicked() {
            inputs.push(GameInput::TogglePause);
        }
        if ui.add_enabled(view.paused, egui::Button::new("step")).clicked() {
            inputs.push(GameInput::Step);
        }
    });
    if !view.warnings.is_empty() {
        ui.collapsing(format!("import warnings ({})", view.warnings.len()), |ui| {
            for warning in view.warnings {
                ui.small(warning);
            }
        });
    }
}

fn caustics_section(ui: &mut Ui, view: &PanelView, inputs: &mut Vec<GameInput>) {
    let mut caustics = view.caustics;
    if ui.checkbox(&mut caustics, "caustics").changed() {
        inputs.push(GameInput::SetCaustics(caustics));
    }
    ui.horizontal(|ui| {
        for (mode, name) in [
            (LightInterpolation::Nearest, "nearest"),
            (LightInterpolation::Blend, "blend"),
            (LightInterpolation::Aligned, "aligned"),
        ] {
            if ui.radio(view.interpolation == mode, name).clicked() {
                inputs.push(GameInput::SetInterpolation(mode));
            }
        }
    });
    // A drop-down, so that the panel stays narrow and leaves the image visible.
    egui::ComboBox::from_label("representation read")
        .selected_text(view.representation.name())
        .show_ui(ui, |ui| {
            for representation in Representation::CHOICES {
                if ui
                    .selectable_label(view.representation == representation, representation.name())
                    .clicked()
                {
                    inputs.push(GameInput::SetRepresentation(representation));
                }
            }
        });
    ui.horizontal(|ui| {
        ui.label("outside");
        let fade = OutsidePolicy::Fade { margin: 0.1 };
        if ui.radio(view.outside == OutsidePolicy::Clamp, "clamp").clicked() {
            inputs.push(GameInput::SetOutside(OutsidePolicy::Clamp));
        }
        if ui.radio(view.outside == fade, "fade 10%").clicked() {
            inputs.push(GameInput::SetOutside(fade));
        }
    });
    match view.bake {
        BakeState::Running(objects) => {
            ui.label("baking caustics (the window stays live):");
            for (index, (done, total)) in objects.iter().enumerate() {
                let fraction = if *total > 0 { *done as f32 / *total as f32 } else { 0.0 };
                ui.add(
                    egui::ProgressBar::new(fraction)
                        .text(format!("object {}: {done}/{total} light samples", index + 1)),
                );
            }
        }
        BakeState::Failed(error) => {
            ui.colored_label(Color32::LIGHT_RED, format!("no caustics: {error}"));
        }
        BakeState::Ready => {
            for emitter in view.emitters {
                ui.small(format!(
                    "{}: {} light samples, {}, {}, {:.1} MB",
                    emitter.objects,
                    emitter.light_samples,
                    emitter.layout,
                    emitter.representation,
                    emitter.bytes as f64 / 1e6
                ));
            }
        }
    }
}

fn light_section(ui: &mut Ui, view: &PanelView, inputs: &mut Vec<GameInput>) {
    let mut orbits = view.sun_orbits;
    if ui.checkbox(&mut orbits, "sun orbits").changed() {
        inputs.push(GameInput::SetSunOrbit(orbits));
    }
    let mut azimuth = view.sun_azimuth.to_degrees().rem_euclid(360.0);
    if ui
        .add(egui::Slider::new(&mut azimuth, 0.0..=360.0).text("sun azimuth"))
        .changed()
    {
        inputs.push(GameInput::TurnSun {
            azimuth: azimuth.to_radians() - view.sun_azimuth.rem_euclid(std::f32::consts::TAU),
            elevation: 0.0,
        });
    }
    let mut size = view.sun_size.to_degrees();
    if ui
        .add(egui::Slider::new(&mut size, 0.0..=10.0).text("sun radius (deg)"))
        .changed()
    {
        inputs.push(GameInput::SetSunSize(size.to_radians()));
    }
    let mut elevation = view.sun_elevation.to_degrees();
    if ui
        .add(egui::Slider::new(&mut elevation, 3.0..=89.0).text("sun elevation"))
        .changed()
    {
        inputs.push(GameInput::TurnSun {
            azimuth: 0.0,
            elevation: elevation.to_radians() - view.sun_elevation,
        });
    }
}

fn performance_section(ui: &mut Ui, view: &PanelView, inputs: &mut Vec<GameInput>) {
    let mut scale = view.resolution_scale;
    if ui
        .add(egui::Slider::new(&mut scale, 0.1..=1.0).text("resolution"))
        .changed()
    {
        inputs.push(GameInput::SetResolutionScale(scale));
    }
    ui.horizontal(|ui| {
        let mut dynamic = view.target_fps.is_some();
        if ui.checkbox(&mut dynamic, "hold").changed() {
            inputs.push(GameInput::SetTargetFps(dynamic.then_some(30.0)));
        }
        let mut target = view.target_fps.unwrap_or(30.0);
        if ui
            .add_enabled(dynamic, egui::Slider::new(&mut target, 5.0..=120.0).text("fps"))
            .changed()
        {
            inputs.push(GameInput::SetTargetFps(Some(target)));
        }
    });
    let mut rasterized = view.rasterized_camera_hits;
    if ui
        .checkbox(&mut rasterized, "rasterize camera rays")
        .on_hover_text("first hits by rasterization, the rest traced; the image is the same")
        .changed()
    {
        inputs.push(GameInput::SetRasterizedCameraHits(rasterized));
    }
    let cores = std::thread::available_parallelism().map_or(2, usize::from);
    let mut threads = view.threads;
    if ui
        .add(egui::Slider::new(&mut threads, 1..=cores.max(2)).text("threads"))
        .changed()
    {
        inputs.push(GameInput::SetThreads(threads));
    }
    let times: Vec<f32> = view.frame_times.iter().copied().collect();
    let mut sorted = times.clone();
    sorted.sort_by(f32::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    ui.label(format!(
        "{}x{} traced, {:.1} ms median, {:.1} fps",
        view.trace_size.0,
        view.trace_size.1,
        median * 1e3,
        if median > 0.0 { 1.0 / median } else { 0.0 }
    ));
    frame_graph(ui, &times);
}

/// Frame times as a line over the last frames, with the 33 ms (30 fps) level marked.
fn frame_graph(ui: &mut Ui, times: &[f32]) {
    let (response, painter) = ui.allocate_painter(egui::vec2(ui.available_width(), 48.0), egui::Sense::hover());
    let rect = response.rect;
    painter.rect_filled(rect, 2.0, Color32::from_gray(24));
    let top = times.iter().copied().fold(1.0 / 30.0, f32::max) * 1.2;
    let y = |t: f32| rect.bottom() - (t / top) * rect.height();
    painter.hline(rect.x_range(), y(1.0 / 30.0), (1.0, Color32::from_rgb(90, 90, 40)));
    let n = times.len().max(2) - 1;
    let points: Vec<egui::Pos2> = times
        .iter()
        .enumerate()
        .map(|(i, &t)| egui::pos2(rect.left() + rect.width() * i as f32 / n as f32, y(t)))
        .collect();
    painter.add(egui::Shape::line(points, (1.5, Color32::LIGHT_GREEN)));
}

fn reference_section(ui: &mut Ui, view: &PanelView, inputs: &mut Vec<GameInput>) {
    ui.horizontal(|ui| {
        let label = if view.reference_running {
            "rendering reference..."
        } else {
            "render reference"
        };
        if ui
            .add_enabled(!view.reference_running, egui::Button::new(label))
            .clicked()
        {
            inputs.push(GameInput::RenderReference);
        }
    });
    ui.add_enabled_ui(view.has_reference, |ui| {
        ui.horizontal(|ui| {
            for (option, name) in [
                (View::Live, "live"),
                (View::Reference, "photon map"),
                (View::Error, "error"),
            ] {
                if ui.radio(view.view == option, name).clicked() {
                    inputs.push(GameInput::SetView(option));
                }
            }
        });
    });
}
