//! A soak run: 10,000 frames of an animated scene (a glass ball and a spinning,
//! orbiting glass cube with baked caustics, a turning sun) through the real schedule.
//! No frame may hold a NaN or infinite pixel, and the resident memory after frame
//! 10,000 must be within 4 MiB of that after frame 1,000 (Linux, from /proc).
//! Alone in its test binary, so no other test's allocations move the figure.

use std::sync::Arc;

use engine::caustics::{
    BakeSettings, CausticEmitter, LayoutSettings, LightSampleSet, SamplePlacement, ValueEncoding, bake_caustic_volume,
};
use engine::geometry::{Mesh, shapes};
use engine::prelude::*;
use glam::{Quat, Vec3};
use system_tests::{GLASS, add_camera, add_light, add_mesh, diffuse, runtime};

const FRAMES: u64 = 10_000;

fn volume(mesh: &Mesh, light_samples: LightSampleSet) -> Arc<engine::caustics::CausticVolume> {
    let settings = BakeSettings {
        light_samples: Some(light_samples),
        layout: LayoutSettings::Grid { resolution: 16 },
        photons_per_sample: 20_000,
        encoding: ValueEncoding::F16,
        ..BakeSettings::default()
    };
    Arc::new(bake_caustic_volume(mesh, GLASS, &settings, &|_| {}).expect("bake"))
}

/// Resident set size in bytes, where the platform tells.
fn resident_bytes() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

#[test]
fn ten_thousand_animated_frames_stay_finite_in_flat_memory() {
    let mut rt = runtime(32, 24);
    add_mesh(&mut rt, shapes::floor("floor", 10.0), diffuse(0.7), Transform::IDENTITY);
    let ball_mesh = shapes::icosphere("ball", 0.6, 3);
    let ball_volume = volume(&ball_mesh, LightSampleSet::Sphere);
    let ball = add_mesh(
        &mut rt,
        ball_mesh,
        GLASS,
        Transform::from_translation(Vec3::new(-1.0, 0.8, 0.0)),
    );
    rt.world.entity_mut(ball).insert(CausticEmitter::new(ball_volume));
    let cube_mesh = shapes::cuboid("cube", Vec3::splat(0.4));
    let cube_volume = volume(
        &cube_mesh,
        LightSampleSet::Geodesic {
            level: 0,
            placement: SamplePlacement::Vertices,
        },
    );
    let cube = add_mesh(
        &mut rt,
        cube_mesh,
        GLASS,
        Transform::from_translation(Vec3::new(1.0, 0.6, 0.0)),
    );
    rt.world.entity_mut(cube).insert((
        CausticEmitter::new(cube_volume),
        Spin {
            axis: Vec3::new(0.2, 1.0, 0.3).normalize(),
            radians_per_second: 1.3,
            base_rotation: Quat::IDENTITY,
        },
        Orbit {
            center: Vec3::new(0.0, 0.6, 0.0),
            axis: Vec3::Y,
            start_offset: Vec3::new(1.2, 0.0, 0.0),
            radians_per_second: 0.4,
        },
    ));
    let sun = add_light(&mut rt, Vec3::new(0.4, 1.0, 0.2), 3.0);
    let base_rotation = rt.world.get::<Transform>(sun).expect("sun").rotation;
    rt.world.entity_mut(sun).insert(Spin {
        axis: Vec3::Y,
        radians_per_second: 0.7,
        base_rotation,
    });
    add_camera(&mut rt, Vec3::new(0.0, 3.0, 5.0), Vec3::new(0.0, 0.5, 0.0), 45.0);

    let mut after_warm_up = None;
    let mut caustic_frames = 0u64;
    for frame in 1..=FRAMES {
        rt.run_frame();
        let image = rt.framebuffer();
        if let Some(bad) = image.pixels.iter().position(|p| !p.is_finite()) {
            panic!("frame {frame}: pixel {bad} is {}", image.pixels[bad]);
        }
        caustic_frames += u64::from(!rt.world.resource::<RenderScene>().caustics.is_empty());
        if frame == 1_000 {
            after_warm_up = resident_bytes();
        }
    }
    assert_eq!(caustic_frames, FRAMES, "the emitters take part in every frame");
    match (after_warm_up, resident_bytes()) {
        (Some(before), Some(after)) => {
            let growth = after as f64 - before as f64;
            println!(
                "resident memory: {:.1} MiB after frame 1000, {:.1} MiB after frame {FRAMES} ({:+.2} MiB)",
                before as f64 / 1048576.0,
                after as f64 / 1048576.0,
                growth / 1048576.0
            );
            assert!(growth < 4.0 * 1048576.0, "memory grew by {:.2} MiB", growth / 1048576.0);
        }
        _ => println!("resident memory is not readable on this platform: only finiteness was checked"),
    }
}
