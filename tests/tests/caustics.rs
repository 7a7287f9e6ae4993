//! Caustic rendering through the real schedule: the once-per-frame light-sample
//! selection, the lookup with its frame transform and cosine correction, and caustics
//! that move and turn with their objects.

use std::f32::consts::PI;
use std::sync::Arc;

use engine::caustics::{
    BakeSettings, CausticEmitter, DepositQuantity, LayoutSettings, LightInterpolation, LightSampleSelection,
    LightSampleSet, SamplePlacement, ValueEncoding, bake_caustic_volume,
};
use engine::geometry::shapes;
use engine::prelude::*;
use engine::render::integrators::Integrator;
use glam::{Quat, Vec3, Vec3A};
use system_tests::{GLASS, add_camera, add_light, add_mesh, diffuse, runtime};

fn bake(
    mesh: &engine::geometry::Mesh,
    light_samples: LightSampleSet,
    resolution: u32,
    photons: u64,
) -> Arc<engine::caustics::CausticVolume> {
    let settings = BakeSettings {
        light_samples: Some(light_samples),
        layout: LayoutSettings::Grid { resolution },
        photons_per_sample: photons,
        encoding: ValueEncoding::F32,
        quantity: DepositQuantity::FacingCentre,
        ..BakeSettings::default()
    };
    Arc::new(bake_caustic_volume(mesh, GLASS, &settings, &|_| {}).expect("bake"))
}

/// The selection is computed once per frame per emitter (not per pixel), follows the
/// object as it turns, and its nearest sample is the brute-force nearest.
#[test]
fn light_samples_are_selected_once_per_frame_and_match_brute_force() {
    let cube = shapes::cuboid("cube", Vec3::splat(0.5));
    let volume = bake(
        &cube,
        LightSampleSet::Geodesic {
            level: 1,
            placement: SamplePlacement::Vertices,
        },
        8,
        1000,
    );
    let directions = volume.header().light_samples.directions();
    let mut rt = runtime(48, 48);
    add_mesh(&mut rt, shapes::floor("floor", 10.0), diffuse(0.8), Transform::IDENTITY);
    let object = add_mesh(&mut rt, cube, GLASS, Transform::from_translation(Vec3::Y));
    let mut emitter = CausticEmitter::new(volume);
    emitter.interpolation = LightInterpolation::Nearest;
    rt.world.entity_mut(object).insert((
        emitter,
        Spin {
            axis: Vec3::new(0.3, 1.0, 0.2).normalize(),
            radians_per_second: 20.0,
            base_rotation: Quat::IDENTITY,
        },
    ));
    let to_light = Vec3::new(0.4, 1.0, -0.3).normalize();
    add_light(&mut rt, to_light, 3.0);
    add_camera(&mut rt, Vec3::new(0.0, 4.0, 5.0), Vec3::Y, 40.0);
    for frame in 1..=6u64 {
        rt.run_frame();
        let selection = rt.world.get::<LightSampleSelection>(object).expect("selection").clone();
        assert_eq!(selection.frame, frame);
        assert_eq!(selection.updates, frame, "one selection per frame for 48x48 pixels");
        let rotation = rt.world.get::<GlobalTransform>(object).expect("global").0.matrix3;
        let local = (rotation.inverse() * Vec3A::from(to_light)).normalize();
        let brute =
            (0..directions.len()).max_by(|&a, &b| directions[a].dot(local).total_cmp(&directions[b].dot(local)));
        assert_eq!(selection.per_light.len(), 1);
        assert_eq!(
            Some(selection.per_light[0].samples[0].sample as usize),
            brute,
            "frame {frame}: nearest sample"
        );
    }
    // Blend mode: three samples around the light, weights summing to 1.
    rt.world
        .get_mut::<CausticEmitter>(object)
        .expect("emitter")
        .interpolation = LightInterpolation::Blend;
    rt.run_frame();
    let selection = rt.world.get::<LightSampleSelection>(object).expect("selection");
    let weights: f32 = selection.per_light[0].samples.iter().map(|s| s.weight).sum();
    assert!(
        (weights - 1.0).abs() < 1e-5 && selection.per_light[0].samples.len() <= 3,
        "{selection:?}"
    );
}

