//! The baked caustics against the photon-map reference through the real schedule: each
//! layout with the light from above and at 45 degrees, and the interpolation modes
//! between light samples (ghosting) and across a sample boundary (popping), and the
//! compact representations against the full tables they are made from.
//!
//! Every error is the relative L1 of the caustic irradiance on the floor,
//! `sum |E_baked - E_ref| / sum E_ref` over the floor points where the reference exceeds
//! 5% of its peak. Bounds are measured values with a margin, and each test also shows
//! that a wrong lookup (the caustic of another light direction, or no cosine
//! correction) scores well above its bound.

use std::sync::Arc;

use bevy_ecs::prelude::Entity;
use engine::caustics::harmonics;
use engine::caustics::{
    BakeSettings, CausticEmitter, CausticVolume, DepositQuantity, LayoutDescription, LayoutSettings,
    LightInterpolation, LightSampleSet, MultiresolutionSettings, SamplePlacement, ValueEncoding, VolumeHeader,
    WAVELET_FAINT_FRACTION, WaveletSettings, bake_caustic_volume,
};
use engine::geometry::shapes;
use engine::prelude::*;
use engine::render::{CausticPhotonMap, PhotonMapSettings};
use glam::{Vec3, Vec3A};
use system_tests::{GLASS, add_camera, add_light, add_mesh, diffuse, runtime};

/// Height of the ball's centre over the floor (m); the ball has radius 1.
const CENTRE_HEIGHT: f32 = 2.0;

/// The region's radius R in ball radii unless a test says otherwise: a grid cube of
/// half-side 4 holds the whole floor caustic at 45 degrees too (the floor point under
/// the centre line is 2.8 m from the centre and the caustic is wider).
const RADIUS_FACTOR: f32 = 4.0;

fn bake(light_samples: LightSampleSet, layout: LayoutSettings, photons: u64) -> Arc<CausticVolume> {
    bake_storing(
        light_samples,
        layout,
        photons,
        DepositQuantity::FacingCentre,
        RADIUS_FACTOR,
    )
}

fn bake_storing(
    light_samples: LightSampleSet,
    layout: LayoutSettings,
    photons: u64,
    quantity: DepositQuantity,
    radius_factor: f32,
) -> Arc<CausticVolume> {
    let settings = BakeSettings {
        light_samples: Some(light_samples),
        layout,
        quantity,
        photons_per_sample: photons,
        encoding: ValueEncoding::F32,
        radius_factor,
        ..BakeSettings::default()
    };
    let ball = shapes::icosphere("ball", 1.0, 4);
    Arc::new(bake_caustic_volume(&ball, GLASS, &settings, &|_| {}).expect("bake"))
}

/// A glass ball over a floor, its emitter reading `volume`, lit toward `to_light`;
/// returns the runtime after one frame and the light.
fn scene(volume: Arc<CausticVolume>, interpolation: LightInterpolation, to_light: Vec3) -> (Runtime, Entity) {
    let mut rt = runtime(4, 4);
    add_mesh(&mut rt, shapes::floor("floor", 12.0), diffuse(0.8), Transform::IDENTITY);
    let ball_entity = add_mesh(
        &mut rt,
        shapes::icosphere("ball", 1.0, 4),
        GLASS,
        Transform::from_translation(Vec3::Y * CENTRE_HEIGHT),
    );
    let mut emitter = CausticEmitter::new(volume);
    emitter.interpolation = interpolation;
    rt.world.entity_mut(ball_entity).insert(emitter);
    let light = add_light(&mut rt, to_light, 1.0);
    add_camera(&mut rt, Vec3::new(0.0, 4.0, 6.0), Vec3::Y, 40.0);
    rt.run_frame();
    (rt, light)
}

/// Floor points (a square of side `2 * half` around `centre`, `steps^2` points).
fn floor_points(centre: Vec3A, half: f32, steps: usize) -> Vec<Vec3A> {
    let cell = 2.0 * half / steps as f32;
    (0..steps * steps)
        .map(|k| {
            let (i, j) = (k / steps, k % steps);
            centre + Vec3A::new(-half + (i as f32 + 0.5) * cell, 0.0, -half + (j as f32 + 0.5) * cell)
        })
        .collect()
}

/// The photon map's caustic irradiance at `points`, for the runtime's current frame.
fn reference(rt: &Runtime, points: &[Vec3A]) -> Vec<f32> {
    let map = CausticPhotonMap::build(
        rt.world.resource::<RenderScene>(),
        &PhotonMapSettings {
            photons_per_light: 2_000_000,
            radius: 0.04,
            max_bounces: 8,
        },
    );
    points.iter().map(|&p| map.irradiance(p, Vec3A::Y).x).collect()
}

/// The baked caustic irradiance at `points` with floor normal `normal`.
fn baked(rt: &Runtime, points: &[Vec3A], normal: impl Fn(Vec3A) -> Vec3A) -> Vec<f32> {
    let scene = rt.world.resource::<RenderScene>();
    points
        .iter()
        .map(|&p| {
            scene
                .caustics
                .iter()
                .map(|e| e.irradiance(0, p, normal(p), Vec3::ONE).x)
                .sum()
        })
        .collect()
}

/// Relative L1 error of `test` on the region where `reference` exceeds 5% of its peak.
fn relative_l1(test: &[f32], reference: &[f32]) -> f32 {
    let peak = reference.iter().copied().fold(0.0, f32::max);
    let (mut difference, mut total) = (0.0f64, 0.0f64);
    for (t, r) in test.iter().zip(reference).filter(|(_, r)| **r > 0.05 * peak) {
        difference += f64::from((t - r).abs());
        total += f64::from(*r);
    }
    (difference / total) as f32
}

