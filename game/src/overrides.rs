//! Command-line changes to a loaded scene: replace the lights, pick or move the camera.

use bevy_ecs::prelude::*;
use engine::import::ObjectKind;
use engine::prelude::*;
use engine::scene::{SpawnedScene, Transform};
use glam::{Affine3A, Vec3};

/// Replaces every directional light with one toward `to_light` (keeping the first
/// light's irradiance and colour unless `irradiance` is given).
pub fn set_light(world: &mut World, to_light: Option<Vec3>, irradiance: Option<f32>) -> anyhow::Result<()> {
    if let Some(e) = irradiance {
        anyhow::ensure!(
            e.is_finite() && e >= 0.0,
            "--light-irradiance must be finite and >= 0, got {e}"
        );
    }
    let mut lights = world.query::<(Entity, &mut DirectionalLight)>();
    if let Some(e) = irradiance {
        for (_, mut light) in lights.iter_mut(world) {
            light.irradiance = e;
        }
    }
    let Some(to_light) = to_light else {
        return Ok(());
    };
    anyhow::ensure!(to_light.length() > 1e-6, "--light-dir must not be the zero vector");
    let existing: Vec<(Entity, DirectionalLight)> = lights.iter(world).map(|(e, l)| (e, *l)).collect();
    let template = existing.first().map_or(
        DirectionalLight {
            irradiance: irradiance.unwrap_or(3.0),
            color: Vec3::ONE,
        },
        |(_, l)| *l,
    );
    for (entity, _) in existing {
        world.entity_mut(entity).remove::<DirectionalLight>();
    }
    world.spawn((
        Transform::looking_at(to_light.normalize(), Vec3::ZERO, Vec3::Y),
        template,
    ));
    Ok(())
}

/// Gives every directional light an angular radius of `degrees` (a sun disk or a soft
/// light; see [`engine::scene::SunDisk`]).
pub fn set_light_size(world: &mut World, degrees: Option<f32>) -> anyhow::Result<()> {
    let Some(degrees) = degrees else {
        return Ok(());
    };
    anyhow::ensure!(
        degrees.is_finite() && (0.0..=28.0).contains(&degrees),
        "--light-angle must be in [0, 28] degrees, got {degrees}"
    );
    let lights: Vec<Entity> = world
        .query_filtered::<Entity, With<DirectionalLight>>()
        .iter(world)
        .collect();
    for entity in lights {
        world.entity_mut(entity).insert(engine::scene::SunDisk {
            angular_radius: degrees.to_radians(),
        });
    }
    Ok(())
}

/// The description's cameras as indices into its objects, in the order `game
/// inspect` lists them (a default camera, when the file has none, is the only one).
pub fn cameras(description: &SceneDescription) -> Vec<usize> {
    description
        .objects
        .iter()
        .enumerate()
        .filter(|(_, o)| matches!(o.kind, ObjectKind::Camera(_)))
        .map(|(i, _)| i)
        .collect()
}

/// The object index of camera `n` (`--camera N`), or an error saying how many cameras
/// the file has.
pub fn camera_object(description: &SceneDescription, n: usize) -> anyhow::Result<usize> {
    let cameras = cameras(description);
    if let Some(&object) = cameras.get(n) {
        return Ok(object);
    }
    let file = description.source.display();
    let own = cameras
        .iter()
        .filter(|&&o| description.objects[o].origin != DEFAULT_CAMERA)
        .count();
    if own == 0 {
        anyhow::bail!("--camera {n}: {file} has no camera of its own (a default one was placed: --camera 0)");
    }
    anyhow::bail!(
        "--camera {n}: {file} has {own} camera(s), numbered 0 to {} as `game inspect` lists them",
        own - 1
    )
}

/// What the importer names the camera it places in a file without one.
const DEFAULT_CAMERA: &str = "default camera";

/// Makes the entity of description object `camera` the main camera.
pub fn use_camera(world: &mut World, spawned: &SpawnedScene, camera: usize) -> anyhow::Result<()> {
    let entity = *spawned
        .entities
        .get(camera)
        .ok_or_else(|| anyhow::anyhow!("camera object {camera} was not spawned"))?;
    let mains: Vec<Entity> = world.query_filtered::<Entity, With<MainCamera>>().iter(world).collect();
    for main in mains {
        world.entity_mut(main).remove::<MainCamera>();
    }
    world.entity_mut(entity).insert(MainCamera);
    Ok(())
}

/// Moves the main camera, placed at `current` when imported, to `position` looking at
/// `target` (or along its current view), and sets its vertical field of view in degrees.
pub fn set_camera(
    world: &mut World,
    current: Affine3A,
    position: Option<Vec3>,
    target: Option<Vec3>,
    fov_degrees: Option<f32>,
) -> anyhow::Result<()> {
    if let Some(fov) = fov_degrees {
        anyhow::ensure!(
            fov.is_finite() && fov > 0.0 && fov < 179.0,
            "--fov must be in (0, 179) degrees, got {fov}"
        );
    }
    let mut cameras = world.query_filtered::<(Entity, &Camera), With<MainCamera>>();
    let Some((entity, camera)) = cameras.iter(world).next().map(|(e, c)| (e, *c)) else {
        anyhow::bail!("the scene has no camera to move");
    };
    let camera = Camera {
        vertical_fov: fov_degrees.map_or(camera.vertical_fov, f32::to_radians),
    };
    if position.is_none() && target.is_none() {
        world.entity_mut(entity).insert(camera);
        return Ok(());
    }
    let eye = position.unwrap_or(current.translation.into());
    let target = target.unwrap_or(eye - Vec3::from(current.matrix3.z_axis));
    anyhow::ensure!(
        eye.distance(target) > 1e-6,
        "--camera-target must differ from the camera position"
    );
    world.entity_mut(entity).remove::<MainCamera>();
    world.spawn((Transform::looking_at(eye, target, Vec3::Y), camera, MainCamera));
    Ok(())
}
