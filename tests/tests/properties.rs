//! Property tests (proptest): the geodesic queries against brute force, the caustic
//! volume's encode/decode round trip, and the two loaders (volume decoder, glTF
//! importer) returning an error, never panicking, on arbitrary and mutated bytes.
//! The inputs come from a fixed seed; see [`config`] for exploring others.

use std::path::Path;

use engine::caustics::geodesic::GeodesicSphere;
use engine::caustics::{
    CausticVolume, DepositQuantity, LayoutDescription, LightSampleSet, ValueEncoding, VolumeHeader,
};
use engine::export::write_glb;
use engine::import::import_gltf_slice;
use glam::Vec3A;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// A unit direction from two uniform numbers (uniform on the sphere).
fn direction(u: f32, v: f32) -> Vec3A {
    let z = 2.0 * u - 1.0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * v;
    Vec3A::new(r * phi.cos(), r * phi.sin(), z)
}

fn spheres() -> Vec<GeodesicSphere> {
    (0..=4).map(GeodesicSphere::new).collect()
}

/// 512 cases from a fixed seed, so every run (CI's included) tries the same inputs;
/// `PROPTEST_RNG_SEED=N` and `PROPTEST_CASES=N` explore others.
fn config() -> ProptestConfig {
    let from_environment = ProptestConfig::default();
    ProptestConfig {
        cases: if std::env::var_os("PROPTEST_CASES").is_some() {
            from_environment.cases
        } else {
            512
        },
        rng_seed: match from_environment.rng_seed {
            RngSeed::Random => RngSeed::Fixed(2004),
            chosen => chosen,
        },
        failure_persistence: None,
        ..from_environment
    }
}

proptest! {
    #![proptest_config(config())]

    /// The containing triangle's weights are a partition of unity whose blend of the
    /// vertices points along the direction (gnomonic barycentrics), and the walk from
    /// any start face finds a face that holds the direction too.
    #[test]
    fn containing_triangle_holds_the_direction(u in 0.0f32..1.0, v in 0.0f32..1.0, start in 0u32..5120, level in 0usize..5) {
        let sphere = &spheres()[level];
        let d = direction(u, v);
        let found = sphere.containing_triangle(d);
        prop_assert!(found.weights.iter().all(|&w| w >= 0.0));
        prop_assert!((found.weights.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        let blend: Vec3A = found.vertices.iter().zip(found.weights).map(|(&i, w)| sphere.vertices()[i as usize] * w).sum();
        prop_assert!((blend.normalize() - d).length() < 2e-4, "blend {} vs {}", blend.normalize(), d);
        let start = start % sphere.faces().len() as u32;
        let walked = sphere.containing_triangle_from(start, d);
        let again: Vec3A = walked.vertices.iter().zip(walked.weights).map(|(&i, w)| sphere.vertices()[i as usize] * w).sum();
        prop_assert!((again.normalize() - d).length() < 2e-4);
    }

    /// The nearest vertex is the brute-force nearest (up to ties).
    #[test]
    fn nearest_vertex_is_the_brute_force_nearest(u in 0.0f32..1.0, v in 0.0f32..1.0, level in 0usize..5) {
        let sphere = &spheres()[level];
        let d = direction(u, v);
        let best = sphere.vertices().iter().map(|p| p.dot(d)).fold(f32::MIN, f32::max);
        let found = sphere.vertices()[sphere.nearest_vertex(d) as usize].dot(d);
        prop_assert!(found >= best - 1e-6, "found {found}, best {best}");
    }

    /// Encode then decode gives the same header and the values exactly (f32) or within
    /// f16 precision of the per-volume scale.
    #[test]
    fn volumes_round_trip(
        resolution in 2u32..6,
        samples in 1u32..4,
        seed in any::<u64>(),
        magnitude in 1e-3f32..1e4,
    ) {
        let header = VolumeHeader {
            centre: [0.5, -1.0, 2.0],
            bounding_radius: 1.5,
            layout: LayoutDescription::Grid { resolution, half_extent: 4.5 },
            light_samples: LightSampleSet::Axial { count: samples, axis: None },
            quantity: DepositQuantity::FacingCentre,
            photons_per_sample: 1000,
            max_bounces: 8,
            harmonics: None,
            components: None,
            shell_harmonics: None,
        };
        let sample_count = header.light_samples.len();
        let cells = (resolution * resolution * resolution) as usize * sample_count;
        let mut state = seed;
        let values: Vec<[f32; 3]> = (0..cells)
            .map(|_| {
                [0; 3].map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (state >> 40) as f32 / (1u64 << 24) as f32 * magnitude
                })
            })
            .collect();
        let volume = CausticVolume::new(header.clone(), values.clone()).expect("consistent");
        let exact = CausticVolume::decode(&volume.encode(ValueEncoding::F32)).expect("decodes");
        prop_assert_eq!(exact.header(), &header);
        prop_assert_eq!(exact.sample_values(0), &values[..values.len() / sample_count]);
        let eight_bit = CausticVolume::decode(&volume.encode(ValueEncoding::U8)).expect("decodes");
        for s in 0..sample_count {
            let original = volume.sample_values(s);
            let peak = original.iter().flatten().fold(0.0f32, |m, &v| m.max(v));
            for (a, b) in eight_bit.sample_values(s).iter().flatten().zip(original.iter().flatten()) {
                let bound = peak * (2.0 * (b / peak.max(1e-30)).sqrt() + 1.0 / 510.0) / 510.0 + 1e-6 * magnitude;
                prop_assert!((a - b).abs() <= bound, "8-bit {a} vs {b}, bound {bound}");
            }
        }
        let compact = CausticVolume::decode(&volume.encode(ValueEncoding::F16)).expect("decodes");
        for s in 0..sample_count {
            for (a, b) in compact.sample_values(s).iter().flatten().zip(volume.sample_values(s).iter().flatten()) {
                prop_assert!((a - b).abs() <= 1e-3 * b.abs() + 1e-6 * magnitude, "{a} vs {b}");
            }
        }
    }

    /// Arbitrary bytes, with or without a valid checksum, never make the decoder panic,
    /// and are refused: after the magic and version they hold no valid header.
    #[test]
    fn the_volume_decoder_refuses_arbitrary_bytes(body in proptest::collection::vec(any::<u8>(), 0..400), checksum in any::<bool>()) {
        let mut bytes = b"CAUSTVOL".to_vec();
        bytes.extend_from_slice(&engine::caustics::FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&body);
        if checksum {
            let hash = blake3::hash(&bytes);
            bytes.extend_from_slice(hash.as_bytes());
        }
        prop_assert!(CausticVolume::decode(&bytes).is_err(), "arbitrary bytes decoded as a volume");
    }

    /// The same scene as `.gltf` text, with bytes overwritten anywhere in it by
    /// characters of numbers, so that most edits keep the JSON valid and change
    /// indices, counts, offsets and values instead.
    #[test]
    fn the_importer_survives_mutated_documents(edits in proptest::collection::vec((any::<prop::sample::Index>(), prop::sample::select(b"0123456789-.e".to_vec())), 1..8)) {
        import_edited_and_render(small_gltf_text(), &edits, "mutated.gltf");
    }

    /// A valid scene with bytes overwritten anywhere imports or fails with an error,
    /// and what imports spawns and renders a frame (animation included) without a
    /// panic.
    #[test]
    fn the_importer_survives_mutated_files(edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
        import_edited_and_render(small_glb(), &edits, "mutated.glb");
    }
}