/// Where the caustic's centre line meets the floor for light toward `to_light`.
fn caustic_centre(to_light: Vec3) -> Vec3A {
    let d = -to_light.normalize();
    Vec3A::from(Vec3::Y * CENTRE_HEIGHT + d * (CENTRE_HEIGHT / -d.y))
}

/// Shells and grid, light from above and at 45 degrees: bounded error against the photon
/// map; the caustic of the mirrored light direction and a lookup without the cosine
/// correction both score far worse at 45 degrees.
#[test]
fn each_layout_matches_the_photon_map_from_above_and_at_45_degrees() {
    let layouts = test_layouts();
    // Measured: grid 0.111 / 0.095, shells 0.089 / 0.098 (above / 45 degrees); the
    // caustic energy 1.10-1.12 of the reference from above (the cosine toward the
    // centre stands in for the true photon directions) and 1.02-1.03 at 45 degrees.
    let bounds = [[0.16, 0.14], [0.14, 0.14]];
    for ((name, layout, radius_factor), bound) in layouts.into_iter().zip(bounds) {
        let volume = bake_storing(
            LightSampleSet::Sphere,
            layout,
            600_000,
            DepositQuantity::FacingCentre,
            radius_factor,
        );
        for (angle, to_light, bound) in [
            ("above", Vec3::Y, bound[0]),
            ("45 deg", Vec3::new(1.0, 1.0, 0.0), bound[1]),
        ] {
            let (rt, _) = scene(volume.clone(), LightInterpolation::Blend, to_light);
            let points = floor_points(caustic_centre(to_light), 2.5, 100);
            let e_ref = reference(&rt, &points);
            let error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
            let total_baked: f32 = baked(&rt, &points, |_| Vec3A::Y).iter().sum();
            let total_ref: f32 = e_ref.iter().sum();
            println!(
                "{name}, light {angle}: relative L1 {error:.3}, caustic energy in the square {:.3} of the reference",
                total_baked / total_ref
            );
            assert!(
                error < bound,
                "{name}, light {angle}: relative L1 {error:.3} >= {bound}"
            );
            assert!(
                (0.85..1.2).contains(&(total_baked / total_ref)),
                "{name}, light {angle}: caustic energy {:.3} of the reference",
                total_baked / total_ref
            );
            if angle == "45 deg" {
                // No cosine correction: the receiver taken to face the centre.
                let centre = Vec3A::Y * CENTRE_HEIGHT;
                let facing = baked(&rt, &points, |p| (centre - p).normalize());
                let no_cosine = relative_l1(&facing, &e_ref);
                // The frame transform wrong: the mirrored light's caustic.
                let (mirrored, _) = scene(volume.clone(), LightInterpolation::Blend, Vec3::new(-1.0, 1.0, 0.0));
                let wrong_frame = relative_l1(&baked(&mirrored, &points, |_| Vec3A::Y), &e_ref);
                println!("  without the cosine correction {no_cosine:.3}, mirrored light {wrong_frame:.3}");
                assert!(
                    no_cosine > 2.0 * error,
                    "the cosine correction must matter: {no_cosine:.3} vs {error:.3}"
                );
                assert!(
                    wrong_frame > 0.9,
                    "another light's caustic must not match: {wrong_frame:.3}"
                );
            }
        }
    }
}

