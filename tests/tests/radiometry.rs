//! Radiometric checks with closed-form answers, through the whole frame schedule.

use std::f32::consts::PI;

use engine::geometry::shapes;
use engine::prelude::*;
use engine::render::integrators::Integrator;
use glam::{Vec3, Vec3A};
use system_tests::{add_camera, add_light, add_mesh, diffuse, runtime};

/// A plane of albedo 0.5 under E = 2 W/m^2 at 60 degrees from its normal has radiance
/// 0.5 / pi * 2 * cos 60 everywhere (pbrt-style furnace check).
#[test]
fn lambertian_plane_radiance_matches_closed_form() {
    let mut rt = runtime(64, 48);
    add_mesh(
        &mut rt,
        shapes::floor("plane", 100.0),
        diffuse(0.5),
        Transform::IDENTITY,
    );
    let sixty = 60f32.to_radians();
    add_light(&mut rt, Vec3::new(sixty.sin(), sixty.cos(), 0.0), 2.0);
    add_camera(&mut rt, Vec3::new(0.3, 4.0, 2.0), Vec3::ZERO, 40.0);
    rt.run_frame();
    let expected = 0.5 / PI * 2.0 * 0.5;
    let image = rt.framebuffer();
    assert_eq!(image.pixels.len(), 64 * 48);
    for (i, p) in image.pixels.iter().enumerate() {
        for c in p.to_array() {
            assert!(
                (c - expected).abs() <= 0.01 * expected,
                "pixel {i}: radiance {c}, expected {expected} within 1%"
            );
        }
    }
}

/// The floor point under an opaque sphere lit from straight above gets no direct
/// light; a point beside it gets the full albedo / pi * E.
#[test]
fn opaque_sphere_casts_a_shadow() {
    let mut rt = runtime(8, 8);
    add_mesh(&mut rt, shapes::floor("floor", 50.0), diffuse(0.8), Transform::IDENTITY);
    add_mesh(
        &mut rt,
        shapes::icosphere("ball", 0.5, 3),
        diffuse(0.8),
        Transform::from_translation(Vec3::Y),
    );
    add_light(&mut rt, Vec3::Y, 3.0);
    add_camera(&mut rt, Vec3::new(0.0, 5.0, 5.0), Vec3::ZERO, 40.0);
    rt.run_frame();
    let scene = rt.world.resource::<RenderScene>();
    let whitted = system_tests::whitted();
    // Grazing rays from the side that reach the floor without touching the ball.
    let look = |target: Vec3A| {
        let origin = target + Vec3A::new(3.0, 0.9, 0.0);
        whitted.radiance(scene, origin, (target - origin).normalize())
    };
    let under = look(Vec3A::ZERO);
    let beside = look(Vec3A::new(2.0, 0.0, 0.0));
    let full = 0.8 / PI * 3.0;
    assert!(
        under.max_element() < 1e-6,
        "floor under the ball should be in shadow, got {under}"
    );
    assert!(
        (beside.x - full).abs() < 1e-4 * full,
        "floor beside the ball: {beside}, expected {full}"
    );
}
