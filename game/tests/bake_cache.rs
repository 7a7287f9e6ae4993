//! The bake cache under abuse, through the real binary: a bake killed with SIGKILL
//! part-way leaves the old complete file (or nothing), never a partial one, and the
//! next run bakes cleanly; two processes baking the same asset at once leave one valid
//! file and no temporary files.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A copy of the sphere scene with a sidecar slow enough to be killed mid-bake.
fn scene_in(dir: &Path, photons: u32) -> PathBuf {
    let model = dir.join("ball.glb");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/sphere.glb"),
        &model,
    )
    .expect("copy the asset");
    let sidecar = format!(
        "photons_per_sample = {photons}\n[light_samples]\nkind = \"geodesic\"\nlevel = 1\nplacement = \"vertices\"\n[layout]\nkind = \"grid\"\nresolution = 24\n"
    );
    std::fs::write(dir.join("ball.glb.bake.toml"), sidecar).expect("write the sidecar");
    model
}

fn bake(model: &Path, force: bool) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_game"));
    command
        .arg("bake")
        .arg(model)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if force {
        command.arg("--force");
    }
    command
}

/// The cache files next to the model: (complete volumes, temporary files).
fn cache_files(model: &Path) -> (Vec<PathBuf>, Vec<PathBuf>) {
    let dir = model.parent().expect("folder").join(".baked");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return (Vec::new(), Vec::new());
    };
    let paths: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    let (volumes, temporary) = paths
        .into_iter()
        .partition(|p| p.extension().is_some_and(|e| e == "cvol"));
    (volumes, temporary)
}

fn assert_all_valid(volumes: &[PathBuf]) {
    for path in volumes {
        let bytes = std::fs::read(path).expect("read the volume");
        engine::caustics::CausticVolume::decode(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

#[test]
fn a_killed_bake_leaves_the_old_file_or_nothing_and_the_next_run_bakes_cleanly() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = scene_in(dir.path(), 400_000);
    // Killed before its first bake finishes: nothing, or only an unfinished temporary.
    let mut child = bake(&model, false).spawn().expect("start the bake");
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        child.try_wait().expect("poll").is_none(),
        "the bake ended before it could be killed"
    );
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");
    let (volumes, _) = cache_files(&model);
    assert_all_valid(&volumes);
    // The next run completes and leaves one valid file.
    assert!(bake(&model, false).status().expect("run").success());
    let (volumes, _) = cache_files(&model);
    assert_eq!(volumes.len(), 1, "one volume after a clean bake: {volumes:?}");
    assert_all_valid(&volumes);
    let old = std::fs::read(&volumes[0]).expect("read");
    // A forced re-bake killed part-way leaves the old file untouched.
    let mut child = bake(&model, true).spawn().expect("start the re-bake");
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        child.try_wait().expect("poll").is_none(),
        "the re-bake ended before it could be killed"
    );
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");
    let (after, _) = cache_files(&model);
    assert_eq!(after, volumes);
    assert_eq!(
        std::fs::read(&after[0]).expect("read"),
        old,
        "the old complete file must survive"
    );
}

#[test]
fn two_processes_baking_the_same_asset_leave_one_valid_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = scene_in(dir.path(), 20_000);
    let start = Instant::now();
    let mut first = bake(&model, true).spawn().expect("first bake");
    let mut second = bake(&model, true).spawn().expect("second bake");
    assert!(first.wait().expect("first").success(), "first bake failed");
    assert!(second.wait().expect("second").success(), "second bake failed");
    let (volumes, temporary) = cache_files(&model);
    assert_eq!(volumes.len(), 1, "{volumes:?}");
    assert_all_valid(&volumes);
    assert!(temporary.is_empty(), "temporary files left behind: {temporary:?}");
    assert!(start.elapsed() < Duration::from_secs(300));
}
