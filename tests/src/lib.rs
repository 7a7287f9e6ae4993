//! The one helper every headless system test builds its world with: a [`Runtime`]
//! (the real world and frame schedule) plus shorthands to place meshes, a camera and
//! lights, and to write scenes as `.glb` files for the real importer.

use std::path::PathBuf;

use bevy_ecs::prelude::*;
use engine::export::{ExportScene, write_glb};
use engine::geometry::Mesh;
use engine::prelude::*;
use engine::scene::MeshStore;
use glam::Vec3;

/// Clear glass of index 1.5.
pub const GLASS: Material = Material::Dielectric {
    ior: 1.5,
    absorption: Vec3::ZERO,
};

/// Grey Lambertian material of the given albedo.
pub fn diffuse(albedo: f32) -> Material {
    Material::Diffuse {
        albedo: Vec3::splat(albedo),
    }
}

/// A runtime tracing `width x height` images with the Whitted integrator.
pub fn runtime(width: u32, height: u32) -> Runtime {
    Runtime::new(RenderSettings {
        width,
        height,
        ..RenderSettings::default()
    })
}

/// Places a mesh entity.
pub fn add_mesh(runtime: &mut Runtime, mesh: Mesh, material: Material, transform: Transform) -> Entity {
    let id = runtime.world.resource_mut::<MeshStore>().add(mesh);
    runtime.world.spawn((transform, MeshRef(id), material)).id()
}

/// Places the main camera at `eye` looking at `target`.
pub fn add_camera(runtime: &mut Runtime, eye: Vec3, target: Vec3, vertical_fov_degrees: f32) -> Entity {
    let up = if (target - eye).normalize().abs().y > 0.99 {
        Vec3::Z
    } else {
        Vec3::Y
    };
    runtime
        .world
        .spawn((
            Transform::looking_at(eye, target, up),
            Camera {
                vertical_fov: vertical_fov_degrees.to_radians(),
            },
            MainCamera,
        ))
        .id()
}

/// Places a white directional light toward `to_light` with irradiance `irradiance` (W/m^2).
pub fn add_light(runtime: &mut Runtime, to_light: Vec3, irradiance: f32) -> Entity {
    runtime
        .world
        .spawn((
            Transform::looking_at(to_light.normalize(), Vec3::ZERO, Vec3::Y),
            DirectionalLight {
                irradiance,
                color: Vec3::ONE,
            },
        ))
        .id()
}

/// Writes `scene` as a `.glb` in a fresh temporary folder (removed when the guard drops).
pub fn write_temp_glb(scene: &ExportScene) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("create a temporary folder");
    let path = dir.path().join("scene.glb");
    std::fs::write(&path, write_glb(scene)).expect("write the test glb");
    (dir, path)
}

/// The repository's `assets/` folder.
pub fn assets_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets")
}