/// The two layouts compared, each with a region that holds the whole floor caustic at
/// 45 degrees: a 48^3 grid with [`RADIUS_FACTOR`], and 32 shells of 2562 directions in
/// a ball of 5.5 ball radii. A ball of radius 4 cut off the caustic's far end, 6% of
/// its energy, which the grid cube's corners still reach.
fn test_layouts() -> [(&'static str, LayoutSettings, f32); 2] {
    [
        ("grid 48^3", LayoutSettings::Grid { resolution: 48 }, RADIUS_FACTOR),
        (
            "shells 32 x 2562",
            LayoutSettings::Shells {
                count: 32,
                direction_level: 4,
                radii: None,
            },
            5.5,
        ),
    ]
}

/// Directions of the geodesic level-1 samples (the emitter's own order).
fn sample_directions(volume: &CausticVolume) -> Vec<Vec3> {
    volume
        .header()
        .light_samples
        .directions()
        .iter()
        .map(|&d| Vec3::from(d))
        .collect()
}

/// 42 light samples (geodesic level 1, about 20 degrees apart) on a ball: with the light
/// midway between three samples, the aligned blend is closer to the reference than
/// the plain blend (whose three caustics ghost) and the nearest sample; sweeping the
/// light across the boundary between two samples, the largest frame-to-frame change of
/// the caustic is smaller with the blend than with the nearest sample (which pops).
#[test]
fn aligned_blend_reduces_ghosting_and_blend_removes_popping() {
    let volume = bake(
        LightSampleSet::Geodesic {
            level: 1,
            placement: SamplePlacement::Vertices,
        },
        LayoutSettings::Grid { resolution: 40 },
        150_000,
    );
    let directions = sample_directions(&volume);
    // The three samples nearest the zenith tilted a little, and their centroid.
    let probe = Vec3::new(0.3, 1.0, 0.2).normalize();
    let mut nearest: Vec<usize> = (0..directions.len()).collect();
    nearest.sort_by(|&a, &b| directions[b].dot(probe).total_cmp(&directions[a].dot(probe)));
    let (a, b, c) = (directions[nearest[0]], directions[nearest[1]], directions[nearest[2]]);
    let between = (a + b + c).normalize();

    let points = floor_points(caustic_centre(between), 2.5, 90);
    let mut errors = Vec::new();
    let mut e_ref = Vec::new();
    for mode in [
        LightInterpolation::Nearest,
        LightInterpolation::Blend,
        LightInterpolation::Aligned,
    ] {
        let (rt, _) = scene(volume.clone(), mode, between);
        if e_ref.is_empty() {
            e_ref = reference(&rt, &points);
        }
        errors.push(relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref));
    }
    println!(
        "light midway between samples {a:.3}, {b:.3}, {c:.3}: relative L1 nearest {:.3}, blend {:.3}, aligned {:.3}",
        errors[0], errors[1], errors[2]
    );
    assert!(
        errors[2] < 0.8 * errors[1],
        "aligned {:.3} should beat blend {:.3}",
        errors[2],
        errors[1]
    );
    // Measured 0.834, 0.677 and 0.102.
    assert!(errors[2] < 0.2, "aligned blend error {:.3}", errors[2]);

    // Popping: sweep from 30% to 70% of the way from sample a to sample b in 40 steps.
    let sweep_points = floor_points(caustic_centre((a + b).normalize()), 2.0, 40);
    let mut largest_jumps = Vec::new();
    for mode in [LightInterpolation::Nearest, LightInterpolation::Blend] {
        let (mut rt, light) = scene(volume.clone(), mode, a);
        let mut previous: Option<Vec<f32>> = None;
        let mut largest = 0.0f32;
        for step in 0..=40 {
            let t = 0.3 + 0.4 * step as f32 / 40.0;
            let to_light = a.lerp(b, t).normalize();
            *rt.world.get_mut::<Transform>(light).expect("light transform") =
                Transform::looking_at(to_light, Vec3::ZERO, Vec3::Y);
            rt.run_frame();
            let now = baked(&rt, &sweep_points, |_| Vec3A::Y);
            if let Some(before) = &previous {
                let change: f32 = now.iter().zip(before).map(|(x, y)| (x - y).abs()).sum();
                let total: f32 = now.iter().sum();
                largest = largest.max(change / total.max(1e-12));
            }
            previous = Some(now);
        }
        largest_jumps.push(largest);
    }
    // Measured 1.42 (the caustic jumps to the other sample's) and 0.014.
    println!(
        "largest frame-to-frame change of the caustic over a 0.4-sample sweep: nearest {:.3}, blend {:.3}",
        largest_jumps[0], largest_jumps[1]
    );
    assert!(
        largest_jumps[1] < 0.25 * largest_jumps[0],
        "blend {:.3} should change far less per step than nearest {:.3}",
        largest_jumps[1],
        largest_jumps[0]
    );
}

/// Beyond the paper: directional storage (fluence plus where the light comes from)
/// against the paper's centre-facing irradiance, same layouts and light angles. The
/// receiver's own normal replaces the guess that light comes from the centre.
#[test]
fn directional_storage_matches_the_photon_map_better() {
    let layouts = test_layouts();
    for (name, layout, radius_factor) in layouts {
        let paper = bake_storing(
            LightSampleSet::Sphere,
            layout.clone(),
            600_000,
            DepositQuantity::FacingCentre,
            radius_factor,
        );
        let directional = bake_storing(
            LightSampleSet::Sphere,
            layout,
            600_000,
            DepositQuantity::Directional,
            radius_factor,
        );
        for (angle, to_light) in [("above", Vec3::Y), ("45 deg", Vec3::new(1.0, 1.0, 0.0))] {
            let points = floor_points(caustic_centre(to_light), 2.5, 100);
            let (rt, _) = scene(paper.clone(), LightInterpolation::Blend, to_light);
            let e_ref = reference(&rt, &points);
            let total_ref: f32 = e_ref.iter().sum();
            let e_paper = baked(&rt, &points, |_| Vec3A::Y);
            let (rt, _) = scene(directional.clone(), LightInterpolation::Blend, to_light);
            let e_directional = baked(&rt, &points, |_| Vec3A::Y);
            let (paper_error, directional_error) = (relative_l1(&e_paper, &e_ref), relative_l1(&e_directional, &e_ref));
            let energy = |e: &[f32]| e.iter().sum::<f32>() / total_ref;
            println!(
                "{name}, light {angle}: relative L1 centre-facing {paper_error:.3} (energy {:.3}), \
                 directional {directional_error:.3} (energy {:.3})",
                energy(&e_paper),
                energy(&e_directional)
            );
            // Measured: grid 0.070 / 0.026, shells 0.058 / 0.029 (above / 45 degrees),
            // against 0.111 / 0.095 and 0.089 / 0.098 centre-facing; energy 0.986-0.999,
            // within the 2% the issue asks.
            assert!(
                directional_error < 0.75 * paper_error && directional_error < 0.1,
                "{name}, light {angle}: directional {directional_error:.3} vs centre-facing {paper_error:.3}"
            );
            assert!(
                (0.98..1.02).contains(&energy(&e_directional)),
                "{name}, light {angle}: directional energy {:.3}, not within 2%",
                energy(&e_directional)
            );
        }
    }
}