/// Overwrites `bytes` at each edit's index with its value, imports the result and,
/// when it imports, spawns it and renders two frames.
fn import_edited_and_render(mut bytes: Vec<u8>, edits: &[(prop::sample::Index, u8)], name: &str) {
    for (at, value) in edits {
        let i = at.index(bytes.len());
        bytes[i] = *value;
    }
    if let Ok(description) = import_gltf_slice(&bytes, None, Path::new(name)) {
        let mut runtime = system_tests::runtime(8, 8);
        runtime.spawn(&description);
        runtime.run_frame();
        runtime.run_frame();
    }
}

/// [`small_glb`] as a `.gltf` text: its JSON with the binary chunk as a base64 data
/// URI, so that mutations land in the document's structure, keys and numbers.
fn small_gltf_text() -> Vec<u8> {
    use base64::Engine as _;
    let glb = small_glb();
    let chunk = |at: usize| {
        let length = u32::from_le_bytes(glb[at..at + 4].try_into().expect("4 bytes")) as usize;
        (&glb[at + 8..at + 8 + length], at + 8 + length)
    };
    let (json, next) = chunk(12);
    let (binary, _) = chunk(next);
    let mut document: serde_json::Value = serde_json::from_slice(json).expect("the GLB's JSON");
    document["buffers"][0]["uri"] = serde_json::Value::String(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(binary)
    ));
    serde_json::to_vec_pretty(&document).expect("serialise")
}

/// A small valid GLB (one glass cube moving on a keyframed path over a floor with a
/// 2 x 2 PNG texture, camera and light).
fn small_glb() -> Vec<u8> {
    use engine::export::{ExportObject, ExportScene, ExportTexture};
    use engine::geometry::shapes;
    use engine::prelude::*;
    use engine::scene::{KeyframeInterpolation, KeyframeTrack};
    let floor = shapes::floor("Floor", 2.0);
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, 2, 2);
    encoder.set_color(png::ColorType::Rgb);
    let mut writer = encoder.write_header().expect("header");
    writer
        .write_image_data(&[200, 10, 10, 10, 200, 10, 10, 10, 200, 90, 90, 90])
        .expect("pixels");
    writer.finish().expect("finish");
    let texture = ExportTexture {
        uvs: floor
            .positions
            .iter()
            .map(|p| glam::Vec2::new(p.x, p.z) / 4.0 + 0.5)
            .collect(),
        png,
    };
    write_glb(&ExportScene {
        objects: vec![
            ExportObject {
                name: "Cube".into(),
                mesh: shapes::cuboid("Cube", glam::Vec3::splat(0.5)),
                material: system_tests::GLASS,
                transform: Transform::from_translation(glam::Vec3::Y),
                animation: Some(KeyframeAnimation {
                    translation: Some(
                        KeyframeTrack::new(
                            vec![0.0, 1.0],
                            vec![glam::Vec3::Y, glam::Vec3::new(0.5, 1.0, 0.0)],
                            KeyframeInterpolation::Linear,
                        )
                        .expect("valid track"),
                    ),
                    rotation: None,
                    scale: None,
                    duration: 1.0,
                }),
                base_color_texture: None,
            },
            ExportObject {
                name: "Floor".into(),
                mesh: floor,
                material: system_tests::diffuse(0.5),
                transform: Transform::IDENTITY,
                animation: None,
                base_color_texture: Some(texture),
            },
        ],
        camera: Some((Transform::from_translation(glam::Vec3::new(0.0, 1.0, 4.0)), 0.8)),
        lights: vec![(
            Transform::IDENTITY,
            DirectionalLight {
                irradiance: 1.0,
                color: glam::Vec3::ONE,
            },
        )],
    })
}
