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
    let out = dir.path().join("out.png").to_string_lossy().into_owned();
    assert_clean_failure(
        &game(&["render", &junk, "--caustics", "off", "--out", &out]),
        "junk.glb",
    );
    assert_clean_failure(&game(&["inspect", "no/such/file.glb"]), "no/such/file.glb");
}

#[test]
fn out_of_range_arguments_are_refused_with_the_valid_range() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out.png").to_string_lossy().into_owned();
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
        &game(&["render", "assets/sphere.glb", "--light-dir", "0,0,0", "--out", &out]),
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

/// A small scene as `scene.gltf` and `scene.bin` in `dir`: a floor, a red square that
/// slides from x = -1 to 1 over its 1 s animation, a sun and two cameras (0 looks
/// from the side, 1 straight down). `floor_scale` scales the floor's node.
fn animated_scene(dir: &Path, floor_scale: f32) -> PathBuf {
    let mut bin = Vec::new();
    for p in [
        [-1.0f32, 0.0, -1.0],
        [1.0, 0.0, -1.0],
        [1.0, 0.0, 1.0],
        [-1.0, 0.0, 1.0],
    ] {
        bin.extend(p.iter().flat_map(|c| c.to_le_bytes()));
    }
    bin.extend([0u16, 2, 1, 0, 3, 2].iter().flat_map(|i| i.to_le_bytes()));
    bin.extend([0.0f32, 1.0].iter().flat_map(|t| t.to_le_bytes()));
    for p in [[-1.0f32, 0.3, 0.0], [1.0, 0.3, 0.0]] {
        bin.extend(p.iter().flat_map(|c| c.to_le_bytes()));
    }
    assert_eq!(bin.len(), 92);
    std::fs::write(dir.join("scene.bin"), &bin).expect("write the buffer");
    let down = [
        -std::f32::consts::FRAC_1_SQRT_2,
        0.0,
        0.0,
        std::f32::consts::FRAC_1_SQRT_2,
    ];
    let document = serde_json::json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 3.0}]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2, 3, 4]}],
        "nodes": [
            {"name": "floor", "mesh": 0, "scale": [floor_scale, 1.0, floor_scale]},
            {"name": "square", "mesh": 1, "translation": [-1.0, 0.3, 0.0], "scale": [0.4, 1.0, 0.4]},
            {"name": "side", "camera": 0, "translation": [0.0, 1.5, 5.0]},
            {"name": "top", "camera": 0, "translation": [0.0, 6.0, 0.0], "rotation": down},
            {"name": "sun", "rotation": down, "extensions": {"KHR_lights_punctual": {"light": 0}}}
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]},
            {"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 1}]}
        ],
        "materials": [
            {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0}},
            {"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.1, 0.1, 1.0], "metallicFactor": 0.0}}
        ],
        "animations": [{
            "samplers": [{"input": 2, "output": 3}],
            "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}}]
        }],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0]},
            {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]},
            {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12},
            {"buffer": 0, "byteOffset": 60, "byteLength": 8},
            {"buffer": 0, "byteOffset": 68, "byteLength": 24}
        ],
        "buffers": [{"byteLength": 92, "uri": "scene.bin"}]
    });
    let path = dir.join("scene.gltf");
    std::fs::write(&path, document.to_string()).expect("write the document");
    path
}

fn hash(path: &Path) -> String {
    blake3::hash(&std::fs::read(path).expect("read the output"))
        .to_hex()
        .to_string()
}

fn path_arg(path: &Path) -> String {
    path.to_string_lossy().into_owned()
}

/// `render` on the animated scene, tiny and without caustics, plus `extra`.
fn render_small(scene: &Path, extra: &[&str]) -> Output {
    let scene = path_arg(scene);
    let mut args = vec!["render", &scene, "--width", "24", "--height", "16", "--caustics", "off"];
    args.extend_from_slice(extra);
    game(&args)
}

fn assert_success(output: &Output) {
    assert!(
        output.status.success(),
        "failed ({:?}): {}",
        output.status.code(),
        text(&output.stderr)
    );
    assert!(!text(&output.stderr).contains("panicked"), "{}", text(&output.stderr));
}

