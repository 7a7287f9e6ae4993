//! Where rays go through glass: undeflected through the centre of a ball, bent by
//! Snell's law at its edge, totally internally reflected above the critical angle.

use engine::geometry::shapes;
use engine::prelude::*;
use engine::render::integrators::{Integrator, WhittedIntegrator};
use engine::render::{RaysOnConvex, follow_specular_path};
use glam::{Vec3, Vec3A};
use system_tests::{GLASS, add_camera, add_light, add_mesh, runtime};

fn prepared(mesh: engine::geometry::Mesh) -> Runtime {
    let mut rt = runtime(4, 4);
    add_mesh(&mut rt, mesh, GLASS, Transform::IDENTITY);
    add_light(&mut rt, Vec3::Y, 1.0);
    add_camera(&mut rt, Vec3::new(0.0, 0.0, 6.0), Vec3::ZERO, 40.0);
    rt.run_frame();
    rt
}

fn angle_between(a: Vec3A, b: Vec3A) -> f32 {
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos()
}

#[test]
fn central_ray_exits_undeflected() {
    let rt = prepared(shapes::icosphere("ball", 1.0, 5));
    let scene = rt.world.resource::<RenderScene>();
    let path = follow_specular_path(scene, Vec3A::new(0.0, 0.0, 5.0), Vec3A::NEG_Z, 8);
    assert_eq!(path.len(), 2, "enter and leave: {path:?}");
    for vertex in &path {
        assert!(!vertex.reflected, "no reflection on the axis");
        assert!(
            angle_between(vertex.outgoing, Vec3A::NEG_Z) < 1e-3,
            "deflected: {:?}",
            vertex.outgoing
        );
    }
    assert!((path[0].position.z - 1.0).abs() < 1e-3 && (path[1].position.z + 1.0).abs() < 1e-3);
}

#[test]
fn edge_ray_bends_by_snells_law() {
    let rt = prepared(shapes::icosphere("ball", 1.0, 5));
    let scene = rt.world.resource::<RenderScene>();
    let height = 0.8f32;
    let path = follow_specular_path(scene, Vec3A::new(0.0, height, 5.0), Vec3A::NEG_Z, 8);
    assert_eq!(path.len(), 2, "enter and leave: {path:?}");
    let theta_i = height.asin();
    let theta_t = (height / 1.5).asin();
    // Inside, the ray makes theta_t with the inward normal at the entry point.
    let inward = -path[0].position.normalize();
    let inside = angle_between(path[0].outgoing, inward);
    assert!(
        (inside - theta_t).abs() < 0.2f32.to_radians(),
        "refraction angle {:.3} deg, Snell gives {:.3} deg",
        inside.to_degrees(),
        theta_t.to_degrees()
    );
    // After two refractions the total deviation is 2 (theta_i - theta_t) = 41.8 deg.
    let deviation = angle_between(path[1].outgoing, Vec3A::NEG_Z);
    let expected = 2.0 * (theta_i - theta_t);
    assert!(
        (deviation - expected).abs() < 0.3f32.to_radians(),
        "deviation {:.3} deg, expected {:.3} deg",
        deviation.to_degrees(),
        expected.to_degrees()
    );
    assert!(
        path[1].outgoing.y < 0.0,
        "a converging lens bends the edge ray toward the axis"
    );
}

#[test]
fn total_internal_reflection_above_the_critical_angle() {
    let rt = prepared(shapes::cuboid("block", Vec3::ONE));
    let scene = rt.world.resource::<RenderScene>();
    let critical = (1.0f32 / 1.5).asin();
    let origin = Vec3A::new(-0.9, 0.0, 0.0);
    // 50 degrees from the top face's normal: above critical (41.8), so it reflects.
    let steep = 50f32.to_radians();
    let path = follow_specular_path(scene, origin, Vec3A::new(steep.sin(), steep.cos(), 0.0), 1);
    assert!(steep > critical);
    assert!(path[0].reflected, "expected TIR at 50 deg: {path:?}");
    let mirrored = Vec3A::new(steep.sin(), -steep.cos(), 0.0);
    assert!(
        angle_between(path[0].outgoing, mirrored) < 1e-4,
        "TIR direction {:?}",
        path[0].outgoing
    );
    // 35 degrees: below critical, it refracts out with sin t = 1.5 sin 35.
    let shallow = 35f32.to_radians();
    let path = follow_specular_path(scene, origin, Vec3A::new(shallow.sin(), shallow.cos(), 0.0), 1);
    assert!(!path[0].reflected, "no TIR at 35 deg");
    let out = angle_between(path[0].outgoing, Vec3A::Y);
    let expected = (1.5 * shallow.sin()).asin();
    assert!(
        (out - expected).abs() < 1e-4,
        "exit angle {} vs Snell {}",
        out.to_degrees(),
        expected.to_degrees()
    );
}

/// The integrator's ray recorder sees the glass paths it traces, generation by
/// generation, and recording them changes nothing: on the axis of a ball, the front
/// surface's mirrored ray back along +Z and the refracted ray on along -Z, then the
/// back surface's two; a ray that misses the ball spawns none.
#[test]
fn the_ray_recorder_sees_the_glass_paths() {
    let rt = prepared(shapes::icosphere("ball", 1.0, 5));
    let scene = rt.world.resource::<RenderScene>();
    let packets = std::sync::Mutex::new(Vec::new());
    let record = |rays: &[(Vec3A, Vec3A)], _: &[RaysOnConvex]| packets.lock().expect("lock").push(rays.to_vec());
    let recording = WhittedIntegrator {
        ray_recorder: Some(&record),
        ..system_tests::whitted()
    };
    let on_axis = [(Vec3A::new(0.0, 0.0, 5.0), Vec3A::NEG_Z)];
    let (mut seen, mut plain) = ([Vec3::ZERO], [Vec3::ZERO]);
    recording.radiance_packet(scene, &on_axis, &mut seen);
    system_tests::whitted().radiance_packet(scene, &on_axis, &mut plain);
    assert_eq!(
        seen[0].to_array().map(f32::to_bits),
        plain[0].to_array().map(f32::to_bits)
    );
    let recorded = std::mem::take(&mut *packets.lock().expect("lock"));
    // Reflected rays go before refracted ones in each generation.
    let [front_mirrored, front_refracted] = recorded[0][..] else {
        panic!("the front surface spawns two rays: {recorded:?}");
    };
    assert!((front_mirrored.0.z - 1.0).abs() < 1e-3 && angle_between(front_mirrored.1, Vec3A::Z) < 1e-3);
    assert!((front_refracted.0.z - 1.0).abs() < 1e-3 && angle_between(front_refracted.1, Vec3A::NEG_Z) < 1e-3);
    let back: Vec<_> = recorded[1]
        .iter()
        .filter(|(origin, _)| (origin.z + 1.0).abs() < 1e-3)
        .collect();
    assert_eq!(back.len(), 2, "the back surface spawns two rays: {recorded:?}");
    assert!(recorded.len() <= 4, "four bounces at most: {recorded:?}");

    let missing = [(Vec3A::new(3.0, 0.0, 5.0), Vec3A::NEG_Z)];
    recording.radiance_packet(scene, &missing, &mut seen);
    assert!(packets.lock().expect("lock").is_empty(), "no glass, no paths");
}
