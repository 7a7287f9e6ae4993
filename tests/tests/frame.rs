//! The frame schedule end to end: stage order within one frame, motion, bad transforms
//! at run time, and determinism across thread counts.

use std::f32::consts::PI;

use engine::geometry::shapes;
use engine::prelude::*;
use engine::render::RaysOnConvex;
use glam::{Quat, Vec3};
use system_tests::{add_camera, add_light, add_mesh, assets_dir, differing_pixels, diffuse, runtime};

/// Where a point on the floor plane y = 0 lands in the top-down test camera's image.
fn pixel_of(p: Vec3, size: u32, half_width: f32) -> (u32, u32) {
    // The camera at (0, 10, 0) looks down -Y with up = +Z (see `add_camera`), so image
    // right is forward x up = -X and image top is +Z.
    let u = 0.5 - p.x / (2.0 * half_width);
    let v = 0.5 - p.z / (2.0 * half_width);
    ((u * size as f32) as u32, (v * size as f32) as u32)
}

/// Motion, propagation, the acceleration update and the trace run in that order within
/// one frame: the image of frame n shows the object where frame n's motion put it.
#[test]
fn each_frame_traces_the_pose_its_motion_produced() {
    let size = 64;
    let mut rt = runtime(size, size);
    add_mesh(&mut rt, shapes::floor("floor", 20.0), diffuse(0.2), Transform::IDENTITY);
    let marker = add_mesh(
        &mut rt,
        shapes::cuboid("marker", Vec3::splat(0.3)),
        diffuse(0.9),
        Transform::IDENTITY,
    );
    let step = rt.world.resource::<FrameClock>().step_seconds;
    // A quarter turn per frame around the vertical axis, radius 2.
    rt.world.entity_mut(marker).insert(Orbit {
        center: Vec3::new(0.0, 0.3, 0.0),
        axis: Vec3::Y,
        start_offset: Vec3::new(2.0, 0.0, 0.0),
        radians_per_second: PI / 2.0 / step,
    });
    add_light(&mut rt, Vec3::Y, 3.0);
    let fov = 40f32;
    add_camera(&mut rt, Vec3::new(0.0, 10.0, 0.0), Vec3::ZERO, fov);
    let half_width = 10.0 * (fov.to_radians() * 0.5).tan();
    for frame in 1..=4u64 {
        rt.run_frame();
        let clock = *rt.world.resource::<FrameClock>();
        assert_eq!(clock.frame, frame);
        assert_eq!(rt.framebuffer().frame, frame, "the image belongs to this frame");
        let expected = Quat::from_rotation_y(frame as f32 * PI / 2.0) * Vec3::new(2.0, 0.0, 0.0);
        let scene = rt.world.resource::<RenderScene>();
        let placed = scene
            .instances
            .iter()
            .find(|i| i.entity == marker)
            .map(|i| Vec3::from(i.world_from_local.translation))
            .expect("marker instance");
        assert!(
            (placed - (expected + Vec3::Y * 0.3)).length() < 1e-4,
            "frame {frame}: marker at {placed}, expected {expected}"
        );
        let (x, y) = pixel_of(expected, size, half_width);
        let lit_marker = 0.9 / PI * 3.0;
        let seen = rt.framebuffer().pixel(x, y).x;
        assert!(
            (seen - lit_marker).abs() < 0.01,
            "frame {frame}: pixel ({x},{y}) = {seen}, marker top is {lit_marker}"
        );
    }
}

/// A NaN transform at run time drops that object from the frame, not the frame.
#[test]
fn non_finite_transform_skips_the_object_and_keeps_the_image_finite() {
    let mut rt = runtime(32, 32);
    add_mesh(&mut rt, shapes::floor("floor", 20.0), diffuse(0.5), Transform::IDENTITY);
    add_mesh(
        &mut rt,
        shapes::cuboid("bad", Vec3::ONE),
        diffuse(0.5),
        Transform::from_translation(Vec3::NAN),
    );
    add_light(&mut rt, Vec3::Y, 1.0);
    add_camera(&mut rt, Vec3::new(0.0, 5.0, 5.0), Vec3::ZERO, 40.0);
    rt.run_frame();
    let scene = rt.world.resource::<RenderScene>();
    assert_eq!(scene.skipped_instances, 1);
    assert_eq!(scene.instances.len(), 1);
    assert!(
        rt.framebuffer().pixels.iter().all(|p| p.is_finite()),
        "NaN or Inf pixel"
    );
}

