//! Bit-identical outputs through the real binary: a bake, a render with the baked
//! caustics and a photon-map render, hashed with BLAKE3 on 1 and 2 threads and across runs must match. Seeds
//! come from photon and pixel indices, never from the clock or the thread schedule.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A copy of the sphere scene with a small geodesic bake (42 light samples).
fn scene_in(dir: &Path) -> PathBuf {
    let model = dir.join("ball.glb");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/sphere.glb"),
        &model,
    )
    .expect("copy the asset");
    let sidecar = "photons_per_sample = 20000\n[light_samples]\nkind = \"geodesic\"\nlevel = 1\nplacement = \"vertices\"\n[layout]\nkind = \"grid\"\nresolution = 24\n";
    std::fs::write(dir.join("ball.glb.bake.toml"), sidecar).expect("write the sidecar");
    model
}

fn run(threads: u32, args: &[&str]) {
    let output = Command::new(env!("CARGO_BIN_EXE_game"))
        .env("RAYON_NUM_THREADS", threads.to_string())
        .args(args)
        .output()
        .expect("run the game binary");
    assert!(
        output.status.success(),
        "game {args:?} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

fn hash(path: &Path) -> String {
    blake3::hash(&std::fs::read(path).expect("read the output"))
        .to_hex()
        .to_string()
}

#[test]
fn bakes_and_renders_hash_the_same_on_1_and_2_threads_and_across_runs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = scene_in(dir.path());
    let model_arg = model.to_str().expect("utf-8 path");
    let volume_hash = |threads: u32| {
        run(threads, &["bake", model_arg, "--force"]);
        let volumes: Vec<PathBuf> = std::fs::read_dir(dir.path().join(".baked"))
            .expect("the cache folder")
            .flatten()
            .map(|e| e.path())
            .collect();
        assert_eq!(volumes.len(), 1, "{volumes:?}");
        hash(&volumes[0])
    };
    let bakes = [volume_hash(1), volume_hash(2), volume_hash(2)];
    println!("bake hashes (1, 2, 2 threads): {bakes:?}");
    assert!(bakes.iter().all(|h| *h == bakes[0]), "bakes differ: {bakes:?}");

    let render_hash = |threads: u32, run_index: u32, integrator: &str| {
        let png = dir.path().join(format!("{integrator}-{threads}-{run_index}.png"));
        let pfm = dir.path().join(format!("{integrator}-{threads}-{run_index}.pfm"));
        run(
            threads,
            &[
                "render",
                model_arg,
                "--width",
                "96",
                "--height",
                "72",
                "--light-dir",
                "0.6,1,0.3",
                "--out",
                png.to_str().expect("utf-8"),
                "--hdr",
                pfm.to_str().expect("utf-8"),
                "--integrator",
                integrator,
                "--photons",
                "200000",
            ],
        );
        (hash(&png), hash(&pfm))
    };
    for integrator in ["whitted", "photonmap"] {
        let renders = [
            render_hash(1, 0, integrator),
            render_hash(2, 0, integrator),
            render_hash(2, 1, integrator),
        ];
        println!("{integrator} render hashes (png, pfm) on 1, 2, 2 threads: {renders:?}");
        assert!(
            renders.iter().all(|h| *h == renders[0]),
            "{integrator} renders differ: {renders:?}"
        );
    }
}