/// A glass ball (r = 1) just above a floor, lit from straight above with E = 3: with
/// caustics off the floor under it is black; with them on it gets the baked value times
/// the cosine correction and E, shaded by the albedo: brighter than the directly lit
/// floor, because the ball focuses the light.
#[test]
fn the_caustic_fills_the_shadow_of_a_glass_ball() {
    let ball = shapes::icosphere("ball", 1.0, 4);
    let volume = bake(&ball, LightSampleSet::Sphere, 48, 400_000);
    let mut rt = runtime(8, 8);
    add_mesh(&mut rt, shapes::floor("floor", 10.0), diffuse(0.8), Transform::IDENTITY);
    let object = add_mesh(
        &mut rt,
        ball,
        GLASS,
        Transform::from_translation(Vec3::new(0.0, 1.01, 0.0)),
    );
    rt.world.entity_mut(object).insert(CausticEmitter::new(volume.clone()));
    add_light(&mut rt, Vec3::Y, 3.0);
    add_camera(&mut rt, Vec3::new(0.0, 4.0, 5.0), Vec3::Y, 40.0);
    let whitted = system_tests::whitted();
    let under = |rt: &Runtime, x: f32| {
        let target = Vec3A::new(x, 0.0, 0.0);
        let origin = target + Vec3A::new(3.0, 0.05, 0.0);
        whitted.radiance(
            rt.world.resource::<RenderScene>(),
            origin,
            (target - origin).normalize(),
        )
    };
    rt.settings_mut().caustics = false;
    rt.run_frame();
    assert!(
        under(&rt, 0.0).max_element() < 1e-6,
        "no caustics: the floor under the ball is in shadow"
    );
    rt.settings_mut().caustics = true;
    rt.run_frame();
    let seen = under(&rt, 0.1);
    // What the volume holds there: D_p = p - c = (0.1, -1.01, 0), cosine N_p . -D_p/|D_p|.
    let d = Vec3A::new(0.1, -1.01, 0.0);
    let cosine = Vec3A::Y.dot(-d.normalize());
    let expected = 0.8 / PI * 3.0 * cosine * volume.value_at(0, d).expect("inside the volume").x;
    assert!(
        (seen.x - expected).abs() < 1e-4 * expected,
        "lookup {} vs volume {expected}",
        seen.x
    );
    let lit = 0.8 / PI * 3.0;
    assert!(
        seen.x > 1.5 * lit,
        "the focused caustic ({}) should outshine direct light ({lit})",
        seen.x
    );
}

/// Moving the object moves its caustic; turning object and light together leaves the
/// caustic the same in the object's frame.
#[test]
fn the_caustic_moves_and_turns_with_its_object() {
    let cube = shapes::cuboid("cube", Vec3::splat(0.6));
    let volume = bake(
        &cube,
        LightSampleSet::Geodesic {
            level: 1,
            placement: SamplePlacement::Vertices,
        },
        24,
        40_000,
    );
    let scene_with = |translation: Vec3, rotation: Quat| {
        let mut rt = runtime(4, 4);
        let object = add_mesh(
            &mut rt,
            cube.clone(),
            GLASS,
            Transform {
                translation,
                rotation,
                scale: Vec3::ONE,
            },
        );
        rt.world.entity_mut(object).insert(CausticEmitter::new(volume.clone()));
        add_light(&mut rt, rotation * Vec3::new(0.3, 1.0, 0.2).normalize(), 2.0);
        add_camera(&mut rt, Vec3::new(0.0, 4.0, 5.0), Vec3::ZERO, 40.0);
        rt.run_frame();
        rt
    };
    let caustic = |rt: &Runtime, p: Vec3A, n: Vec3A| -> Vec3 {
        let scene = rt.world.resource::<RenderScene>();
        scene
            .caustics
            .iter()
            .map(|e| e.irradiance(0, p, n, scene.lights[0].irradiance))
            .sum()
    };
    let probe = Vec3A::new(0.2, -1.0, 0.1);
    let base = scene_with(Vec3::ZERO, Quat::IDENTITY);
    let reference = caustic(&base, probe, Vec3A::Y);
    assert!(reference.x > 0.0, "the probe point should be in the caustic");
    let moved = scene_with(Vec3::new(2.0, 0.0, -1.0), Quat::IDENTITY);
    let shifted = caustic(&moved, probe + Vec3A::new(2.0, 0.0, -1.0), Vec3A::Y);
    assert!(
        (shifted - reference).abs().max_element() < 1e-4 * reference.x,
        "{shifted} vs {reference}"
    );
    let turn = Quat::from_axis_angle(Vec3::new(0.2, 0.1, 1.0).normalize(), 0.7);
    let turned = scene_with(Vec3::ZERO, turn);
    let rotated = caustic(
        &turned,
        Vec3A::from(turn * Vec3::from(probe)),
        Vec3A::from(turn * Vec3::Y),
    );
    assert!(
        (rotated - reference).abs().max_element() < 1e-3 * reference.x,
        "{rotated} vs {reference}"
    );
}

