//! The real demo window under Xvfb: it opens, runs frames and saves an image that shows
//! the scene, the egui panel, and the caustic where the headless renderer puts it.
//! Skipped, with a message, where `xvfb-run` is not installed.

use std::path::Path;
use std::process::Command;

fn xvfb_missing() -> bool {
    let missing = Command::new("xvfb-run").arg("--help").output().is_err();
    if missing {
        eprintln!("skipped: xvfb-run is not installed (apt-get install xvfb xauth)");
    }
    missing
}

/// Runs the game binary with `args` from the workspace root (under Xvfb when asked).
fn run_game(under_xvfb: bool, args: &[&str], out: &Path) {
    let mut command = if under_xvfb {
        let mut c = Command::new("xvfb-run");
        c.args(["-a", "-s", "-screen 0 1280x800x24", env!("CARGO_BIN_EXE_game")]);
        c
    } else {
        Command::new(env!("CARGO_BIN_EXE_game"))
    };
    let output = command
        .args(args)
        .arg(out)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("run the game");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "game {args:?} failed: {stderr}");
}

/// An 8-bit RGB PNG: (width, height, pixels).
fn read_rgb(path: &Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).expect("image saved")));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut pixels = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut pixels).expect("decode");
    pixels.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, pixels)
}

/// Pixels at least 30 levels brighter (channel mean) in `on` than in `off`: their
/// count and centroid.
fn brighter(on: &[u8], off: &[u8], width: usize) -> (usize, f64, f64) {
    let (mut count, mut sx, mut sy) = (0, 0.0, 0.0);
    for (i, (a, b)) in on.chunks_exact(3).zip(off.chunks_exact(3)).enumerate() {
        let mean = |p: &[u8]| p.iter().map(|&c| f64::from(c)).sum::<f64>() / 3.0;
        if mean(a) - mean(b) >= 30.0 {
            count += 1;
            sx += (i % width) as f64;
            sy += (i / width) as f64;
        }
    }
    (count, sx / count.max(1) as f64, sy / count.max(1) as f64)
}

#[test]
fn demo_window_runs_frames_and_saves_a_screenshot_under_xvfb() {
    if xvfb_missing() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let shot = dir.path().join("shot.png");
    run_game(true, &["play", "--frames", "3", "--screenshot"], &shot);
    let (width, height, pixels) = read_rgb(&shot);
    // The window opens at 960x720 logical pixels; the sphere scene fills its middle.
    assert!(width >= 400 && height >= 300, "window image {width}x{height}");
    let at = |x: usize, y: usize| -> [u8; 3] {
        let i = 3 * (y * width + x);
        [pixels[i], pixels[i + 1], pixels[i + 2]]
    };
    let distinct: std::collections::HashSet<[u8; 3]> = (0..height)
        .step_by(7)
        .flat_map(|y| (0..width).step_by(7).map(move |x| (x, y)))
        .map(|(x, y)| at(x, y))
        .collect();
    assert!(
        distinct.len() > 20,
        "the screenshot is nearly uniform ({} colours): blank window?",
        distinct.len()
    );
    // The lit checkered floor fills the bottom rows: bright, not black.
    let floor = at(width / 2, height - 5);
    assert!(
        floor.iter().all(|&c| c > 120),
        "bottom of the window should show the lit floor, got {floor:?}"
    );
    // The egui panel covers the top left: its grey window fill (r = g = b, dark),
    // where the scene would show the blue-grey sky.
    let panel = at(100, 150);
    assert!(
        panel[0] == panel[1] && panel[1] == panel[2] && panel[0] < 60,
        "the panel should be drawn at the top left, got {panel:?}"
    );
}

