//! What a user gets with no bake sidecar, against the photon-map reference through the
//! real schedule: the symmetry found in the mesh, the adaptive directional grid, and
//! the caustic irradiance on the floor for a glass ball and for a mirror ring whose
//! axis is tilted in its own vertices (so its axial samples turn about that axis).
//!
//! The error is the relative L1 of the caustic irradiance on floor points,
//! `sum |E_baked - E_ref| / sum E_ref` where the reference exceeds 5% of its peak,
//! and the energy is the baked caustic's sum over the reference's. Bounds are the
//! measurements with a margin; the photon map's own noise (2M photons, radius 0.04 m)
//! is part of every number.

use std::sync::Arc;

use engine::caustics::bake_caustic_volume;
use engine::caustics::symmetry::{Symmetry, detect_symmetry};
use engine::caustics::{BakeSettings, CausticEmitter, CausticVolume, LayoutDescription, LightSampleSet};
use engine::geometry::{Mesh, shapes};
use engine::prelude::*;
use engine::render::{CausticPhotonMap, PhotonMapSettings};
use glam::{Quat, Vec3, Vec3A};
use system_tests::{GLASS, add_camera, add_light, add_mesh, diffuse, runtime};

/// `mesh` over a floor at `position`, reading `volume`, lit toward `to_light`; the
/// photon map's and the volume's caustic irradiance on floor points around `around`.
fn floor_caustics(
    mesh: Mesh,
    material: Material,
    position: Vec3,
    volume: Arc<CausticVolume>,
    to_light: Vec3,
    around: Vec3A,
) -> (Vec<f32>, Vec<f32>) {
    let mut rt = runtime(4, 4);
    add_mesh(&mut rt, shapes::floor("floor", 12.0), diffuse(0.8), Transform::IDENTITY);
    let object = add_mesh(&mut rt, mesh, material, Transform::from_translation(position));
    rt.world.entity_mut(object).insert(CausticEmitter::new(volume));
    add_light(&mut rt, to_light, 1.0);
    add_camera(&mut rt, Vec3::new(0.0, 4.0, 6.0), Vec3::Y, 40.0);
    rt.run_frame();
    let (half, steps) = (3.0, 120);
    let cell = 2.0 * half / steps as f32;
    let points: Vec<Vec3A> = (0..steps * steps)
        .map(|k| {
            let (i, j) = (k / steps, k % steps);
            around + Vec3A::new(-half + (i as f32 + 0.5) * cell, 0.0, -half + (j as f32 + 0.5) * cell)
        })
        .collect();
    let scene = rt.world.resource::<RenderScene>();
    let map = CausticPhotonMap::build(
        scene,
        &PhotonMapSettings {
            photons_per_light: 2_000_000,
            radius: 0.04,
            max_bounces: 8,
        },
    );
    let reference = points.iter().map(|&p| map.irradiance(p, Vec3A::Y).x).collect();
    let baked = points
        .iter()
        .map(|&p| {
            scene
                .caustics
                .iter()
                .map(|e| e.irradiance(0, p, Vec3A::Y, Vec3::ONE).x)
                .sum()
        })
        .collect();
    (reference, baked)
}

/// Relative L1 of `test` where `reference` exceeds 5% of its peak, and the energy.
fn error_and_energy(test: &[f32], reference: &[f32]) -> (f32, f32) {
    let peak = reference.iter().copied().fold(0.0, f32::max);
    let (mut difference, mut total) = (0.0f64, 0.0f64);
    for (t, r) in test.iter().zip(reference).filter(|(_, r)| **r > 0.05 * peak) {
        difference += f64::from((t - r).abs());
        total += f64::from(*r);
    }
    let energy = test.iter().sum::<f32>() / reference.iter().sum::<f32>();
    ((difference / total) as f32, energy)
}

fn bake_with_defaults(mesh: &Mesh, material: Material) -> Arc<CausticVolume> {
    Arc::new(bake_caustic_volume(mesh, material, &BakeSettings::default(), &|_| {}).expect("bake"))
}