/// The photon-map reference against the analytic answer: under a glass ball (r = 1,
/// centre 2 above the floor) lit from above with E = 1, the caustic power on the floor
/// disk of radius 3 is the analytic Fresnel trace's 2.698 W. The baked volume with the
/// paper's cosine correction is measured against the same reference on the same floor.
#[test]
fn the_photon_map_reference_matches_the_analytic_floor_power() {
    let ball = shapes::icosphere("ball", 1.0, 5);
    let mut rt = runtime(4, 4);
    add_mesh(&mut rt, shapes::floor("floor", 10.0), diffuse(0.8), Transform::IDENTITY);
    let object = add_mesh(
        &mut rt,
        ball.clone(),
        GLASS,
        Transform::from_translation(Vec3::new(0.0, 2.0, 0.0)),
    );
    let volume = bake(&ball, LightSampleSet::Sphere, 64, 1_000_000);
    rt.world.entity_mut(object).insert(CausticEmitter::new(volume));
    add_light(&mut rt, Vec3::Y, 1.0);
    add_camera(&mut rt, Vec3::new(0.0, 4.0, 5.0), Vec3::Y, 40.0);
    rt.run_frame();
    let scene = rt.world.resource::<RenderScene>();
    let map = engine::render::CausticPhotonMap::build(
        scene,
        &engine::render::PhotonMapSettings {
            photons_per_light: 2_000_000,
            radius: 0.03,
            max_bounces: 8,
        },
    );
    let (steps, disk) = (300, 3.0f32);
    let cell = 2.0 * disk / steps as f32;
    let (mut reference, mut baked, mut difference, mut caustic_sum) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let peak = map.irradiance(Vec3A::ZERO, Vec3A::Y).x;
    for i in 0..steps {
        for j in 0..steps {
            let p = Vec3A::new(-disk + (i as f32 + 0.5) * cell, 0.0, -disk + (j as f32 + 0.5) * cell);
            if p.x * p.x + p.z * p.z >= disk * disk {
                continue;
            }
            let e_ref = map.irradiance(p, Vec3A::Y).x;
            let e_vol: f32 = scene
                .caustics
                .iter()
                .map(|e| e.irradiance(0, p, Vec3A::Y, Vec3::ONE).x)
                .sum();
            reference += f64::from(e_ref * cell * cell);
            baked += f64::from(e_vol * cell * cell);
            if e_ref > 0.05 * peak {
                difference += f64::from((e_vol - e_ref).abs());
                caustic_sum += f64::from(e_ref);
            }
        }
    }
    let analytic = system_tests::analytic_caustic_power(-2.0, 3.0);
    let relative_l1 = difference / caustic_sum;
    println!(
        "floor caustic power: photon map {reference:.4} W, baked volume {baked:.4} W, analytic {analytic:.4} W; \
         baked vs photon map relative L1 on the caustic region {relative_l1:.3}"
    );
    assert!(
        (reference / analytic - 1.0).abs() < 0.03,
        "photon map {reference:.4} W vs analytic {analytic:.4} W"
    );
    // Measured 0.067 (64^3 grid, light from above, floor past the focus).
    assert!(
        relative_l1 < 0.15,
        "baked caustic differs from the reference by {relative_l1:.3} (relative L1)"
    );
}

/// A bake whose cancel flag is raised stops before its next light sample with
/// `Cancelled`, and a bake through the cache stores nothing for it.
#[test]
fn a_cancelled_bake_stops_at_the_next_light_sample() {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let cube = shapes::cuboid("cube", Vec3::splat(0.5));
    let settings = BakeSettings {
        light_samples: Some(LightSampleSet::Geodesic {
            level: 1,
            placement: SamplePlacement::Vertices,
        }),
        layout: LayoutSettings::Grid { resolution: 8 },
        photons_per_sample: 1000,
        ..BakeSettings::default()
    };
    let cancel = AtomicBool::new(false);
    let samples = AtomicUsize::new(0);
    let progress = |_| {
        if samples.fetch_add(1, Ordering::Relaxed) + 1 == 3 {
            cancel.store(true, Ordering::Relaxed);
        }
    };
    let watch = engine::caustics::BakeWatch {
        progress: &progress,
        first_toward: None,
        partial: None,
        cancel: Some(&cancel),
    };
    let result = engine::caustics::bake_caustic_volume_watched(&cube, GLASS, &settings, &watch);
    assert!(
        matches!(result, Err(engine::caustics::BakeError::Cancelled)),
        "{:?}",
        result.map(|v| v.sample_count())
    );
    assert_eq!(
        samples.load(Ordering::Relaxed),
        3,
        "42 samples, stopped after the third"
    );

    let dir = tempfile::tempdir().expect("temporary folder");
    let cache = engine::caustics::BakeCache::new(dir.path().join(".baked"));
    cancel.store(true, Ordering::Relaxed);
    let outcome = cache.get_or_bake_watched(&cube, GLASS, &settings, false, &watch);
    assert!(outcome.is_err(), "a cancelled bake is an error");
    let stored = std::fs::read_dir(dir.path().join(".baked")).map_or(0, |entries| entries.count());
    assert_eq!(stored, 0, "nothing is stored for a cancelled bake");
}