fn render_with_threads(threads: usize, scene: &str) -> Vec<Vec3> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut rt = runtime(96, 96);
        rt.load_gltf(&assets_dir().join(scene)).expect("asset scene imports");
        rt.run_frame();
        rt.framebuffer().pixels.clone()
    })
}

/// The same frame is bit-identical on 1 and 2 threads.
#[test]
fn images_are_identical_for_one_and_two_threads() {
    for scene in ["sphere.glb", "ring.glb", "tiles.glb"] {
        let one = render_with_threads(1, scene);
        let two = render_with_threads(2, scene);
        let differing = differing_pixels(&one, &two);
        assert_eq!(
            differing, 0,
            "{scene}: {differing} pixels differ between 1 and 2 threads"
        );
        assert!(one.iter().any(|p| p.max_element() > 0.1), "{scene}: the image is black");
    }
}

/// Static objects whose bounds overlap are flattened into one BVH from the second
/// frame on (the first has no earlier transforms to compare); every ray hits the same
/// object at the same distance with the same normal as through the separate BVHs, and
/// an object that moves stays out of the merged group.
#[test]
fn flattening_overlapping_static_objects_changes_no_hit() {
    let mut rt = runtime(8, 8);
    let ball = add_mesh(
        &mut rt,
        shapes::icosphere("ball", 1.0, 3),
        diffuse(0.5),
        Transform::IDENTITY,
    );
    let rotated = Transform {
        rotation: Quat::from_rotation_y(0.3),
        ..Transform::from_translation(Vec3::new(0.2, 0.1, 0.0))
    };
    let boxed = add_mesh(&mut rt, shapes::cuboid("box", Vec3::splat(0.75)), diffuse(0.7), rotated);
    // A mirrored copy exercises the winding flip of the merge.
    let mirrored = Transform {
        scale: Vec3::new(-1.0, 1.0, 1.0),
        ..Transform::from_translation(Vec3::new(0.1, -0.2, 0.1))
    };
    add_mesh(
        &mut rt,
        shapes::cuboid("mirrored", Vec3::new(0.9, 0.4, 0.6)),
        diffuse(0.3),
        mirrored,
    );
    let far = add_mesh(
        &mut rt,
        shapes::cuboid("far", Vec3::splat(0.5)),
        diffuse(0.9),
        Transform::from_translation(Vec3::new(6.0, 0.0, 0.0)),
    );
    let mover = add_mesh(
        &mut rt,
        shapes::icosphere("mover", 0.8, 2),
        diffuse(0.9),
        Transform::from_translation(Vec3::new(6.3, 0.0, 0.0)),
    );
    let step = rt.world.resource::<FrameClock>().step_seconds;
    rt.world.entity_mut(mover).insert(Spin {
        axis: Vec3::Y,
        radians_per_second: 0.5 / step,
        base_rotation: Quat::IDENTITY,
    });
    add_light(&mut rt, Vec3::Y, 3.0);
    add_camera(&mut rt, Vec3::new(0.0, 0.0, 8.0), Vec3::ZERO, 40.0);
    // Rays toward the origin from 400 directions. The mover overlaps the far box but
    // turns every frame, so neither is merged; rays near them are not compared.
    let rays: Vec<(glam::Vec3A, glam::Vec3A)> = (0..400)
        .map(|i| {
            let (a, b) = ((i % 20) as f32 * 0.314, (i / 20) as f32 * 0.157 + 0.01);
            let from = glam::Vec3A::new(b.sin() * a.cos(), b.cos(), b.sin() * a.sin()) * 9.0;
            (from, (glam::Vec3A::new(0.05, 0.02, -0.03) - from).normalize())
        })
        .collect();
    let trace = |rt: &Runtime| {
        let scene = rt.world.resource::<RenderScene>();
        rays.iter()
            .map(|&(o, d)| {
                let hit = scene.intersect(o, d, f32::INFINITY);
                let entity = hit.map(|h| scene.instances[h.instance as usize].entity);
                (entity, hit, scene.occluded(o, d, 20.0))
            })
            .collect::<Vec<_>>()
    };
    rt.run_frame();
    assert_eq!(rt.world.resource::<RenderScene>().merged_instance_count(), 0);
    let separate = trace(&rt);
    rt.run_frame();
    assert_eq!(
        rt.world.resource::<RenderScene>().merged_instance_count(),
        3,
        "the ball, the box and the mirrored box overlap and did not move"
    );
    let merged = trace(&rt);
    let mut hits = 0;
    for (i, (a, b)) in separate.iter().zip(&merged).enumerate() {
        if [a.0, b.0].iter().any(|e| *e == Some(mover) || *e == Some(far)) || rays[i].0.x > 4.0 {
            continue;
        }
        assert_eq!(a.0, b.0, "ray {i} hit another object");
        assert_eq!(a.2, b.2, "ray {i} occlusion differs");
        if let (Some(x), Some(y)) = (a.1, b.1) {
            hits += 1;
            assert!((x.t - y.t).abs() < 1e-4, "ray {i}: t {} against {}", x.t, y.t);
            assert!(
                (x.geometric_normal - y.geometric_normal).length() < 1e-4,
                "ray {i}: normal {} against {}",
                x.geometric_normal,
                y.geometric_normal
            );
            assert!((x.shading_normal - y.shading_normal).length() < 1e-3, "ray {i}");
        }
    }
    assert!(hits > 250, "most rays hit something ({hits})");
    let struck: std::collections::HashSet<_> = merged.iter().filter_map(|m| m.0).collect();
    for entity in [ball, boxed] {
        assert!(struck.contains(&entity), "{entity:?} was never hit");
    }
}