/// A light with a size (`SunDisk`): radius 0 gives exactly the directional caustic; a
/// 4-degree radius blurs it (lower peak) and conserves its power within 2%, and it
/// matches the photon map lit by the same cone.
#[test]
fn a_light_with_a_size_blurs_the_caustic_and_keeps_its_power() {
    let volume = geodesic_ball();
    let to_light = Vec3::new(0.3, 1.0, 0.2).normalize();
    let points = floor_points(caustic_centre(to_light), 2.5, 90);
    let with_radius = |radius: Option<f32>| {
        let (mut rt, light) = scene(volume.clone(), LightInterpolation::Blend, to_light);
        if let Some(radius) = radius {
            rt.world
                .entity_mut(light)
                .insert(engine::scene::SunDisk { angular_radius: radius });
            rt.run_frame();
        }
        let e = baked(&rt, &points, |_| Vec3A::Y);
        (rt, e)
    };
    let (point_rt, point) = with_radius(None);
    let point_error = relative_l1(&point, &reference(&point_rt, &points));
    let (_, zero) = with_radius(Some(0.0));
    assert_eq!(point, zero, "radius 0 is the directional light");
    let (rt, blurred) = with_radius(Some(4f32.to_radians()));
    let peak = |e: &[f32]| e.iter().copied().fold(0.0, f32::max);
    let total = |e: &[f32]| e.iter().sum::<f32>();
    let e_ref = reference(&rt, &points);
    let power = total(&blurred) / total(&point);
    let error = relative_l1(&blurred, &e_ref);
    println!(
        "4-degree light: peak {:.3} -> {:.3}, power ratio {power:.4}, relative L1 against the photon map of the cone \
         {error:.3} (the directional light against its own: {point_error:.3})",
        peak(&point),
        peak(&blurred)
    );
    assert!(peak(&blurred) < 0.9 * peak(&point), "the cone blurs the caustic");
    assert!((power - 1.0).abs() < 0.02, "power ratio {power}");
    // Measured 0.348, the directional light against its own reference 0.370.
    assert!(
        error < 0.45 && error < point_error + 0.1,
        "against the reference: {error:.3} (directional {point_error:.3})"
    );
}

/// Interpolating wavelets (a representation beyond the paper) of the baked
/// ball's 48^3 grid: every lookup is within the stated tolerance of the full table, the
/// caustic against the photon map is nearly the full table's, the wavelets take a
/// fraction of its memory, and baking with the setting stores what converting the full
/// table makes.
#[test]
fn wavelets_keep_the_caustic_within_their_tolerance() {
    let grid = LayoutSettings::Grid { resolution: 48 };
    let full = bake(LightSampleSet::Sphere, grid.clone(), 600_000);
    let peak = full.sample_values(0).iter().flatten().fold(0.0f32, |m, &v| m.max(v));
    let to_light = Vec3::new(1.0, 1.0, 0.0);
    let points = floor_points(caustic_centre(to_light), 2.5, 100);
    let (rt, _) = scene(full.clone(), LightInterpolation::Blend, to_light);
    let e_ref = reference(&rt, &points);
    let full_error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
    for (tolerance, most_memory, most_loss) in [(0.01, 0.06, 0.005), (0.03, 0.025, 0.01)] {
        let wavelets = Arc::new(full.to_wavelets(tolerance).expect("a grid volume"));
        assert!(wavelets.is_wavelets());
        for k in 0..20_000 {
            let t = k as f32 / 20_000.0;
            let point = full.centre()
                + Vec3A::new(
                    7.9 * ((t * 7.31).fract() - 0.5),
                    7.9 * ((t * 13.17).fract() - 0.5),
                    7.9 * (t - 0.5),
                );
            let (a, b) = (full.value_at(0, point), wavelets.value_at(0, point));
            let (a, b) = (a.expect("inside"), b.expect("inside"));
            // Each cell's transform is within `tolerance R` of the full table's (R: the
            // peak's transform); blended (`sqrt(v + c)` is concave), the light is within
            // this of the full table's.
            let faint = WAVELET_FAINT_FRACTION * peak;
            let range = (peak + faint).sqrt() - faint.sqrt();
            let bound = ((a.max(Vec3::ZERO) + faint).powf(0.5) * 2.0 * tolerance * range
                + Vec3::splat((tolerance * range).powi(2)))
                * 1.001
                + 1e-6 * peak;
            assert!(
                (a - b).abs().cmple(bound).all(),
                "tolerance {tolerance}: {a} vs {b} at {point}, bound {bound}"
            );
        }
        let (rt, _) = scene(wavelets.clone(), LightInterpolation::Blend, to_light);
        let error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
        let memory = wavelets.memory_bytes() as f64 / full.memory_bytes() as f64;
        let bricks = full
            .to_multiresolution(tolerance, ValueEncoding::U8)
            .expect("a grid volume");
        println!(
            "wavelets, tolerance {tolerance}: relative L1 {error:.4} (full table {full_error:.4}), memory {memory:.3} \
             of the table (8-bit bricks at the same tolerance: {:.3})",
            bricks.memory_bytes() as f64 / full.memory_bytes() as f64
        );
        assert!(
            (error - full_error).abs() < most_loss,
            "tolerance {tolerance}: {error:.4} vs {full_error:.4}"
        );
        assert!(memory < most_memory, "tolerance {tolerance}: {memory:.3} of the table");
    }
    // The bake setting stores what the conversion makes, for directional storage too.
    let settings = |wavelets| BakeSettings {
        light_samples: Some(LightSampleSet::Sphere),
        layout: LayoutSettings::Grid { resolution: 24 },
        photons_per_sample: 40_000,
        quantity: DepositQuantity::Directional,
        encoding: ValueEncoding::F32,
        wavelets,
        ..BakeSettings::default()
    };
    let ball = shapes::icosphere("ball", 1.0, 3);
    let dense = bake_caustic_volume(&ball, GLASS, &settings(None), &|_| {}).expect("bake");
    let baked_wavelets = bake_caustic_volume(
        &ball,
        GLASS,
        &settings(Some(WaveletSettings {
            tolerance: 0.003,
            max_kilobytes_per_sample: None,
        })),
        &|_| {},
    )
    .expect("bake");
    assert!(baked_wavelets.is_wavelets() && baked_wavelets.is_directional());
    assert_eq!(
        baked_wavelets.encode(ValueEncoding::F32),
        dense.to_wavelets(0.003).expect("grid").encode(ValueEncoding::F32)
    );
    // A budget: the bake raises the tolerance until the sample fits. (Blocks next to
    // the focus keep the asked tolerance, which limits how far a budget goes on this
    // small grid; measured: 97.6 kB at 0.003, 82.8 kB at 0.026 within 88.7 kB.)
    let budget = baked_wavelets.memory_bytes() as f32 / 1.1 / 1e3;
    let budgeted = bake_caustic_volume(
        &ball,
        GLASS,
        &settings(Some(WaveletSettings {
            tolerance: 0.003,
            max_kilobytes_per_sample: Some(budget),
        })),
        &|_| {},
    )
    .expect("bake");
    assert!(budgeted.memory_bytes() as f32 <= budget * 1e3);
    assert!(budgeted.multiresolution_tolerance().expect("wavelets") > 0.003);
}

