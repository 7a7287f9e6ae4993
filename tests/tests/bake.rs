//! The caustic bake against known answers (TECHNIQUE.md sec. 9): the ball lens focus,
//! the nephroid cusp of a mirror ring, energy conservation under a glass sphere; and
//! determinism and cache behaviour of baked volumes.

use engine::caustics::{
    BakeCache, BakeSettings, CacheOutcome, CausticVolume, DepositQuantity, LayoutSettings, LightSampleSet,
    ValueEncoding, bake_caustic_volume,
};
use engine::geometry::shapes;
use engine::optics::fresnel_dielectric;
use engine::prelude::*;
use glam::{Vec3, Vec3A};
use system_tests::{GLASS, analytic_caustic_power};

fn no_progress(_: engine::caustics::BakeProgress) {}

fn grid_settings(resolution: u32, photons: u64, light_samples: LightSampleSet) -> BakeSettings {
    BakeSettings {
        light_samples: Some(light_samples),
        layout: LayoutSettings::Grid { resolution },
        photons_per_sample: photons,
        encoding: ValueEncoding::F32,
        quantity: DepositQuantity::FacingCentre,
        ..BakeSettings::default()
    }
}

fn brightness(v: Vec3) -> f32 {
    (v.x + v.y + v.z) / 3.0
}