/// A progressive bake does the samples nearest the light first, hands over partial
/// volumes after 1, 2, 4, ... samples, and ends bit-identical to a plain bake; a
/// partial volume's selection uses only baked samples (the nearest baked one stands in,
/// turned onto the light, when none of the usual three is baked).
#[test]
fn a_progressive_bake_starts_near_the_light_and_ends_identical() {
    let cube = shapes::cuboid("cube", Vec3::splat(0.5));
    let settings = BakeSettings {
        light_samples: Some(LightSampleSet::Geodesic {
            level: 1,
            placement: SamplePlacement::Vertices,
        }),
        layout: LayoutSettings::Grid { resolution: 12 },
        photons_per_sample: 2000,
        encoding: ValueEncoding::F32,
        ..BakeSettings::default()
    };
    let toward = Vec3A::new(0.3, 1.0, 0.1).normalize();
    let partials = std::sync::Mutex::new(Vec::new());
    let keep = |volume: engine::caustics::CausticVolume| partials.lock().expect("lock").push(volume);
    let watch = engine::caustics::BakeWatch {
        progress: &|_| {},
        first_toward: Some(toward),
        partial: Some(&keep),
        cancel: None,
    };
    let ordered = engine::caustics::bake_caustic_volume_watched(&cube, GLASS, &settings, &watch).expect("bake");
    let plain = bake_caustic_volume(&cube, GLASS, &settings, &|_| {}).expect("bake");
    for s in 0..plain.sample_count() {
        assert_eq!(ordered.sample_values(s), plain.sample_values(s), "sample {s}");
    }
    let partials = partials.into_inner().expect("lock");
    let counts: Vec<usize> = partials.iter().map(|v| v.baked_count()).collect();
    assert_eq!(
        counts,
        vec![1, 2, 4, 8, 16, 32],
        "42 samples: snapshots at powers of two"
    );
    let directions = plain.header().light_samples.directions();
    let nearest = (0..directions.len())
        .max_by(|&a, &b| directions[a].dot(toward).total_cmp(&directions[b].dot(toward)))
        .expect("samples");
    assert!(
        partials[0].is_baked(nearest),
        "the first sample baked is the nearest to the light"
    );

    let first = Arc::new(partials[0].clone());
    let mut rt = runtime(8, 8);
    add_mesh(&mut rt, shapes::floor("floor", 10.0), diffuse(0.8), Transform::IDENTITY);
    let object = add_mesh(&mut rt, cube, GLASS, Transform::from_translation(Vec3::Y));
    rt.world.entity_mut(object).insert(CausticEmitter::new(first));
    let light = add_light(&mut rt, toward.into(), 3.0);
    add_camera(&mut rt, Vec3::new(0.0, 4.0, 5.0), Vec3::Y, 40.0);
    rt.run_frame();
    let selection = rt.world.get::<LightSampleSelection>(object).expect("selection").clone();
    let samples = &selection.per_light[0].samples;
    assert_eq!(samples.len(), 1, "{samples:?}");
    assert_eq!(samples[0].sample as usize, nearest);
    assert!((samples[0].weight - 1.0).abs() < 1e-6);
    // From the other side, the only baked sample stands in, rotated onto the light.
    let opposite = Vec3::new(-0.5, 0.4, -0.7).normalize();
    *rt.world.get_mut::<Transform>(light).expect("light") = Transform::looking_at(opposite, Vec3::ZERO, Vec3::Y);
    rt.run_frame();
    let selection = rt.world.get::<LightSampleSelection>(object).expect("selection");
    let stand_in = selection.per_light[0].samples[0];
    assert_eq!(stand_in.sample as usize, nearest);
    let turned = stand_in.rotation * opposite;
    assert!(
        (turned - Vec3::from(directions[nearest])).length() < 1e-4,
        "the stand-in's rotation takes the light onto its sample: {turned}"
    );

    // Multi-resolution bricks bake progressively too: each snapshot is bricks (the
    // samples not baked yet read zero), and the end is the plain bake's bytes.
    let bricks = BakeSettings {
        multiresolution: Some(engine::caustics::MultiresolutionSettings {
            tolerance: 0.001,
            max_kilobytes_per_sample: None,
        }),
        encoding: ValueEncoding::U8,
        ..settings
    };
    let snapshots = std::sync::Mutex::new(Vec::new());
    let keep = |volume: engine::caustics::CausticVolume| snapshots.lock().expect("lock").push(volume);
    let watch = engine::caustics::BakeWatch {
        progress: &|_| {},
        first_toward: Some(toward),
        partial: Some(&keep),
        cancel: None,
    };
    let cube = shapes::cuboid("cube", Vec3::splat(0.5));
    let ordered = engine::caustics::bake_caustic_volume_watched(&cube, GLASS, &bricks, &watch).expect("bake");
    let plain = bake_caustic_volume(&cube, GLASS, &bricks, &|_| {}).expect("bake");
    assert!(plain.is_multiresolution());
    assert_eq!(ordered.encode(ValueEncoding::U8), plain.encode(ValueEncoding::U8));
    let snapshots = snapshots.into_inner().expect("lock");
    assert_eq!(snapshots.len(), 6);
    let first = &snapshots[0];
    assert!(first.is_multiresolution() && first.is_baked(nearest));
    let unbaked = (0..first.sample_count())
        .find(|&s| !first.is_baked(s))
        .expect("an unbaked sample");
    assert!(first.sample_values(unbaked).iter().flatten().all(|&v| v == 0.0));
    assert_eq!(first.sample_values(nearest), plain.sample_values(nearest));
}