/// Rays traced as a packet (`RenderScene::intersect_packet`, the pixel loop's 4x4
/// blocks of camera rays) hit what each ray hits alone: the same distance to the bit
/// and the same object, in a scene with moving, instanced and merged objects; as
/// shadow rays (`occluded_packet`) they are blocked where each alone is. Besides
/// camera blocks, packets of 1 to 16 rays in unrelated directions, from inside and
/// outside the objects, check that a ray is never dropped from a packet it diverges
/// from.
#[test]
fn packets_of_rays_hit_what_lone_rays_hit() {
    let mut rt = runtime(64, 48);
    rt.load_gltf(&assets_dir().join("showcase.glb"))
        .expect("asset scene imports");
    // The second frame flattens what did not move; the showcase's emitters move.
    rt.run_frame();
    rt.run_frame();
    let scene = rt.world.resource::<RenderScene>();
    assert!(scene.merged_instance_count() > 0, "the showcase has merged objects");
    let camera = scene.camera.expect("the showcase has a camera");
    let mut packets: Vec<Vec<(glam::Vec3A, glam::Vec3A)>> = Vec::new();
    let (width, height) = (64, 48);
    for by in (0..height).step_by(4) {
        for bx in (0..width).step_by(4) {
            packets.push(
                (0..16)
                    .map(|i| {
                        let (u, v) = ((bx + i % 4) as f32 + 0.5, (by + i / 4) as f32 + 0.5);
                        let aspect = width as f32 / height as f32;
                        (
                            camera.origin,
                            camera.direction(u / width as f32, v / height as f32, aspect),
                        )
                    })
                    .collect(),
            );
        }
    }
    for k in 0..400u32 {
        let f = |m: u32| ((k * m + 17) % 1009) as f32 / 504.5 - 1.0;
        packets.push(
            (0..=(k % 16))
                .map(|i| {
                    let origin = glam::Vec3A::new(f(3 + i), f(7 + i) * 0.5 + 0.5, f(11 + i)) * 3.0;
                    let direction = glam::Vec3A::new(f(13 * (i + 1)), f(17 + 5 * i), f(19 + 3 * i));
                    (origin, direction.normalize_or(glam::Vec3A::Y))
                })
                .collect(),
        );
    }
    let (mut rays, mut hit_count, mut blocked_count) = (0, 0, 0);
    for packet in &packets {
        let mut hits = vec![None; packet.len()];
        scene.intersect_packet(packet, &mut hits);
        for t_max in [2.5, f32::INFINITY] {
            let blocked = scene.occluded_packet(packet, t_max);
            assert_eq!(blocked >> packet.len(), 0, "only the packet's rays are reported");
            for (i, &(origin, direction)) in packet.iter().enumerate() {
                let alone = scene.occluded(origin, direction, t_max);
                assert_eq!(blocked & (1 << i) != 0, alone, "ray {origin} {direction} to {t_max}");
                blocked_count += usize::from(alone && t_max < 3.0);
            }
        }
        for (&(origin, direction), packed) in packet.iter().zip(&hits) {
            rays += 1;
            let alone = scene.intersect(origin, direction, f32::INFINITY);
            match (alone, packed) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    hit_count += 1;
                    assert_eq!(a.t.to_bits(), b.t.to_bits(), "ray {origin} {direction}: t differs");
                    assert_eq!(a.instance, b.instance, "ray {origin} {direction}: another object");
                }
                _ => panic!("ray {origin} {direction}: alone {alone:?}, in a packet {packed:?}"),
            }
        }
    }
    assert!(
        hit_count > rays / 2 && hit_count < rays,
        "{hit_count} of {rays} rays hit: both hits and misses are checked"
    );
    assert!(
        blocked_count > rays / 10 && blocked_count < hit_count,
        "{blocked_count} of {rays} rays are blocked within 2.5 m: both outcomes are checked"
    );
}