/// The peak of the baked irradiance along a line, as (parameter, value).
fn peak_along(volume: &CausticVolume, from: Vec3A, to: Vec3A, steps: usize) -> (f32, f32) {
    (0..=steps)
        .map(|i| {
            let t = i as f32 / steps as f32;
            let value = volume.value_at(0, from + (to - from) * t).map_or(0.0, brightness);
            (t, value)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one step")
}

/// RMS distance from the axis of the baked irradiance over the horizontal slice at
/// depth `depth` below the centre: the beam's width there.
fn beam_rms_radius(volume: &CausticVolume, depth: f32, half_width: f32) -> f32 {
    let steps = 120;
    let (mut weighted, mut total) = (0.0f64, 0.0f64);
    for i in 0..steps {
        for j in 0..steps {
            let x = -half_width + (i as f32 + 0.5) * 2.0 * half_width / steps as f32;
            let z = -half_width + (j as f32 + 0.5) * 2.0 * half_width / steps as f32;
            let e = f64::from(volume.value_at(0, Vec3A::new(x, -depth, z)).map_or(0.0, brightness));
            weighted += e * f64::from(x * x + z * z);
            total += e;
        }
    }
    (weighted / total.max(1e-30)).sqrt() as f32
}

/// The depth (from 1.05 r to 2.5 r) where the beam is narrowest.
fn beam_waist(volume: &CausticVolume) -> f32 {
    (0..=145)
        .map(|i| 1.05 + i as f32 * 0.01)
        .map(|d| (d, beam_rms_radius(volume, d, 1.2)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0.0, |(d, _)| d)
}

/// Where a ray entering a unit glass ball (n = 1.5) at height `h`, parallel to the axis,
/// crosses the axis, measured from the centre (Snell at both surfaces).
fn axis_crossing(h: f32) -> f32 {
    let (theta_i, theta_t) = (h.asin(), (h / 1.5).asin());
    let deviation = 2.0 * (theta_i - theta_t);
    // The exit point sits at polar angle theta_i + pi - 2 theta_t from +Y.
    let exit = theta_i + std::f32::consts::PI - 2.0 * theta_t;
    let (x, y) = (exit.sin(), exit.cos());
    -(y - x / deviation.tan())
}

/// Glass ball lens, n = 1.5, r = 1, light from +Y through an aperture of 0.5 r: rays
/// cross the axis between 1.39 r (h = 0.5 r) and the paraxial focus
/// n r / (2 (n - 1)) = 1.5 r. On the grid the on-axis peak and the beam waist are within
/// a cell of 1.5 r; on shells, whose angular cells grow with the radius (which pulls the
/// peak of a beam narrower than a cell inward), the peak lies in the focal segment.
///
/// With the full aperture the on-axis peak is nearer the ball (1.18 r at 64^3 cells,
/// 1.30 r at 128^3): spherical aberration brings the marginal rays, which carry most
/// of the power, to the axis between 1.0 r and 1.5 r, and only vanishing cells would
/// put the on-axis maximum at the paraxial cusp.
#[test]
fn ball_lens_focuses_at_the_paraxial_focal_distance() {
    let sphere = shapes::icosphere("ball", 1.0, 5);
    for layout in [
        LayoutSettings::Grid { resolution: 64 },
        LayoutSettings::Shells {
            count: 48,
            direction_level: 5,
            radii: None,
        },
        LayoutSettings::Adaptive {
            coarse_resolution: 16,
            refinement: 4,
            levels: 1,
            max_kilobytes_per_sample: 1500.0,
            refine_above: 0.01,
        },
    ] {
        let adaptive = matches!(layout, LayoutSettings::Adaptive { .. });
        let settings = BakeSettings {
            layout: layout.clone(),
            aperture: 0.5,
            quantity: if adaptive {
                DepositQuantity::Directional
            } else {
                DepositQuantity::FacingCentre
            },
            encoding: if adaptive {
                ValueEncoding::F16
            } else {
                ValueEncoding::F32
            },
            ..grid_settings(64, 2_000_000, LightSampleSet::Sphere)
        };
        let volume = bake_caustic_volume(&sphere, GLASS, &settings, &no_progress).expect("bake");
        let cell = match &volume.header().layout {
            engine::caustics::LayoutDescription::Grid {
                resolution,
                half_extent,
            } => 2.0 * half_extent / *resolution as f32,
            engine::caustics::LayoutDescription::Shells { radii, direction_level } => {
                // The larger of the radial spacing and the lateral spacing at 1.5 r.
                let above = radii.partition_point(|&r| r < 1.5).min(radii.len() - 1);
                let directions = 10.0 * 4f32.powi(*direction_level as i32) + 2.0;
                let lateral = 1.5 * (4.0 * std::f32::consts::PI / directions).sqrt();
                (radii[above] - radii[above.saturating_sub(1)]).max(lateral)
            }
            // The finest cells: the focus is where the bake splits.
            engine::caustics::LayoutDescription::Adaptive {
                coarse,
                refinement,
                levels,
                half_extent,
            } => 2.0 * half_extent / (*coarse * refinement.pow(*levels)) as f32,
        };
        let (t, _) = peak_along(&volume, Vec3A::new(0.0, -1.0, 0.0), Vec3A::new(0.0, -3.0, 0.0), 400);
        let peak = 1.0 + 2.0 * t;
        let waist = beam_waist(&volume);
        println!("{layout:?}: on-axis peak at {peak:.3} r, beam waist at {waist:.3} r, cell {cell:.3} r");
        let marginal = axis_crossing(0.5);
        assert!(
            (marginal - 1.39).abs() < 0.01 && (axis_crossing(1e-3) - 1.5).abs() < 1e-3,
            "analytic crossings"
        );
        assert!(
            peak >= marginal - cell && peak <= 1.5 + cell,
            "{layout:?}: on-axis peak at {peak:.3} r, outside the focal segment [{marginal:.3}, 1.5] +- {cell:.3}"
        );
        if matches!(layout, LayoutSettings::Grid { .. }) {
            assert!(
                (peak - 1.5).abs() <= cell,
                "grid: on-axis peak at {peak:.3} r, focus at 1.5 r, cell {cell:.3}"
            );
            assert!(
                (waist - 1.5).abs() <= cell,
                "grid: beam waist at {waist:.3} r, focus at 1.5 r, cell {cell:.3}"
            );
        }
    }
}

/// Energy conservation, exactly: every photon that hits the ball leaves it, so the
/// caustic power crossing a sphere of radius 2 r around it, outward, is the power the
/// ball intercepts, `E pi r^2`. On that sphere the paper's centre-facing virtual surface
/// is the receiver itself, so the stored value integrates to the flux with no
/// approximation. Checked on both layouts within 2%.
#[test]
fn caustic_power_leaving_a_glass_sphere_is_the_intercepted_power() {
    let sphere = shapes::icosphere("ball", 1.0, 5);
    for layout in [
        LayoutSettings::Grid { resolution: 64 },
        LayoutSettings::Shells {
            count: 32,
            direction_level: 4,
            radii: None,
        },
    ] {
        let settings = BakeSettings {
            layout: layout.clone(),
            ..grid_settings(64, 1_000_000, LightSampleSet::Sphere)
        };
        let volume = bake_caustic_volume(&sphere, GLASS, &settings, &no_progress).expect("bake");
        let (points, radius) = (200_000, 2.0f32);
        let area = 4.0 * std::f32::consts::PI * radius * radius / points as f32;
        let power: f64 = (0..points)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f32 + 0.5) / points as f32;
                let phi = i as f32 * 2.399_963;
                let s = (1.0 - z * z).sqrt();
                let p = Vec3A::new(s * phi.cos(), z, s * phi.sin()) * radius;
                f64::from(volume.value_at(0, p).map_or(0.0, brightness) * area)
            })
            .sum();
        let intercepted = std::f64::consts::PI;
        println!("{layout:?}: caustic power out through r = 2: {power:.4} W, intercepted {intercepted:.4} W");
        assert!(
            (power / intercepted - 1.0).abs() < 0.02,
            "{layout:?}: {power:.4} W leave, {intercepted:.4} W were intercepted"
        );
    }
}