/// Multi-resolution bricks of the baked ball's 48^3 grid: every lookup is
/// within the stated tolerance of the full table (`tolerance * peak`: trilinear weights
/// sum to 1), the caustic against the photon map is nearly as good as the full table's,
/// and the bricks take a fraction of its memory. Baking with the setting gives the same bytes as
/// converting the full table.
#[test]
fn multiresolution_bricks_keep_the_caustic_within_their_tolerance() {
    let grid = LayoutSettings::Grid { resolution: 48 };
    let full = bake(LightSampleSet::Sphere, grid.clone(), 600_000);
    let peak = full.sample_values(0).iter().flatten().fold(0.0f32, |m, &v| m.max(v));
    let to_light = Vec3::new(1.0, 1.0, 0.0);
    let points = floor_points(caustic_centre(to_light), 2.5, 100);
    let (rt, _) = scene(full.clone(), LightInterpolation::Blend, to_light);
    let e_ref = reference(&rt, &points);
    let full_error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
    // Measured: 0.0950 for the table; 0.0972 at 0.105 of its memory (tolerance 0.001),
    // 0.1030 at 0.041 (0.003), 0.1139 at 0.013 (0.01). Constant blocks (before the
    // nodes) measured 0.0950 at 0.131, 0.0971 at 0.040 and 0.177 at 0.012, and showed
    // steps in the faint light.
    for (tolerance, most_memory, most_loss) in [(0.001, 0.2, 0.005), (0.003, 0.1, 0.01), (0.01, 0.05, 0.0)] {
        let bricks = Arc::new(
            full.to_multiresolution(tolerance, ValueEncoding::F32)
                .expect("a grid volume"),
        );
        assert!(bricks.is_multiresolution());
        for k in 0..20_000 {
            // Points through the whole cube [-4, 4]^3 around the centre.
            let t = k as f32 / 20_000.0;
            let point = full.centre()
                + Vec3A::new(
                    7.9 * ((t * 7.31).fract() - 0.5),
                    7.9 * ((t * 13.17).fract() - 0.5),
                    7.9 * (t - 0.5),
                );
            let (a, b) = (full.value_at(0, point), bricks.value_at(0, point));
            let (a, b) = (a.expect("inside"), b.expect("inside"));
            assert!(
                (a - b).abs().max_element() <= tolerance * peak * 1.001,
                "tolerance {tolerance}: {a} vs {b} at {point}"
            );
        }
        let (rt, _) = scene(bricks.clone(), LightInterpolation::Blend, to_light);
        let error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
        let memory = bricks.memory_bytes() as f64 / full.memory_bytes() as f64;
        println!(
            "tolerance {tolerance}: relative L1 {error:.4} (full table {full_error:.4}), memory {memory:.3} of the table"
        );
        if tolerance < 0.005 {
            assert!(
                (error - full_error).abs() < most_loss,
                "tolerance {tolerance}: {error:.4} vs {full_error:.4}"
            );
        } else {
            assert!(error > full_error + 0.01, "a coarse tolerance must show: {error:.4}");
        }
        assert!(
            memory < most_memory,
            "tolerance {tolerance}: {memory:.3} of the full table"
        );
        let back = CausticVolume::decode(&bricks.encode(ValueEncoding::F16)).expect("bricks decode");
        assert!(back.is_multiresolution());
        assert_eq!(back.encode(ValueEncoding::F32), bricks.encode(ValueEncoding::F32));
    }
    // Directional storage in bricks: the vectors are bricked within the same tolerance
    // of their own peak, and the caustic stays that of the full directional table.
    // Measured: 0.0301 against 0.0263 at 0.100 of the memory (constant blocks: 0.0264
    // at 0.124).
    let directional = bake_storing(
        LightSampleSet::Sphere,
        grid,
        600_000,
        DepositQuantity::Directional,
        RADIUS_FACTOR,
    );
    let bricked = Arc::new(
        directional
            .to_multiresolution(0.001, ValueEncoding::F32)
            .expect("a grid volume"),
    );
    let errors: Vec<f32> = [directional.clone(), bricked.clone()]
        .into_iter()
        .map(|volume| {
            let (rt, _) = scene(volume, LightInterpolation::Blend, to_light);
            relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref)
        })
        .collect();
    let memory = bricked.memory_bytes() as f64 / directional.memory_bytes() as f64;
    println!(
        "directional, tolerance 0.001: relative L1 {:.4} (full table {:.4}), memory {memory:.3} of the table",
        errors[1], errors[0]
    );
    assert!((errors[1] - errors[0]).abs() < 0.005, "{errors:?}");
    assert!(memory < 0.2, "{memory:.3} of the directional table");
    // 8-bit bricks (codes against each brick's peak, signed for the vectors): a quarter
    // of the bricks' cell memory, and the same caustic within 0.005. Measured: 0.0972 at
    // 0.035 of the table, directional 0.0303 at 0.034.
    for (volume, full_error) in [(&full, full_error), (&directional, errors[0])] {
        let coded = Arc::new(
            volume
                .to_multiresolution(0.001, ValueEncoding::U8)
                .expect("a grid volume"),
        );
        let (rt, _) = scene(coded.clone(), LightInterpolation::Blend, to_light);
        let error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
        let memory = coded.memory_bytes() as f64 / volume.memory_bytes() as f64;
        println!(
            "8-bit bricks{}, tolerance 0.001: relative L1 {error:.4} (full table {full_error:.4}), memory {memory:.3} of the table",
            if volume.is_directional() { ", directional" } else { "" }
        );
        assert!(
            (error - full_error).abs() < 0.005,
            "8-bit bricks: {error:.4} vs {full_error:.4}"
        );
        assert!(memory < 0.06, "8-bit bricks: {memory:.3} of the table");
    }
    // The bake setting stores what the conversion makes.
    let settings = |multiresolution| BakeSettings {
        light_samples: Some(LightSampleSet::Sphere),
        layout: LayoutSettings::Grid { resolution: 24 },
        photons_per_sample: 40_000,
        encoding: ValueEncoding::F32,
        multiresolution,
        ..BakeSettings::default()
    };
    let ball = shapes::icosphere("ball", 1.0, 3);
    let tolerance = 0.01;
    let dense = bake_caustic_volume(&ball, GLASS, &settings(None), &|_| {}).expect("bake");
    let sparse = bake_caustic_volume(
        &ball,
        GLASS,
        &settings(Some(MultiresolutionSettings {
            tolerance,
            max_kilobytes_per_sample: None,
        })),
        &|_| {},
    )
    .expect("bake");
    assert_eq!(
        sparse.encode(ValueEncoding::F32),
        dense
            .to_multiresolution(tolerance, ValueEncoding::F32)
            .expect("grid")
            .encode(ValueEncoding::F32)
    );
    // A memory budget: the bake raises the tolerance until each sample fits.
    let eight_bit = |multiresolution| BakeSettings {
        encoding: ValueEncoding::U8,
        ..settings(Some(multiresolution))
    };
    let unbudgeted = bake_caustic_volume(
        &ball,
        GLASS,
        &eight_bit(MultiresolutionSettings {
            tolerance: 0.0001,
            max_kilobytes_per_sample: None,
        }),
        &|_| {},
    )
    .expect("bake");
    let budget = unbudgeted.memory_bytes() as f32 / 2.0 / 1e3;
    let budgeted = bake_caustic_volume(
        &ball,
        GLASS,
        &eight_bit(MultiresolutionSettings {
            tolerance: 0.0001,
            max_kilobytes_per_sample: Some(budget),
        }),
        &|_| {},
    )
    .expect("bake");
    let kept = budgeted.multiresolution_tolerance().expect("bricks");
    println!(
        "budget {budget:.1} kB: {:.1} kB at tolerance {kept:.5} (unbudgeted {:.1} kB at 0.0001)",
        budgeted.memory_bytes() as f32 / 1e3,
        unbudgeted.memory_bytes() as f32 / 1e3
    );
    assert!(budgeted.memory_bytes() as f32 <= budget * 1e3, "over the budget");
    assert!(kept > 0.0001 && kept < 0.5, "tolerance {kept}");
    assert_eq!(unbudgeted.multiresolution_tolerance(), Some(0.0001));
}