/// A usage error: exit 2, naming `mentions`, no panic.
fn assert_usage_error(output: &Output, mentions: &str) {
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "expected exit 2, stderr: {stderr}");
    assert!(stderr.contains(mentions), "stderr should name {mentions:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "the binary panicked: {stderr}");
}

#[test]
fn out_picks_the_format_by_extension_and_refuses_others() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = animated_scene(dir.path(), 3.0);
    let out = |name: &str| dir.path().join(name);
    for name in ["a.png", "a.exr", "a.pfm", "b.EXR"] {
        assert_success(&render_small(&scene, &["--out", &path_arg(&out(name))]));
    }
    let magic = |name: &str| std::fs::read(out(name)).expect("written")[..4].to_vec();
    assert_eq!(&magic("a.png")[1..4], b"PNG");
    assert_eq!(magic("a.exr"), [0x76, 0x2f, 0x31, 0x01], "OpenEXR magic");
    assert_eq!(magic("b.EXR"), [0x76, 0x2f, 0x31, 0x01], "any case");
    assert_eq!(&magic("a.pfm")[..2], b"PF");
    // An EXR and a PFM of the same render hold the same radiance.
    let same = game(&["compare", &path_arg(&out("a.exr")), &path_arg(&out("a.pfm")), "--json"]);
    assert_success(&same);
    let json: serde_json::Value = serde_json::from_slice(&same.stdout).expect("compare --json is JSON");
    assert_eq!(json["whole_image"]["rmse"], 0.0, "{json}");
    assert_eq!(json["whole_image"]["pixels"], 24 * 16, "{json}");
    // Unknown extensions, for --out and --hdr, before anything renders.
    for (flag, name) in [("--out", "a.jpg"), ("--out", "noextension"), ("--hdr", "a.png")] {
        let output = render_small(&scene, &[flag, &path_arg(&out(name))]);
        assert_usage_error(&output, flag);
    }
    assert!(!out("a.jpg").exists());
}

#[test]
fn compare_refuses_unreadable_inputs_naming_them() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = animated_scene(dir.path(), 3.0);
    let exr = dir.path().join("a.exr");
    assert_success(&render_small(&scene, &["--out", &path_arg(&exr)]));
    let png = dir.path().join("a.png");
    assert_success(&render_small(&scene, &["--out", &path_arg(&png)]));
    let truncated = dir.path().join("cut.exr");
    std::fs::write(&truncated, &std::fs::read(&exr).expect("exr")[..40]).expect("write");
    let exr = path_arg(&exr);
    for bad in [path_arg(&png), path_arg(&truncated), "no/such.exr".to_owned()] {
        assert_clean_failure(&game(&["compare", &bad, &exr]), &bad);
        assert_clean_failure(&game(&["compare", &exr, &bad]), &bad);
        assert_clean_failure(&game(&["compare", &exr, &exr, "--mask", &bad]), "--mask");
    }
    let other_size = path_arg(&dir.path().join("small.exr"));
    let scene = path_arg(&scene);
    let args = [
        "render",
        &scene,
        "--width",
        "8",
        "--height",
        "16",
        "--caustics",
        "off",
        "--out",
        &other_size,
    ];
    assert_success(&game(&args));
    assert_clean_failure(&game(&["compare", &other_size, &exr]), "is 8x16");
}

#[test]
fn spp_rounds_to_a_square_with_a_warning_and_threads_do_not_change_the_image() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = animated_scene(dir.path(), 3.0);
    let out = |name: &str| path_arg(&dir.path().join(name));
    let rounded = render_small(&scene, &["--spp", "5", "--out", &out("spp5.pfm"), "--threads", "1"]);
    assert_success(&rounded);
    assert!(
        text(&rounded.stderr).contains("--spp 5 is not a square: rendering 4 samples per pixel"),
        "{}",
        text(&rounded.stderr)
    );
    let square = render_small(&scene, &["--spp", "4", "--out", &out("spp4.pfm"), "--threads", "2"]);
    assert_success(&square);
    assert!(
        !text(&square.stderr).contains("not a square"),
        "{}",
        text(&square.stderr)
    );
    assert_success(&render_small(
        &scene,
        &["--samples-per-axis", "2", "--out", &out("axis2.pfm"), "--threads", "2"],
    ));
    let hashes = ["spp5.pfm", "spp4.pfm", "axis2.pfm"].map(|name| hash(&dir.path().join(name)));
    assert!(hashes.iter().all(|h| *h == hashes[0]), "{hashes:?}");
    assert_usage_error(
        &render_small(&scene, &["--spp", "4", "--samples-per-axis", "2"]),
        "--samples-per-axis",
    );
    assert_usage_error(&render_small(&scene, &["--spp", "0"]), "--spp");
    assert_usage_error(&render_small(&scene, &["--threads", "0"]), "--threads");
}

