//! The one helper every headless system test builds its world with: a [`Runtime`]
//! (the real world and frame schedule) plus shorthands to place meshes, a camera and
//! lights, and to write scenes as `.glb` files for the real importer.

use std::path::PathBuf;

use bevy_ecs::prelude::*;
use engine::export::{ExportScene, write_glb};
use engine::geometry::Mesh;
use engine::prelude::*;
use engine::render::integrators::WhittedIntegrator;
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

/// The Whitted integrator with the baked caustics, four specular bounces, a black
/// background and full-size textures, for the rays a test casts itself.
pub fn whitted() -> WhittedIntegrator<'static> {
    WhittedIntegrator {
        max_depth: 4,
        background: Vec3::ZERO,
        photon_map: None,
        pixel_spread: 0.0,
        ray_recorder: None,
    }
}

/// How many pixels of two images of the same size differ in any bit.
pub fn differing_pixels(a: &[Vec3], b: &[Vec3]) -> usize {
    assert_eq!(a.len(), b.len(), "images of different sizes");
    a.iter()
        .zip(b)
        .filter(|(a, b)| a.to_array().map(f32::to_bits) != b.to_array().map(f32::to_bits))
        .count()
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

/// Power (W, for E = 1) that crosses the disk of radius `disk` in the plane `y = plane`
/// going down, carried by light that a perfect glass sphere (radius 1, n = 1.5) lit
/// from +Y has reflected or refracted at least once: an independent analytic trace of
/// meridional rays with every Fresnel branch followed.
pub fn analytic_caustic_power(plane: f64, disk: f64) -> f64 {
    fn branch(
        origin: [f64; 2],
        direction: [f64; 2],
        weight: f64,
        inside: bool,
        depth: u32,
        plane: f64,
        disk: f64,
    ) -> f64 {
        let [ox, oy] = origin;
        let [dx, dy] = direction;
        // Second intersection with the unit circle when inside, first when outside.
        let b = ox * dx + oy * dy;
        let c = ox * ox + oy * oy - 1.0;
        let discriminant = b * b - c;
        let t = if inside {
            -b + discriminant.max(0.0).sqrt()
        } else {
            -b - discriminant.sqrt()
        };
        if !inside && (discriminant <= 0.0 || t <= 1e-9) {
            // Leaves for good: count it if it crosses the disk going down.
            if dy >= 0.0 || oy <= plane {
                return 0.0;
            }
            let x = ox + dx * (plane - oy) / dy;
            return if x.abs() < disk { weight } else { 0.0 };
        }
        if depth == 12 || weight < 1e-7 {
            return 0.0;
        }
        let (px, py) = (ox + dx * t, oy + dy * t);
        let (nx, ny) = if inside { (-px, -py) } else { (px, py) }; // facing the ray
        let cos_i = -(dx * nx + dy * ny);
        let eta: f64 = if inside { 1.5 } else { 1.0 / 1.5 };
        let fresnel = f64::from(engine::optics::fresnel_dielectric(cos_i as f32, eta as f32));
        let reflected = [dx + 2.0 * cos_i * nx, dy + 2.0 * cos_i * ny];
        let mut power = branch([px, py], reflected, weight * fresnel, inside, depth + 1, plane, disk);
        let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
        if sin2_t < 1.0 {
            let cos_t = (1.0 - sin2_t).sqrt();
            let refracted = [
                eta * dx + (eta * cos_i - cos_t) * nx,
                eta * dy + (eta * cos_i - cos_t) * ny,
            ];
            power += branch(
                [px, py],
                refracted,
                weight * (1.0 - fresnel),
                !inside,
                depth + 1,
                plane,
                disk,
            );
        }
        power
    }
    let rings = 20_000;
    (0..rings)
        .map(|k| {
            let h = (k as f64 + 0.5) / rings as f64;
            branch([h, 3.0], [0.0, -1.0], 1.0, false, 0, plane, disk) * 2.0 * std::f64::consts::PI * h / rings as f64
        })
        .sum()
}