/// The ball baked for 162 light directions (geodesic level 2, 40^3 grid), shared by the
/// tests that fit harmonics or light with a size to it.
fn geodesic_ball() -> Arc<CausticVolume> {
    static VOLUME: std::sync::OnceLock<Arc<CausticVolume>> = std::sync::OnceLock::new();
    VOLUME
        .get_or_init(|| {
            bake(
                LightSampleSet::Geodesic {
                    level: 2,
                    placement: SamplePlacement::Vertices,
                },
                LayoutSettings::Grid { resolution: 40 },
                60_000,
            )
        })
        .clone()
}

/// Spherical harmonics over light directions: a synthetic field that turns
/// with the light is fitted within its stated residual at the light samples, and the
/// fit turns with it exactly under a symmetry of the sample set; on the baked ball the
/// fits' floor caustic approaches the sample blend's as the order grows, in a fraction
/// of its tables, and a light with a size keeps its power within 2%.
#[test]
fn harmonics_fit_the_light_samples_turn_with_the_light_and_keep_a_lights_power() {
    // A smooth synthetic field: a blob on the far side from the light, as a lens makes.
    let header = VolumeHeader {
        centre: [0.0, 0.0, 0.0],
        bounding_radius: 1.0,
        layout: LayoutDescription::Grid {
            resolution: 12,
            half_extent: 4.0,
        },
        light_samples: LightSampleSet::Geodesic {
            level: 2,
            placement: SamplePlacement::Vertices,
        },
        quantity: DepositQuantity::FacingCentre,
        photons_per_sample: 1000,
        max_bounces: 4,
        harmonics: None,
        components: None,
        shell_harmonics: None,
    };
    let blank = CausticVolume::new(header.clone(), vec![[0.0; 3]; 162 * 12usize.pow(3)]).expect("consistent");
    let field = |to_light: Vec3A, p: Vec3A| (-(p + 2.0 * to_light).length_squared() / 4.0).exp();
    let cells: Vec<Vec3A> = (0..12usize.pow(3)).map(|c| blank.layout().sample_position(c)).collect();
    let values: Vec<[f32; 3]> = header
        .light_samples
        .directions()
        .iter()
        .flat_map(|&d| cells.iter().map(move |&p| [field(d, p); 3]))
        .collect();
    let samples = CausticVolume::new(header, values).expect("consistent");
    let fitted = Arc::new(samples.to_harmonics(5).expect("162 samples determine order 5"));
    assert_eq!(fitted.table_count(), 36);
    assert!(fitted.to_harmonics(5).is_err(), "harmonics of harmonics");
    let roundtrip = CausticVolume::decode(&fitted.encode(ValueEncoding::F16)).expect("decodes");
    assert_eq!(roundtrip.harmonics_order(), Some(5));
    // Residual at the samples, through the scene's lookup (the emitter at the origin
    // frame of a ball two metres up: points relative to its centre).
    let to_light = Vec3::new(0.3, 1.0, 0.2).normalize();
    let turned = Vec3::new(-to_light.x, to_light.y, -to_light.z);
    let points = floor_points(caustic_centre(to_light), 2.5, 40);
    let (rt, _) = scene(fitted.clone(), LightInterpolation::Blend, to_light);
    let fit_at = baked(&rt, &points, |_| Vec3A::Y);
    let truth: Vec<f32> = points
        .iter()
        .map(|&p| {
            let d = p - Vec3A::Y * CENTRE_HEIGHT;
            field(Vec3A::from(to_light), d) * Vec3A::Y.dot(-d.normalize()).max(0.0)
        })
        .collect();
    let residual = relative_l1(&fit_at, &truth);
    // The 180-degree turn about the vertical axis maps the geodesic samples and the grid
    // onto themselves: the fit at the turned light, read at the turned points, is the same.
    let (rt_turned, _) = scene(fitted, LightInterpolation::Blend, turned);
    let turned_points: Vec<Vec3A> = points.iter().map(|p| Vec3A::new(-p.x, p.y, -p.z)).collect();
    let fit_turned = baked(&rt_turned, &turned_points, |_| Vec3A::Y);
    let asymmetry = fit_at
        .iter()
        .zip(&fit_turned)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max)
        / fit_at.iter().copied().fold(0.0, f32::max);
    println!("synthetic field, order 5: relative L1 {residual:.4} against the field, asymmetry {asymmetry:.2e}");
    assert!(residual < 0.05, "residual {residual}");
    assert!(asymmetry < 1e-4, "asymmetry {asymmetry}");

    // The baked ball: fits of orders 5, 8 and 11 against the blend of the samples, all
    // against the photon map. The caustic of a lens is sharp over light directions too:
    // low orders blur it. Measured: blend 0.370; orders 5, 8, 11: 0.473, 0.448, 0.410.
    let volume = geodesic_ball();
    let points = floor_points(caustic_centre(to_light), 2.5, 90);
    let (rt, _) = scene(volume.clone(), LightInterpolation::Blend, to_light);
    let e_ref = reference(&rt, &points);
    let blend_error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
    let mut errors = Vec::new();
    for order in [5, 8, 11] {
        let fit = Arc::new(
            volume
                .to_harmonics(order)
                .expect("162 samples determine up to 144 coefficients"),
        );
        let memory = fit.memory_bytes() as f64 / volume.memory_bytes() as f64;
        let expected = harmonics::coefficient_count(order) as f64 / 162.0;
        assert!(
            (memory - expected).abs() < 1e-3,
            "order {order}: {memory:.3} of the memory"
        );
        let (rt, _) = scene(fit, LightInterpolation::Blend, to_light);
        let error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
        println!(
            "ball, order {order} ({} tables, {memory:.3} of the 162 samples' memory): relative L1 {error:.3} \
             (sample blend {blend_error:.3})",
            harmonics::coefficient_count(order)
        );
        errors.push(error);
    }
    assert!(errors[0] < 0.55 && errors[2] < errors[0] - 0.03, "{errors:?}");
    assert!(
        errors[2] < blend_error + 0.08,
        "order 11: {errors:?} vs {blend_error:.3}"
    );
    // A light with a size: the zonal convolution. Radius 0 is the directional light; 8
    // degrees blurs the caustic and keeps its power within 2% (measured 0.987; the
    // samples' 19-direction cone keeps 0.995).
    let (mut rt, light) = scene(
        Arc::new(volume.to_harmonics(5).expect("order 5")),
        LightInterpolation::Blend,
        to_light,
    );
    let point = baked(&rt, &points, |_| Vec3A::Y);
    rt.world
        .entity_mut(light)
        .insert(engine::scene::SunDisk { angular_radius: 0.0 });
    rt.run_frame();
    assert_eq!(
        baked(&rt, &points, |_| Vec3A::Y),
        point,
        "radius 0 is the directional light"
    );
    rt.world.entity_mut(light).insert(engine::scene::SunDisk {
        angular_radius: 8f32.to_radians(),
    });
    rt.run_frame();
    let blurred = baked(&rt, &points, |_| Vec3A::Y);
    let peak = |e: &[f32]| e.iter().copied().fold(0.0, f32::max);
    let power = blurred.iter().sum::<f32>() / point.iter().sum::<f32>();
    println!(
        "order 5, 8-degree light: peak {:.3} -> {:.3}, power ratio {power:.4}",
        peak(&point),
        peak(&blurred)
    );
    assert!(peak(&blurred) < 0.97 * peak(&point), "the cone blurs the caustic");
    assert!((power - 1.0).abs() < 0.02, "power ratio {power}");
}