#[test]
fn verbosity_flags_and_rust_log_filter_the_log() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = animated_scene(dir.path(), 3.0);
    let out = path_arg(&dir.path().join("a.png"));
    // --spp 2 warns; -qq and RUST_LOG=error hide warnings, -q does not.
    let args = ["--spp", "2", "--out", out.as_str()];
    let stderr = |extra: &[&str], rust_log: Option<&str>| {
        let scene = path_arg(&scene);
        let mut command = Command::new(env!("CARGO_BIN_EXE_game"));
        command
            .args(["render", &scene, "--width", "8", "--height", "8", "--caustics", "off"])
            .args(args)
            .args(extra);
        match rust_log {
            Some(filter) => command.env("RUST_LOG", filter),
            None => command.env_remove("RUST_LOG"),
        };
        let output = command.output().expect("run the game binary");
        (output.status.code(), text(&output.stderr))
    };
    let warned = |(code, stderr): (Option<i32>, String)| {
        assert_eq!(code, Some(0), "{stderr}");
        stderr.contains("warning: --spp 2 is not a square")
    };
    assert!(warned(stderr(&[], None)));
    assert!(warned(stderr(&["-q"], None)));
    assert!(!warned(stderr(&["-qq"], None)));
    assert!(!warned(stderr(&[], Some("error"))));
    assert!(warned(stderr(&["-v"], Some("error"))), "-v wins over RUST_LOG");
    let (code, message) = stderr(&[], Some("game=loudest"));
    assert_eq!(code, Some(2), "{message}");
    assert!(message.contains("error: RUST_LOG"), "{message}");
    assert_usage_error(&render_small(&scene, &["-v", "-q"]), "--quiet");
}

#[test]
fn time_poses_the_animation_and_refuses_times_past_its_end() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = animated_scene(dir.path(), 3.0);
    let out = |name: &str| path_arg(&dir.path().join(name));
    for (name, time) in [("t0.pfm", "0"), ("t05.pfm", "0.5"), ("t1.pfm", "1")] {
        assert_success(&render_small(
            &scene,
            &["--camera", "1", "--time", time, "--out", &out(name)],
        ));
    }
    let [t0, t05, t1] = ["t0.pfm", "t05.pfm", "t1.pfm"].map(|name| hash(&dir.path().join(name)));
    assert_ne!(t0, t05, "the square moves");
    assert_ne!(t05, t1, "the square moves");
    // Past the 1 s end: refused, or wrapped around with --loop (1.5 s shows 0.5 s).
    assert_clean_failure(
        &render_small(&scene, &["--time", "1.5", "--out", &out("x.png")]),
        "--time 1.5",
    );
    assert_clean_failure(
        &render_small(&scene, &["--time", "-1", "--out", &out("x.png")]),
        "--time must be",
    );
    assert_success(&render_small(
        &scene,
        &["--camera", "1", "--time", "1.5", "--loop", "--out", &out("t15.pfm")],
    ));
    assert_eq!(hash(&dir.path().join("t15.pfm")), t05);
}

