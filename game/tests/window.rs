//! The real demo window under Xvfb: it opens, runs frames and saves an image that shows
//! the scene and the egui panel. Skipped, with a message, where `xvfb-run` is not installed.

use std::path::Path;
use std::process::Command;

#[test]
fn demo_window_runs_frames_and_saves_a_screenshot_under_xvfb() {
    if Command::new("xvfb-run").arg("--help").output().is_err() {
        eprintln!("skipped: xvfb-run is not installed (apt-get install xvfb xauth)");
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let shot = dir.path().join("shot.png");
    let output = Command::new("xvfb-run")
        .args([
            "-a",
            "-s",
            "-screen 0 1280x800x24",
            env!("CARGO_BIN_EXE_game"),
            "play",
            "--frames",
            "3",
            "--screenshot",
        ])
        .arg(&shot)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("run xvfb-run");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "the demo failed under Xvfb: {stderr}");
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&shot).expect("screenshot saved"),
    ));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut pixels = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut pixels).expect("decode");
    let pixels = &pixels[..info.buffer_size()];
    let (width, height) = (info.width as usize, info.height as usize);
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