/// Principal components across the light samples (beyond the paper): with
/// every component kept the selection onto the basis reproduces the sample blend, and
/// fewer components trade the floor caustic's error for memory; a light with a size
/// keeps its power.
#[test]
fn principal_components_reproduce_the_samples_and_trade_error_for_memory() {
    let volume = geodesic_ball();
    let to_light = Vec3::new(0.3, 1.0, 0.2).normalize();
    let points = floor_points(caustic_centre(to_light), 2.5, 90);
    let (rt, _) = scene(volume.clone(), LightInterpolation::Blend, to_light);
    let blend = baked(&rt, &points, |_| Vec3A::Y);
    let e_ref = reference(&rt, &points);
    let blend_error = relative_l1(&blend, &e_ref);
    // All 161 components: the same caustic as the samples, to float error.
    let all = Arc::new(volume.to_components(161).expect("161 of 162"));
    let (rt_all, _) = scene(all, LightInterpolation::Blend, to_light);
    let same = relative_l1(&baked(&rt_all, &points, |_| Vec3A::Y), &blend);
    assert!(same < 1e-3, "all components against the blend: {same}");
    // Measured: 8, 16, 32 components score 0.662, 0.542, 0.462 (blend 0.370; harmonics
    // of order 5, 36 tables, 0.473).
    let mut errors = Vec::new();
    for count in [8, 16, 32] {
        let fit = Arc::new(volume.to_components(count).expect("components"));
        let memory = fit.memory_bytes() as f64 / volume.memory_bytes() as f64;
        assert!((memory - f64::from(count + 1) / 162.0).abs() < 1e-3, "{memory}");
        let roundtrip = CausticVolume::decode(&fit.encode(ValueEncoding::F16)).expect("decodes");
        assert_eq!(roundtrip.components(), fit.components());
        let (rt, _) = scene(fit, LightInterpolation::Blend, to_light);
        let error = relative_l1(&baked(&rt, &points, |_| Vec3A::Y), &e_ref);
        println!(
            "{count} components ({} tables, {memory:.3} of the samples' memory): relative L1 {error:.3} (sample blend \
             {blend_error:.3})",
            count + 1
        );
        errors.push(error);
    }
    assert!(errors[2] < errors[0], "{errors:?}");
    // A light with a size reads the same basis.
    let (mut rt, light) = scene(
        Arc::new(volume.to_components(32).expect("32")),
        LightInterpolation::Blend,
        to_light,
    );
    let point = baked(&rt, &points, |_| Vec3A::Y);
    rt.world.entity_mut(light).insert(engine::scene::SunDisk {
        angular_radius: 4f32.to_radians(),
    });
    rt.run_frame();
    let power = baked(&rt, &points, |_| Vec3A::Y).iter().sum::<f32>() / point.iter().sum::<f32>();
    println!("32 components, 4-degree light: power ratio {power:.4}");
    assert!((power - 1.0).abs() < 0.02, "power ratio {power}");
}