/// The caustic power on a floor disk of radius 3 r, 2 r below a glass sphere lit from
/// above, integrated from the baked volume with the paper's render-time correction
/// `max(0, N_p . N_fixed)`, against an analytic Fresnel trace of the same disk.
///
/// The paper's representation over-counts here, and this test pins by how much: past
/// the focus the light diverges at an angle beta from the vertical while N_fixed tilts
/// only alpha, and `cos(beta - alpha) cos(alpha) / cos(beta)` is 1.07 at 0.3 r from the
/// axis and 1.25 at 0.6 r. Measured: 12% high on the 64^3 grid. The bound fails if the
/// lookup, the correction or the bake's energy changes; directional storage (a later
/// representation) is what removes the bias.
#[test]
fn caustic_power_on_a_floor_under_a_glass_sphere() {
    let sphere = shapes::icosphere("ball", 1.0, 5);
    let settings = grid_settings(64, 2_000_000, LightSampleSet::Sphere);
    let volume = bake_caustic_volume(&sphere, GLASS, &settings, &no_progress).expect("bake");
    let (steps, disk) = (400, 3.0f32);
    let area = (2.0 * disk / steps as f32).powi(2);
    let mut power = 0.0f64;
    for i in 0..steps {
        for j in 0..steps {
            let p = Vec3A::new(
                -disk + (i as f32 + 0.5) * 2.0 * disk / steps as f32,
                -2.0,
                -disk + (j as f32 + 0.5) * 2.0 * disk / steps as f32,
            );
            if p.x * p.x + p.z * p.z >= disk * disk {
                continue;
            }
            // Render-time cosine correction: receiver normal +Y against N_fixed = -p/|p|.
            let correction = Vec3A::Y.dot(-p.normalize()).max(0.0);
            power += f64::from(volume.value_at(0, p).map_or(0.0, brightness) * correction * area);
        }
    }
    let expected = analytic_caustic_power(-2.0, f64::from(disk));
    let transmitted_share: f64 = {
        let rings = 100_000;
        (0..rings)
            .map(|k| {
                let h = (k as f64 + 0.5) / rings as f64;
                let t = 1.0 - f64::from(fresnel_dielectric((1.0 - h * h).sqrt() as f32, 1.0 / 1.5));
                t * t * 2.0 * h / rings as f64
            })
            .sum::<f64>()
            * std::f64::consts::PI
    };
    let ratio = power / expected;
    println!(
        "caustic power through the disk {power:.4} W; analytic Fresnel trace {expected:.4} W (ratio {ratio:.4}); \
         transmitted share alone {transmitted_share:.4} W"
    );
    assert!(
        (1.08..=1.16).contains(&ratio),
        "baked {power:.4} W vs analytic {expected:.4} W: ratio {ratio:.4}, measured 1.118 before"
    );
}