#[test]
fn frames_write_a_numbered_sequence_matching_single_renders() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = animated_scene(dir.path(), 3.0);
    let out = |name: &str| path_arg(&dir.path().join(name));
    let sequence = render_small(
        &scene,
        &[
            "--camera",
            "1",
            "--frames",
            "2..4",
            "--fps",
            "4",
            "--out",
            &out("new/f_{:04}.png"),
            "--hdr",
            &out("f{}.exr"),
        ],
    );
    assert_success(&sequence);
    for frame in 2..=4 {
        assert!(
            dir.path().join(format!("new/f_{frame:04}.png")).is_file(),
            "frame {frame}"
        );
        assert!(dir.path().join(format!("f{frame}.exr")).is_file(), "frame {frame}");
    }
    assert!(!dir.path().join("new/f_0001.png").exists());
    assert_success(&render_small(
        &scene,
        &["--camera", "1", "--time", "0.75", "--out", &out("t.exr")],
    ));
    assert_eq!(
        hash(&dir.path().join("f3.exr")),
        hash(&dir.path().join("t.exr")),
        "frame 3 at 4 fps is the image at 0.75 s"
    );
    assert_ne!(hash(&dir.path().join("f2.exr")), hash(&dir.path().join("f3.exr")));
    // No placeholder, a placeholder without --frames, past the end without --loop.
    assert_clean_failure(
        &render_small(&scene, &["--frames", "0..2", "--out", &out("still.png")]),
        "--out",
    );
    assert_clean_failure(
        &render_small(
            &scene,
            &["--frames", "0..2", "--out", &out("f{}.png"), "--hdr", &out("still.exr")],
        ),
        "--hdr",
    );
    assert_clean_failure(&render_small(&scene, &["--out", &out("f{}.png")]), "needs --frames");
    let past = render_small(&scene, &["--frames", "0..5", "--fps", "4", "--out", &out("p{}.png")]);
    assert_clean_failure(&past, "--frames 0..5: frame 5 is at 1.250 s");
    assert!(
        text(&past.stderr).contains("its last frame is 4"),
        "{}",
        text(&past.stderr)
    );
    assert!(!dir.path().join("p0.png").exists(), "refused before rendering");
    assert_success(&render_small(
        &scene,
        &["--frames", "4..5", "--fps", "4", "--loop", "--out", &out("p{}.png")],
    ));
    assert_usage_error(&render_small(&scene, &["--frames", "3..1"]), "--frames");
    assert_usage_error(&render_small(&scene, &["--fps", "4"]), "--frames");
    assert_usage_error(&render_small(&scene, &["--frames", "1", "--time", "1"]), "--time");
}

#[test]
fn camera_picks_among_the_files_cameras() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = animated_scene(dir.path(), 3.0);
    let out = |name: &str| path_arg(&dir.path().join(name));
    assert_success(&render_small(&scene, &["--out", &out("c0.pfm")]));
    assert_success(&render_small(&scene, &["--camera", "0", "--out", &out("c00.pfm")]));
    assert_success(&render_small(&scene, &["--camera", "1", "--out", &out("c1.pfm")]));
    let [c0, c00, c1] = ["c0.pfm", "c00.pfm", "c1.pfm"].map(|name| hash(&dir.path().join(name)));
    assert_eq!(c0, c00, "camera 0 is the default");
    assert_ne!(c0, c1, "camera 1 looks elsewhere");
    assert_clean_failure(
        &render_small(&scene, &["--camera", "2", "--out", &out("c2.png")]),
        "--camera 2: ",
    );
    let output = render_small(&scene, &["--camera", "2", "--out", &out("c2.png")]);
    assert!(
        text(&output.stderr).contains("has 2 camera(s), numbered 0 to 1"),
        "{}",
        text(&output.stderr)
    );
    assert_clean_failure(
        &game(&[
            "render",
            "assets/cube.glb",
            "--camera",
            "1",
            "--caustics",
            "off",
            "--out",
            &out("c.png"),
        ]),
        "has 1 camera(s)",
    );
}

#[test]
fn scenes_whose_bounds_overflow_are_refused_naming_the_node() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = path_arg(&animated_scene(dir.path(), 1e30));
    let output = game(&["inspect", &scene]);
    assert_clean_failure(&output, "node 0: places mesh 0 primitive 0 at coordinates up to 1e30 m");
    assert!(
        text(&output.stderr).contains("beyond the 1e12 m"),
        "{}",
        text(&output.stderr)
    );
    assert_clean_failure(
        &game(&[
            "render",
            &scene,
            "--caustics",
            "off",
            "--out",
            &path_arg(&dir.path().join("a.png")),
        ]),
        "node 0: places mesh 0",
    );
    assert_usage_error(
        &render_small(Path::new(&scene), &["--camera-pos", "1e30,0,0"]),
        "--camera-pos",
    );
}

