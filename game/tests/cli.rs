//! The headless CLI as a user runs it: exit codes, outputs, and clear errors (never a
//! panic) on bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn game(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_game"))
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("run the game binary")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn assert_clean_failure(output: &Output, mentions: &str) {
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "expected exit 1, stderr: {stderr}");
    assert!(
        stderr.contains("error:") && stderr.contains(mentions),
        "stderr should name {mentions:?}: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "the binary panicked: {stderr}");
}

#[test]
fn inspect_lists_meshes_materials_and_caustic_casters() {
    let output = game(&["inspect", "assets/sphere.glb"]);
    let stdout = text(&output.stdout);
    assert!(output.status.success(), "inspect failed: {}", text(&output.stderr));
    assert!(stdout.contains("20480 triangles"), "{stdout}");
    assert!(stdout.contains("dielectric, IOR 1.5"), "{stdout}");
    assert!(stdout.contains("caustic casters (1)"), "{stdout}");
    assert!(stdout.contains("directional light, 3 W/m^2"), "{stdout}");
}

#[test]
fn inspect_and_render_refuse_bad_files_with_exit_1() {
    let dir = tempfile::tempdir().expect("temp dir");
    let junk = dir.path().join("junk.glb");
    std::fs::write(&junk, b"glTF\x02\0\0\0\x10\0\0\0garbage").expect("write junk");
    let junk = junk.to_string_lossy().into_owned();
    assert_clean_failure(&game(&["inspect", &junk]), "junk.glb");
    assert_clean_failure(
        &game(&["render", &junk, "--caustics", "off", "--out", "/dev/null"]),
        "junk.glb",
    );
    assert_clean_failure(&game(&["inspect", "no/such/file.glb"]), "no/such/file.glb");
}

#[test]
fn out_of_range_arguments_are_refused_with_the_valid_range() {
    let output = game(&["render", "assets/sphere.glb", "--width", "0"]);
    assert_eq!(output.status.code(), Some(2), "clap usage error");
    assert!(text(&output.stderr).contains("1..=16384"), "{}", text(&output.stderr));
    let output = game(&["render", "assets/sphere.glb", "--light-dir", "1,2"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        text(&output.stderr).contains("three comma-separated numbers"),
        "{}",
        text(&output.stderr)
    );
    assert_clean_failure(
        &game(&[
            "render",
            "assets/sphere.glb",
            "--light-dir",
            "0,0,0",
            "--out",
            "/dev/null",
        ]),
        "zero vector",
    );
}

#[test]
fn render_writes_png_pfm_and_exr() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = |name: &str| -> PathBuf { dir.path().join(name) };
    for hdr in ["img.pfm", "img.exr"] {
        let output = game(&[
            "render",
            "assets/cube.glb",
            "--width",
            "40",
            "--height",
            "30",
            "--light-dir",
            "-0.3,1,0.2",
            "--camera-pos",
            "0,2,5",
            "--caustics",
            "off",
            "--out",
            &out("img.png").to_string_lossy(),
            "--hdr",
            &out(hdr).to_string_lossy(),
        ]);
        assert!(output.status.success(), "render failed: {}", text(&output.stderr));
        assert!(out(hdr).metadata().expect("hdr written").len() > 40 * 30 * 3);
    }
    let png = std::fs::read(out("img.png")).expect("png written");
    assert_eq!(&png[1..4], b"PNG");
    let pfm_path = out("img.pfm").to_string_lossy().into_owned();
    let same = game(&["compare", &pfm_path, &pfm_path, "--mask", &pfm_path]);
    assert!(same.status.success(), "compare failed: {}", text(&same.stderr));
    assert!(
        text(&same.stdout).contains("whole image: 1200 pixels, RMSE 0.00000"),
        "{}",
        text(&same.stdout)
    );
    assert_clean_failure(&game(&["compare", "no/such.pfm", &pfm_path]), "no/such.pfm");
    let pfm = std::fs::read(out("img.pfm")).expect("pfm written");
    let header = b"PF\n40 30\n-1.0\n";
    assert_eq!(&pfm[..header.len()], header);
    assert_eq!(pfm.len(), header.len() + 40 * 30 * 3 * 4);
}