/// Light entering a mirror ring (radius 1, height 2) 15 degrees above the horizon from
/// +X: inside, the reflected light forms a nephroid whose cusp lies R/2 from the axis on
/// the side away from the light. Baked as fluence (the paper's centre-facing surface
/// would not see light that travels toward the centre) in the plane 0.6 above the
/// ring's middle, where the light entering over the near rim meets the far wall.
#[test]
fn mirror_ring_caustic_has_its_cusp_at_half_the_radius() {
    let ring = shapes::open_cylinder("ring", 1.0, 1.0, 512);
    let mirror = Material::Metal { reflectance: Vec3::ONE };
    let settings = BakeSettings {
        light_samples: Some(LightSampleSet::Axial { count: 13, axis: None }), // sample 5: 75 deg from +Y
        quantity: DepositQuantity::Fluence,
        radius_factor: 1.5,
        ..grid_settings(64, 1_000_000, LightSampleSet::Sphere)
    };
    let volume = bake_caustic_volume(&ring, mirror, &settings, &no_progress).expect("bake");
    let engine::caustics::LayoutDescription::Grid {
        resolution,
        half_extent,
    } = volume.header().layout
    else {
        panic!("grid layout expected");
    };
    let cell = 2.0 * half_extent / resolution as f32;
    let steps = 400;
    let (t, value) = (0..=steps)
        .map(|i| {
            let t = i as f32 / steps as f32;
            (
                t,
                volume
                    .value_at(5, Vec3A::new(-0.95 + 0.9 * t, 0.6, 0.0))
                    .map_or(0.0, brightness),
            )
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("steps");
    let cusp = -0.95 + 0.9 * t;
    println!("ring: brightest point at x = {cusp:.3} ({value:.2}), cell {cell:.3}");
    assert!(
        (cusp + 0.5).abs() <= cell,
        "cusp at x = {cusp:.3}, expected -0.5 (R/2 away from the light), cell {cell:.3}"
    );
}

fn small_settings() -> BakeSettings {
    BakeSettings {
        light_samples: Some(LightSampleSet::Geodesic {
            level: 0,
            placement: engine::caustics::SamplePlacement::Vertices,
        }),
        layout: LayoutSettings::Grid { resolution: 16 },
        photons_per_sample: 20_000,
        encoding: ValueEncoding::F16,
        ..BakeSettings::default()
    }
}

/// The same bake gives the same bytes on 1 and 2 threads and on a second run.
#[test]
fn bakes_are_bit_identical_across_thread_counts_and_runs() {
    let sphere = shapes::icosphere("ball", 1.0, 3);
    let bake = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            bake_caustic_volume(&sphere, GLASS, &small_settings(), &no_progress)
                .expect("bake")
                .encode(ValueEncoding::F16)
        })
    };
    let one = bake(1);
    assert_eq!(one, bake(2), "1 and 2 threads differ");
    assert_eq!(one, bake(2), "two runs differ");
}

/// Same key: no re-bake. Changed settings or mesh: a new bake. A flipped byte or an
/// old format version: detected, reported and re-baked.
#[test]
fn cache_hits_misses_and_recovers_from_bad_files() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cache = BakeCache::new(dir.path());
    let sphere = shapes::icosphere("ball", 1.0, 3);
    let settings = small_settings();
    let (first, outcome) = cache
        .get_or_bake(&sphere, GLASS, &settings, false, &no_progress)
        .expect("bake");
    assert_eq!(outcome, CacheOutcome::Baked);
    let (again, outcome) = cache
        .get_or_bake(&sphere, GLASS, &settings, false, &no_progress)
        .expect("load");
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(
        again.sample_values(3),
        first.sample_values(3),
        "a hit returns what the bake returned"
    );

    let more_photons = BakeSettings {
        photons_per_sample: 30_000,
        ..settings.clone()
    };
    let outcome = cache
        .get_or_bake(&sphere, GLASS, &more_photons, false, &no_progress)
        .expect("bake")
        .1;
    assert_eq!(outcome, CacheOutcome::Baked, "changed settings must re-bake");
    let mut bigger = sphere.clone();
    bigger.positions.iter_mut().for_each(|p| *p *= 1.1);
    let outcome = cache
        .get_or_bake(&bigger, GLASS, &settings, false, &no_progress)
        .expect("bake")
        .1;
    assert_eq!(outcome, CacheOutcome::Baked, "a changed mesh must re-bake");
    let files = std::fs::read_dir(dir.path()).expect("list").count();
    assert_eq!(files, 3, "one file per key, no temporary files left");

    let path = cache.path(&engine::caustics::bake_key(&sphere, &GLASS, &settings));
    let mut bytes = std::fs::read(&path).expect("cache file");
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x01;
    std::fs::write(&path, &bytes).expect("corrupt it");
    match cache
        .get_or_bake(&sphere, GLASS, &settings, false, &no_progress)
        .expect("re-bake")
        .1
    {
        CacheOutcome::Rebaked { reason } => assert!(reason.contains("corrupt"), "{reason}"),
        other => panic!("a corrupt file must be re-baked, got {other:?}"),
    }
    let mut bytes = std::fs::read(&path).expect("cache file");
    bytes[8..12].copy_from_slice(&(engine::caustics::FORMAT_VERSION + 1).to_le_bytes());
    std::fs::write(&path, &bytes).expect("make it stale");
    match cache
        .get_or_bake(&sphere, GLASS, &settings, false, &no_progress)
        .expect("re-bake")
        .1
    {
        CacheOutcome::Rebaked { reason } => assert!(reason.contains("version"), "{reason}"),
        other => panic!("a stale file must be re-baked, got {other:?}"),
    }
    let (healed, outcome) = cache
        .get_or_bake(&sphere, GLASS, &settings, false, &no_progress)
        .expect("load");
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(healed.sample_values(3), first.sample_values(3));
}