#[test]
fn inspect_json_describes_the_scene() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = path_arg(&animated_scene(dir.path(), 3.0));
    let output = game(&["inspect", &scene, "--json"]);
    assert_success(&output);
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).expect("inspect --json is JSON");
    assert_eq!(json["cameras"].as_array().map(Vec::len), Some(2), "{json}");
    assert_eq!(json["cameras"][1]["name"], "top camera", "{json}");
    assert_eq!(json["animation_seconds"], 1.0, "{json}");
    assert_eq!(json["instanced_triangles"], 4, "{json}");
    assert_eq!(json["materials"][1]["kind"], "diffuse", "{json}");
    assert!(json["warnings"].as_array().is_some_and(Vec::is_empty), "{json}");
    let text_output = game(&["inspect", &scene]);
    assert!(
        text(&text_output.stdout).contains("cameras (2, for render --camera): 0 = side camera, 1 = top camera"),
        "{}",
        text(&text_output.stdout)
    );
}

/// A copy of `asset` in `dir` with a bake small enough for a test.
fn with_tiny_bake(dir: &Path, asset: &str) -> PathBuf {
    let model = dir.join(asset);
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets").join(asset),
        &model,
    )
    .expect("copy");
    let sidecar = "photons_per_sample = 2000\n[light_samples]\nkind = \"geodesic\"\nlevel = 0\nplacement = \"vertices\"\n[layout]\nkind = \"grid\"\nresolution = 8\n";
    std::fs::write(dir.join(format!("{asset}.bake.toml")), sidecar).expect("write the sidecar");
    model
}

#[test]
fn bake_and_benches_print_json() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = path_arg(&with_tiny_bake(dir.path(), "cube.glb"));
    let json = |args: &[&str]| -> serde_json::Value {
        let output = game(args);
        assert_success(&output);
        serde_json::from_slice(&output.stdout)
            .unwrap_or_else(|e| panic!("{args:?} --json: {e}: {}", text(&output.stdout)))
    };
    let bake = json(&["bake", &model, "--json", "-q"]);
    assert_eq!(bake["light_samples"], 12, "{bake}");
    assert_eq!(bake["volumes"][0]["outcome"], "baked", "{bake}");
    let again = json(&["bake", &model, "--json"]);
    assert_eq!(again["volumes"][0]["outcome"], "cache hit", "{again}");
    assert!(again["volumes"][0]["seconds_per_sample"].is_null(), "{again}");
    let small = ["--width", "16", "--height", "16", "--runs", "1", "--json"];
    let frame = json(&[&["bench", "frame", model.as_str()][..], &small].concat());
    assert_eq!(frame["scenes"].as_array().map(Vec::len), Some(2), "off and on: {frame}");
    assert_eq!(frame["scenes"][1]["caustics"], true, "{frame}");
    assert!(frame["scenes"][1]["caustic_overhead"].is_number(), "{frame}");
    let rays = json(&[&["bench", "rays", model.as_str()][..], &small].concat());
    assert!(rays["scenes"][0]["primary_packets"].is_number(), "{rays}");
}

/// docs/cli.md quotes each subcommand's `--help`: the first `text` block after the
/// heading `## game NAME` (or `### game bench NAME`), and `game --help` before them.
#[test]
fn the_documented_help_texts_are_the_binarys() {
    let docs = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/cli.md"))
        .expect("read docs/cli.md");
    let mut command: Option<Vec<String>> = Some(Vec::new());
    let mut lines = docs.lines();
    let mut checked = 0;
    while let Some(line) = lines.next() {
        if let Some(name) = line.strip_prefix("## game ").or_else(|| line.strip_prefix("### game ")) {
            command = Some(name.split_whitespace().map(str::to_owned).collect());
        }
        if line != "```text" {
            continue;
        }
        let block: Vec<&str> = lines.by_ref().take_while(|l| *l != "```").collect();
        let Some(args) = command.take() else {
            continue;
        };
        let mut args: Vec<&str> = args.iter().map(String::as_str).collect();
        args.push("--help");
        let output = game(&args);
        assert_success(&output);
        let help = text(&output.stdout);
        let help: Vec<&str> = help.trim_end().lines().map(str::trim_end).collect();
        assert_eq!(
            block,
            help,
            "docs/cli.md's block for `game {}` differs from the binary's",
            args.join(" ")
        );
        checked += 1;
    }
    assert!(checked >= 15, "only {checked} help blocks found");
}