#[test]
fn a_glass_ball_with_the_defaults_matches_the_photon_map() {
    let ball = shapes::icosphere("ball", 1.0, 4);
    let volume = bake_with_defaults(&ball, GLASS);
    assert_eq!(
        volume.header().light_samples,
        LightSampleSet::Sphere,
        "one sample for a sphere"
    );
    assert!(matches!(volume.header().layout, LayoutDescription::Adaptive { .. }));
    for (angle, to_light) in [("above", Vec3::Y), ("45 deg", Vec3::new(1.0, 1.0, 0.0))] {
        // The centre line of the light through the ball's centre meets the floor here.
        let around = Vec3A::new(-2.0 * to_light.x / to_light.y, 0.0, 0.0);
        let (reference, baked) = floor_caustics(ball.clone(), GLASS, Vec3::Y * 2.0, volume.clone(), to_light, around);
        let (error, energy) = error_and_energy(&baked, &reference);
        println!("glass ball, light {angle}: relative L1 {error:.3}, energy {energy:.3}");
        // Measured: 0.013 (energy 1.003) from above, 0.025 (0.973) at 45 degrees.
        assert!(error < 0.06, "light {angle}: relative L1 {error:.3}");
        assert!((0.95..1.03).contains(&energy), "light {angle}: energy {energy:.3}");
    }
}

#[test]
fn a_tilted_mirror_ring_with_the_defaults_turns_about_its_own_axis() {
    let tilt = Quat::from_rotation_z(0.5);
    let upright = upright_ring();
    let ring = Mesh {
        positions: upright.positions.iter().map(|p| tilt * *p).collect(),
        normals: upright.normals.iter().map(|n| tilt * *n).collect(),
        ..upright
    };
    let Symmetry::Axial { axis } = detect_symmetry(&ring) else {
        panic!("the tilted ring is a body of revolution");
    };
    assert!(axis.dot(tilt * Vec3::Y) > 0.9999, "the axis found: {axis:?}");
    let metal = Material::Metal {
        reflectance: Vec3::splat(0.9),
    };
    let volume = bake_with_defaults(&ring, metal);
    let LightSampleSet::Axial {
        axis: Some(baked_axis), ..
    } = volume.header().light_samples
    else {
        panic!(
            "axial samples about the tilted axis: {:?}",
            volume.header().light_samples
        );
    };
    assert!(Vec3::from_array(baked_axis).dot(axis) > 0.9999);
    let to_light = Vec3::new(1.0, 0.6, 0.3).normalize();
    let (reference, baked) = floor_caustics(ring, metal, Vec3::Y * 1.2, volume, to_light, Vec3A::ZERO);
    let (error, energy) = error_and_energy(&baked, &reference);
    // The same ring upright, its samples about +Y, under the same light.
    let upright_volume = bake_with_defaults(&upright_ring(), metal);
    let (reference, baked) = floor_caustics(
        upright_ring(),
        metal,
        Vec3::Y * 1.2,
        upright_volume,
        to_light,
        Vec3A::ZERO,
    );
    let (upright_error, upright_energy) = error_and_energy(&baked, &reference);
    println!(
        "mirror ring: tilted relative L1 {error:.3} (energy {energy:.3}), upright {upright_error:.3} (energy {upright_energy:.3})"
    );
    // Measured: tilted 0.259 (energy 1.118), upright 0.217 (0.975). The photon map's 0.04 m radius blurs the
    // ring's thin caustic lines, which the volume's finest cells (1.6 cm) keep.
    assert!(error < 0.35, "tilted: relative L1 {error:.3}");
    assert!((0.85..1.2).contains(&energy), "tilted: energy {energy:.3}");
    assert!(
        error < 1.5 * upright_error.max(0.1),
        "tilted {error:.3} against upright {upright_error:.3}: turning about the tilted axis costs accuracy"
    );
}

fn upright_ring() -> Mesh {
    shapes::open_cylinder("ring", 1.0, 0.3, 96)
}