/// Spherical harmonics per shell per light sample (the paper's second SH variant):
/// the fits keep `(order + 1)^2` of each shell's 642 values, come closer to
/// the full shells as the order grows (order 15 within 8% of them), and stay further
/// from the photon map than the full shells (the fit rings and blurs over the shell's
/// directions, as the paper found).
#[test]
fn shell_harmonics_keep_a_fraction_of_the_shells_and_blur_the_caustic() {
    let layout = LayoutSettings::Shells {
        count: 32,
        direction_level: 3,
        radii: None,
    };
    let volume = bake(LightSampleSet::Sphere, layout, 300_000);
    let to_light = Vec3::new(1.0, 1.0, 0.0);
    let points = floor_points(caustic_centre(to_light), 2.5, 80);
    let (rt, _) = scene(volume.clone(), LightInterpolation::Blend, to_light);
    let e_ref = reference(&rt, &points);
    let full = baked(&rt, &points, |_| Vec3A::Y);
    let full_error = relative_l1(&full, &e_ref);
    let mut errors = Vec::new();
    for order in [5, 11, 15] {
        let fit = Arc::new(
            volume
                .to_shell_harmonics(order)
                .expect("642 directions determine order 15"),
        );
        let stored =
            fit.bytes_per_sample(ValueEncoding::F32) as f64 / volume.bytes_per_sample(ValueEncoding::F32) as f64;
        assert!(
            (stored - harmonics::coefficient_count(order) as f64 / 642.0).abs() < 1e-9,
            "order {order}: {stored}"
        );
        let (rt, _) = scene(fit, LightInterpolation::Blend, to_light);
        let read = baked(&rt, &points, |_| Vec3A::Y);
        let (error, from_full) = (relative_l1(&read, &e_ref), relative_l1(&read, &full));
        println!(
            "shell SH {order} ({stored:.3} of the shells' values): relative L1 {error:.3} against the photon map \
             (full shells {full_error:.3}), {from_full:.3} against the full shells"
        );
        errors.push((error, from_full));
    }
    // Measured: 0.397, 0.169 and 0.130 against the photon map (full shells 0.114);
    // 0.339, 0.102 and 0.040 against the full shells.
    assert!(
        errors.iter().all(|&(error, _)| error > full_error),
        "{errors:?} vs {full_error}"
    );
    assert!(errors.windows(2).all(|w| w[1].1 < w[0].1), "{errors:?}");
    assert!(errors[2].0 < 0.18 && errors[2].1 < 0.08, "{errors:?}");
}