/// The window, paused at the scene's own sun, with caustics on and off: the pixels the
/// caustic brightens are where `game render` of the same view puts them (the window
/// traces at half its size and shows the image doubled).
#[test]
fn the_window_shows_the_caustic_where_the_renderer_puts_it() {
    if xvfb_missing() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let path = |name: &str| dir.path().join(name);
    for switch in ["on", "off"] {
        let args = [
            "play",
            "--paused",
            "--caustics",
            switch,
            "--frames",
            "2",
            "--screenshot",
        ];
        run_game(true, &args, &path(&format!("window_{switch}.png")));
    }
    let (width, height, window_on) = read_rgb(&path("window_on.png"));
    let (_, _, window_off) = read_rgb(&path("window_off.png"));
    let (trace_width, trace_height) = ((width / 2).to_string(), (height / 2).to_string());
    for switch in ["on", "off"] {
        let args = [
            "render",
            "assets/sphere.glb",
            "--width",
            &trace_width,
            "--height",
            &trace_height,
            "--caustics",
            switch,
            "--out",
        ];
        run_game(false, &args, &path(&format!("render_{switch}.png")));
    }
    let (render_width, _, render_on) = read_rgb(&path("render_on.png"));
    let (_, _, render_off) = read_rgb(&path("render_off.png"));
    let (expected, ex, ey) = brighter(&render_on, &render_off, render_width);
    let (seen, sx, sy) = brighter(&window_on, &window_off, width);
    assert!(expected > 500, "the rendered caustic covers only {expected} pixels");
    let ratio = seen as f64 / (4 * expected) as f64;
    assert!(
        (0.7..1.5).contains(&ratio),
        "the window brightens {seen} pixels, the render {expected} (x4 doubled): ratio {ratio:.2}"
    );
    let offset = (sx - 2.0 * ex).hypot(sy - 2.0 * ey);
    assert!(
        offset < 25.0,
        "the caustic is at ({sx:.0}, {sy:.0}) in the window, ({:.0}, {:.0}) in the doubled render",
        2.0 * ex,
        2.0 * ey
    );
}

/// The same demo on a Wayland compositor (weston's headless backend, no X server):
/// it opens, runs frames and saves a screenshot of the scene. Skipped, with a message,
/// where `weston` is not installed.
#[test]
fn demo_window_runs_under_wayland() {
    use std::os::unix::fs::PermissionsExt;
    if Command::new("weston").arg("--version").output().is_err() {
        eprintln!("skipped: weston is not installed (apt-get install weston)");
        return;
    }
    let runtime_dir = tempfile::tempdir().expect("temp dir");
    std::fs::set_permissions(runtime_dir.path(), std::fs::Permissions::from_mode(0o700)).expect("chmod");
    let socket = "caustics-wayland-test";
    let mut weston = Command::new("weston")
        .args(["--backend=headless-backend.so", "--width=1280", "--height=800"])
        .arg(format!("--socket={socket}"))
        .env("XDG_RUNTIME_DIR", runtime_dir.path())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start weston");
    let ready = (0..100).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(100));
        runtime_dir.path().join(socket).exists()
    });
    let shot = runtime_dir.path().join("wayland.png");
    let output = ready.then(|| {
        Command::new(env!("CARGO_BIN_EXE_game"))
            .args(["play", "--paused", "--frames", "3", "--screenshot"])
            .arg(&shot)
            .env("XDG_RUNTIME_DIR", runtime_dir.path())
            .env("WAYLAND_DISPLAY", socket)
            .env_remove("DISPLAY")
            .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
            .output()
            .expect("run the game")
    });
    weston.kill().ok();
    weston.wait().ok();
    let output = output.expect("weston did not create its socket within 10 s");
    assert!(
        output.status.success(),
        "the demo failed under Wayland: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let (width, height, pixels) = read_rgb(&shot);
    assert!(width >= 400 && height >= 300, "window image {width}x{height}");
    let distinct: std::collections::HashSet<&[u8]> = pixels.chunks_exact(3).step_by(49).collect();
    assert!(
        distinct.len() > 20,
        "nearly uniform ({} colours): blank window?",
        distinct.len()
    );
    let floor = &pixels[3 * ((height - 5) * width + width / 2)..][..3];
    assert!(
        floor.iter().all(|&c| c > 120),
        "the lit floor should fill the bottom rows, got {floor:?}"
    );
}