/// Two emitters and two lights at once: every emitter gets a selection per light, and
/// the traced radiance with both lights is the sum of the images with each alone
/// (direct light and caustics are linear in the lights).
#[test]
fn several_emitters_and_lights_add_up() {
    let ball = shapes::icosphere("ball", 0.5, 3);
    let volume = bake(&ball, LightSampleSet::Sphere, 24, 100_000);
    let lights = [(Vec3::new(0.2, 1.0, 0.1), 1.0), (Vec3::new(-0.7, 0.8, 0.3), 2.0)];
    let probe = |which: &[usize], caustics: bool| {
        let mut rt = runtime(4, 4);
        rt.settings_mut().caustics = caustics;
        add_mesh(&mut rt, shapes::floor("floor", 10.0), diffuse(0.8), Transform::IDENTITY);
        let mut balls = Vec::new();
        for x in [-0.8, 0.8] {
            let entity = add_mesh(
                &mut rt,
                ball.clone(),
                GLASS,
                Transform::from_translation(Vec3::new(x, 1.0, 0.0)),
            );
            rt.world.entity_mut(entity).insert(CausticEmitter::new(volume.clone()));
            balls.push(entity);
        }
        for &i in which {
            add_light(&mut rt, lights[i].0, lights[i].1);
        }
        add_camera(&mut rt, Vec3::new(0.0, 4.0, 5.0), Vec3::Y, 40.0);
        rt.run_frame();
        for &entity in &balls {
            let selection = rt.world.get::<LightSampleSelection>(entity).expect("selection");
            assert_eq!(selection.per_light.len(), which.len(), "one selection per light");
        }
        let whitted = system_tests::whitted();
        let scene = rt.world.resource::<RenderScene>();
        assert_eq!(scene.caustics.len(), if caustics { 2 } else { 0 });
        // Floor points under and between the balls, seen from above at a slant.
        [-1.0f32, -0.6, 0.0, 0.5, 0.9].map(|x| {
            let target = Vec3A::new(x, 0.0, 0.2);
            let origin = target + Vec3A::new(0.1, 3.0, 1.0);
            whitted.radiance(scene, origin, (target - origin).normalize()).x
        })
    };
    let (first, second, both) = (probe(&[0], true), probe(&[1], true), probe(&[0, 1], true));
    for k in 0..5 {
        let sum = first[k] + second[k];
        assert!(
            (both[k] - sum).abs() <= 1e-4 * sum.max(1e-3),
            "point {k}: both lights {} vs the sum {sum}",
            both[k]
        );
    }
    let direct_only = probe(&[0, 1], false);
    assert!(
        both.iter().zip(&direct_only).any(|(a, b)| a - b > 1e-3),
        "the caustics must contribute at some probe: {both:?} vs {direct_only:?}"
    );
}