/// Rays that start on a convex object (`RenderScene::intersect_packet_from_convex`,
/// which the Whitted integrator uses for the rays glass reflects and refracts) hit what
/// they hit when the object is traced as any other: rays leaving it toward the front
/// of the triangle they start on cannot come back to it, and rays going into it stop
/// at their first hit on it, where they leave, unless something inside it is nearer.
/// Two boxes in one mesh are not convex, and rays leaving one do hit the other, which
/// is why only convex meshes are treated so.
#[test]
fn rays_starting_on_a_convex_object_hit_what_they_would_hit() {
    let mut rt = runtime(16, 16);
    let glass = Material::Dielectric {
        ior: 1.5,
        absorption: Vec3::ZERO,
    };
    let ball_mesh = shapes::icosphere("ball", 1.0, 3);
    let ball_at = Vec3::new(0.0, 1.2, 0.0);
    let ball = add_mesh(&mut rt, ball_mesh.clone(), glass, Transform::from_translation(ball_at));
    let core = add_mesh(
        &mut rt,
        shapes::cuboid("core", Vec3::splat(0.3)),
        diffuse(0.5),
        Transform::from_translation(ball_at),
    );
    let mut boxes_mesh = shapes::cuboid("boxes", Vec3::splat(0.5));
    let second = shapes::cuboid("second", Vec3::splat(0.5));
    let offset = boxes_mesh.positions.len() as u32;
    boxes_mesh
        .positions
        .extend(second.positions.iter().map(|p| *p + Vec3::new(2.0, 0.0, 0.0)));
    boxes_mesh.normals.extend(&second.normals);
    boxes_mesh
        .triangles
        .extend(second.triangles.iter().map(|t| t.map(|i| i + offset)));
    let boxes_at = Vec3::new(2.0, 0.5, 0.0);
    let boxes = add_mesh(
        &mut rt,
        boxes_mesh.clone(),
        glass,
        Transform::from_translation(boxes_at),
    );
    add_mesh(&mut rt, shapes::floor("floor", 6.0), diffuse(0.8), Transform::default());
    add_camera(&mut rt, Vec3::new(0.0, 3.0, 6.0), Vec3::ZERO, 40.0);
    rt.run_frame();
    let scene = rt.world.resource::<RenderScene>();
    let instance_of = |entity| {
        scene
            .instances
            .iter()
            .position(|instance| instance.entity == entity)
            .expect("the object is instanced") as u32
    };
    let (ball, core, boxes) = (instance_of(ball), instance_of(core), instance_of(boxes));
    assert!(scene.instances[ball as usize].blas.convex, "a ball is convex");
    assert!(!scene.instances[boxes as usize].blas.convex, "two boxes are not");
    // From each triangle's centre, rays in many directions toward its front (`side`
    // 1) or its back (-1), starting just off it on that side.
    let rays_from = |mesh: &engine::geometry::Mesh, at: Vec3, side: f32| -> Vec<(glam::Vec3A, glam::Vec3A)> {
        let mut rays = Vec::new();
        for (index, triangle) in mesh.triangles.iter().enumerate() {
            let [a, b, c] = triangle.map(|i| mesh.positions[i as usize] + at);
            let normal = (b - a).cross(c - a).normalize() * side;
            for k in 0..4u32 {
                let f = |m: u32| ((index as u32 * 31 + k * 7 + m).wrapping_mul(2654435761) % 1009) as f32 / 504.5 - 1.0;
                let direction = (Vec3::new(f(1), f(2), f(3)).normalize_or(Vec3::Y) + normal * 1.05).normalize();
                assert!(direction.dot(normal) > 0.0);
                rays.push((((a + b + c) / 3.0 + normal * 1e-4).into(), direction.into()));
            }
        }
        rays
    };
    let hits_of = |rays: &[(glam::Vec3A, glam::Vec3A)], on: Option<RaysOnConvex>| -> Vec<Option<(u32, u32)>> {
        rays.chunks(16)
            .flat_map(|packet| {
                let mut hits = vec![None; packet.len()];
                let mask = (1u32 << packet.len()) - 1;
                match on {
                    Some(on) => {
                        let on = RaysOnConvex {
                            leaving: on.leaving & mask,
                            inside: on.inside & mask,
                            ..on
                        };
                        scene.intersect_packet_from_convex(packet, &[on], &mut hits)
                    }
                    None => scene.intersect_packet(packet, &mut hits),
                }
                hits.into_iter()
                    .map(|hit| hit.map(|hit| (hit.instance, hit.t.to_bits())))
            })
            .collect()
    };
    let on_ball = |leaving, inside| {
        Some(RaysOnConvex {
            instance: ball,
            leaving,
            inside,
        })
    };

    let rays = rays_from(&ball_mesh, ball_at, 1.0);
    let (tested, skipped) = (hits_of(&rays, None), hits_of(&rays, on_ball(u32::MAX, 0)));
    assert_eq!(tested, skipped, "rays out of the ball");
    let hit = tested.iter().flatten().count();
    assert!(
        hit > rays.len() / 4 && hit < rays.len(),
        "{hit} of {} rays hit the floor or the boxes",
        rays.len()
    );
    assert!(tested.iter().flatten().all(|(instance, _)| *instance != ball));

    let rays = rays_from(&ball_mesh, ball_at, -1.0);
    let (tested, exits) = (hits_of(&rays, None), hits_of(&rays, on_ball(0, u32::MAX)));
    assert_eq!(tested, exits, "rays into the ball");
    let on_core = tested
        .iter()
        .flatten()
        .filter(|(instance, _)| *instance == core)
        .count();
    let out = tested
        .iter()
        .flatten()
        .filter(|(instance, _)| *instance == ball)
        .count();
    assert!(
        on_core > 0 && out > rays.len() / 2 && on_core + out == rays.len(),
        "of {} rays into the ball, {out} leave it and {on_core} hit the box inside it",
        rays.len()
    );

    let rays = rays_from(&boxes_mesh, boxes_at, 1.0);
    let back = hits_of(&rays, None)
        .iter()
        .flatten()
        .filter(|(instance, _)| *instance == boxes)
        .count();
    assert!(back > 0, "rays out of one box hit the other");
}
