//! glTF import: a generated scene round-trips to the expected entities and values, and
//! malformed files give the expected typed error (never a panic).

use std::path::Path;

use base64::Engine as _;
use bevy_ecs::prelude::*;
use engine::export::{ExportObject, ExportScene};
use engine::geometry::shapes;
use engine::import::{ImportError, ObjectKind, import_gltf, import_gltf_slice};
use engine::prelude::*;
use engine::scene::{KeyframeInterpolation, KeyframeTrack};
use glam::{Quat, Vec3};
use serde_json::{Value, json};
use system_tests::{runtime, write_temp_glb};

/// The mirror's keyframed motion: a linear path and a spline turn, over 2 s.
fn mirror_motion() -> KeyframeAnimation {
    KeyframeAnimation {
        translation: Some(
            KeyframeTrack::new(
                vec![0.0, 1.0, 2.0],
                vec![
                    Vec3::new(-2.0, 0.5, 0.0),
                    Vec3::new(0.0, 1.5, 0.0),
                    Vec3::new(-2.0, 0.5, 0.0),
                ],
                KeyframeInterpolation::Linear,
            )
            .expect("valid track"),
        ),
        rotation: Some(
            KeyframeTrack::new(
                vec![0.0, 2.0],
                vec![
                    Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                    Quat::IDENTITY,
                    Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                    Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                    Quat::from_rotation_y(1.0),
                    Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                ],
                KeyframeInterpolation::CubicSpline,
            )
            .expect("valid track"),
        ),
        scale: None,
        duration: 2.0,
    }
}

fn round_trip_scene() -> ExportScene {
    let glass = ExportObject {
        name: "Lens".into(),
        mesh: shapes::cuboid("Lens", Vec3::new(0.5, 0.25, 0.5)),
        material: Material::Dielectric {
            ior: 1.45,
            absorption: Vec3::new(0.1, 0.2, 0.3),
        },
        transform: Transform {
            translation: Vec3::new(1.0, 2.0, -3.0),
            rotation: Quat::from_rotation_y(0.7),
            scale: Vec3::splat(2.0),
        },
        animation: None,
        base_color_texture: None,
    };
    let mirror = ExportObject {
        name: "Mirror".into(),
        mesh: shapes::icosphere("Mirror", 0.5, 2),
        material: Material::Metal {
            reflectance: Vec3::new(0.9, 0.8, 0.7),
        },
        transform: Transform::from_translation(Vec3::new(-2.0, 0.5, 0.0)),
        animation: Some(mirror_motion()),
        base_color_texture: None,
    };
    ExportScene {
        objects: vec![glass, mirror],
        camera: Some((
            Transform::looking_at(Vec3::new(0.0, 2.0, 8.0), Vec3::ZERO, Vec3::Y),
            50f32.to_radians(),
        )),
        lights: vec![(
            Transform::looking_at(Vec3::new(0.0, 1.0, 1.0).normalize(), Vec3::ZERO, Vec3::Y),
            DirectionalLight {
                irradiance: 2.5,
                color: Vec3::new(1.0, 0.9, 0.8),
            },
        )],
    }
}

#[test]
fn generated_glb_imports_to_the_expected_entities_and_values() {
    let (_dir, path) = write_temp_glb(&round_trip_scene());
    let description = import_gltf(&path).expect("the generated glb imports");
    assert!(
        description.warnings.is_empty(),
        "unexpected warnings: {:?}",
        description.warnings
    );
    assert_eq!(description.meshes.len(), 2);
    assert_eq!(description.meshes[0].mesh.triangles.len(), 12, "cuboid triangles");

    let mesh_objects: Vec<_> = description
        .objects
        .iter()
        .filter_map(|o| match o.kind {
            ObjectKind::Mesh { material, .. } => Some((o, description.materials[material].material)),
            _ => None,
        })
        .collect();
    assert_eq!(mesh_objects.len(), 2);
    let (lens, lens_material) = mesh_objects[0];
    match lens_material {
        Material::Dielectric { ior, absorption } => {
            assert!((ior - 1.45).abs() < 1e-6, "ior {ior}");
            assert!(
                (absorption - Vec3::new(0.1, 0.2, 0.3)).abs().max_element() < 1e-4,
                "absorption {absorption}"
            );
        }
        other => panic!("the lens should be a dielectric, got {other:?}"),
    }
    assert!((Vec3::from(lens.world.translation) - Vec3::new(1.0, 2.0, -3.0)).length() < 1e-5);
    let scale = Vec3::from(lens.world.matrix3.x_axis).length();
    assert!((scale - 2.0).abs() < 1e-5, "lens scale {scale}");
    assert_eq!(
        mesh_objects[1].1,
        Material::Metal {
            reflectance: Vec3::new(0.9, 0.8, 0.7)
        }
    );

    let camera = description
        .objects
        .iter()
        .find_map(|o| match o.kind {
            ObjectKind::Camera(c) => Some(c),
            _ => None,
        })
        .expect("a camera");
    assert!((camera.vertical_fov - 50f32.to_radians()).abs() < 1e-6);
    let (light_object, light) = description
        .objects
        .iter()
        .find_map(|o| match o.kind {
            ObjectKind::Light(l) => Some((o, l)),
            _ => None,
        })
        .expect("a light");
    assert_eq!(light.irradiance, 2.5);
    assert_eq!(light.color, Vec3::new(1.0, 0.9, 0.8));
    let to_light = Vec3::from(light_object.world.matrix3.z_axis);
    assert!(
        (to_light - Vec3::new(0.0, 1.0, 1.0).normalize()).length() < 1e-5,
        "light direction {to_light}"
    );

    // Spawned and run: two renderable entities, one main camera, one light.
    let mut rt = runtime(16, 16);
    rt.spawn(&description);
    rt.run_frame();
    let world = &mut rt.world;
    assert_eq!(world.query::<&MeshRef>().iter(world).count(), 2);
    assert_eq!(world.query_filtered::<(), With<MainCamera>>().iter(world).count(), 1);
    assert_eq!(world.query::<&DirectionalLight>().iter(world).count(), 1);
    let scene = world.resource::<RenderScene>();
    assert_eq!(scene.instances.len(), 2);
    assert_eq!(scene.lights.len(), 1);
    let lens_instance = scene
        .instances
        .iter()
        .find(|i| matches!(i.material, Material::Dielectric { .. }))
        .expect("the lens is an instance");
    let placed = Vec3::from(lens_instance.world_from_local.translation);
    assert!(
        (placed - Vec3::new(1.0, 2.0, -3.0)).length() < 1e-5,
        "lens instance at {placed}"
    );
}

/// The glTF animation plays: the imported mirror follows its keyframes through the real
/// schedule (0.5 s: halfway along the first linear segment; 2.5 s: looped to 0.5 s).
#[test]
fn keyframed_motion_round_trips_and_plays() {
    let (_dir, path) = write_temp_glb(&round_trip_scene());
    let description = import_gltf(&path).expect("imports");
    let animated: Vec<_> = description
        .objects
        .iter()
        .filter_map(|o| o.animation.as_ref())
        .collect();
    assert_eq!(animated.len(), 1, "only the mirror moves");
    assert_eq!(animated[0], &mirror_motion());
    let mut rt = runtime(8, 8);
    rt.world.resource_mut::<FrameClock>().step_seconds = 0.5;
    let spawned = rt.spawn(&description);
    let mirror = description
        .objects
        .iter()
        .position(|o| o.animation.is_some())
        .map(|i| spawned.entities[i])
        .expect("mirror entity");
    let expected = Vec3::new(-1.0, 1.0, 0.0);
    for frame in 1..=5 {
        rt.run_frame();
        let at = Vec3::from(rt.world.get::<GlobalTransform>(mirror).expect("placed").0.translation);
        if frame == 1 || frame == 5 {
            assert!((at - expected).length() < 1e-5, "frame {frame}: {at}");
        }
    }
}

/// A POSITION index past the accessor list (which made gltf-json 1.4.1 panic in its
/// validation; found by the property tests) is an error naming the primitive.
#[test]
fn position_accessor_out_of_range_is_an_error_not_a_panic() {
    let mut document = triangle_document([0, 1, 2]);
    document["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(7);
    let message = import_json(&document, None)
        .expect_err("bad POSITION index")
        .to_string();
    assert!(message.contains("POSITION refers to accessor 7"), "{message}");
}

/// A required extension the importer does not support is refused by name.
#[test]
fn unsupported_required_extensions_are_refused() {
    let mut document = triangle_document([0, 1, 2]);
    document["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    document["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    let message = import_json(&document, None).expect_err("draco is required").to_string();
    assert!(
        message.contains("KHR_draco_mesh_compression") && message.contains("Unsupported extension"),
        "{message}"
    );
}

/// Broken animation data is an error naming the animation and the channel.
#[test]
fn bad_keyframes_name_the_channel() {
    let mut document = triangle_document([0, 1, 2]);
    // Times 1, 0 (decreasing) as a second buffer; values reuse the vertex positions.
    let times: Vec<u8> = [1.0f32, 0.0].iter().flat_map(|t| t.to_le_bytes()).collect();
    document["buffers"].as_array_mut().expect("buffers").push(json!({
        "byteLength": 8,
        "uri": format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(&times)),
    }));
    document["bufferViews"]
        .as_array_mut()
        .expect("views")
        .push(json!({"buffer": 1, "byteOffset": 0, "byteLength": 8}));
    document["accessors"].as_array_mut().expect("accessors").extend([
        json!({"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]}),
        json!({"bufferView": 0, "componentType": 5126, "count": 2, "type": "VEC3"}),
    ]);
    document["animations"] = json!([{"samplers": [{"input": 2, "output": 3}], "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]);
    let error = import_json(&document, None).expect_err("decreasing key times");
    let message = error.to_string();
    assert!(
        message.contains("animation 0 channel 0") && message.contains("increase"),
        "{message}"
    );
    // Rotation values that are not VEC4 floats.
    document["animations"][0]["channels"][0]["target"]["path"] = json!("rotation");
    let message = import_json(&document, None).expect_err("VEC3 rotations").to_string();
    assert!(
        message.contains("animation 0 channel 0") && message.contains("Vec4"),
        "{message}"
    );
    // An unknown path (the gltf crate's validation lets it through and its getter
    // panics; found by fuzzing) and an unknown interpolation.
    document["animations"][0]["channels"][0]["target"]["path"] = json!("translatiom");
    let message = import_json(&document, None).expect_err("unknown path").to_string();
    assert!(message.contains("unknown target path"), "{message}");
    document["animations"][0]["channels"][0]["target"]["path"] = json!("translation");
    document["animations"][0]["samplers"][0]["interpolation"] = json!("SPLINE");
    let message = import_json(&document, None)
        .expect_err("unknown interpolation")
        .to_string();
    assert!(message.contains("interpolation"), "{message}");
}

/// A one-triangle document with its buffer as a data URI; tests break parts of it.
fn triangle_document(indices: [u16; 3]) -> Value {
    let mut bytes = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in indices {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    bytes.extend_from_slice(&[0, 0]);
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bytes)
    );
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 6}
        ],
        "buffers": [{"byteLength": 44, "uri": uri}]
    })
}

fn import_json(document: &Value, base_dir: Option<&Path>) -> Result<SceneDescription, ImportError> {
    import_gltf_slice(document.to_string().as_bytes(), base_dir, Path::new("test.gltf"))
}

/// A camera whose type names a projection the file does not give is skipped with
/// the other unusable cameras; the `gltf` crate's `Camera::projection` would panic.
#[test]
fn a_camera_missing_its_declared_projection_is_skipped() {
    let mut document = triangle_document([0, 1, 2]);
    document["scenes"][0]["nodes"] = json!([0, 1]);
    document["nodes"]
        .as_array_mut()
        .expect("nodes")
        .push(json!({"camera": 0}));
    document["cameras"] =
        json!([{"type": "perspective", "orthographic": {"xmag": 1.0, "ymag": 1.0, "znear": 0.1, "zfar": 10.0}}]);
    let description = import_json(&document, None).expect("imports");
    assert!(
        description.warnings.iter().any(|w| w.contains("camera")),
        "{:?}",
        description.warnings
    );
}

#[test]
fn valid_triangle_document_imports_with_defaults_announced() {
    let description = import_json(&triangle_document([0, 1, 2]), None).expect("valid");
    assert_eq!(description.meshes[0].mesh.triangles, vec![[0, 1, 2]]);
    // No camera and no light in the file: both defaulted, and said so.
    assert!(
        description.warnings.iter().any(|w| w.contains("no camera")),
        "{:?}",
        description.warnings
    );
    assert!(
        description.warnings.iter().any(|w| w.contains("no directional light")),
        "{:?}",
        description.warnings
    );
    // No normals in the file: flat normals, as glTF requires.
    assert!(
        description.meshes[0]
            .mesh
            .normals
            .iter()
            .all(|n| (*n - Vec3::Z).length() < 1e-6)
    );
}

#[test]
fn truncated_file_is_a_document_error() {
    let (_dir, path) = write_temp_glb(&round_trip_scene());
    let bytes = std::fs::read(&path).expect("read");
    for cut in [0, 3, 11, 20, bytes.len() / 2, bytes.len() - 1] {
        let err = import_gltf_slice(&bytes[..cut], None, &path).expect_err("truncated file must fail");
        assert!(matches!(err, ImportError::Document { .. }), "cut at {cut}: {err}");
        assert!(err.to_string().contains("scene.glb"), "error names the file: {err}");
    }
}

#[test]
fn out_of_range_index_names_mesh_and_primitive() {
    let err = import_json(&triangle_document([0, 1, 7]), None).expect_err("index 7 of 3 vertices");
    match &err {
        ImportError::Mesh { mesh, primitive, .. } => assert_eq!((*mesh, *primitive), (0, 0)),
        other => panic!("expected a mesh error, got {other}"),
    }
    assert!(
        err.to_string().contains("vertex") && err.to_string().contains('7'),
        "{err}"
    );
}

#[test]
fn missing_external_buffer_names_the_buffer_and_the_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut document = triangle_document([0, 1, 2]);
    document["buffers"][0]["uri"] = json!("missing.bin");
    let err = import_json(&document, Some(dir.path())).expect_err("missing.bin does not exist");
    assert!(matches!(err, ImportError::Buffer { buffer: 0, .. }), "{err}");
    assert!(err.to_string().contains("missing.bin"), "{err}");
}

#[test]
fn short_buffer_and_overlong_accessor_are_refused() {
    let mut document = triangle_document([0, 1, 2]);
    document["buffers"][0]["byteLength"] = json!(4000);
    let err = import_json(&document, None).expect_err("buffer shorter than declared");
    assert!(matches!(err, ImportError::Buffer { .. }), "{err}");

    let mut document = triangle_document([0, 1, 2]);
    document["accessors"][0]["count"] = json!(1_000_000);
    let err = import_json(&document, None).expect_err("accessor beyond its view");
    assert!(
        matches!(
            err,
            ImportError::Accessor {
                accessor: 0,
                role: "POSITION",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn non_finite_matrix_names_the_node() {
    let mut document = triangle_document([0, 1, 2]);
    // 1e39 does not fit in an f32: it reads as infinity.
    document["nodes"][0]["matrix"] = json!([1e39, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
    let err = import_json(&document, None).expect_err("infinite matrix");
    assert!(matches!(err, ImportError::Node { node: 0, .. }), "{err}");
    assert!(err.to_string().contains("non-finite"), "{err}");
}

#[test]
fn node_cycles_are_refused() {
    let mut document = triangle_document([0, 1, 2]);
    document["nodes"] = json!([{"mesh": 0, "children": [1]}, {"children": [0]}]);
    match import_json(&document, None) {
        Err(ImportError::Node { message, .. }) => assert!(message.contains("cycle"), "{message}"),
        Err(ImportError::Document { .. }) => {} // The parser's own validation may catch it first.
        other => panic!("a cyclic node graph must be refused, got {other:?}"),
    }
}

#[test]
fn line_primitives_are_skipped_with_a_warning() {
    let mut document = triangle_document([0, 1, 2]);
    let triangles = document["meshes"][0]["primitives"][0].clone();
    let mut lines = triangles.clone();
    lines["mode"] = json!(1);
    document["meshes"][0]["primitives"] = json!([triangles, lines]);
    let description = import_json(&document, None).expect("the triangle primitive still imports");
    assert!(
        description
            .warnings
            .iter()
            .any(|w| w.starts_with("1 primitive(s) skipped")),
        "{:?}",
        description.warnings
    );
    // Lines alone leave nothing to render.
    let mut document = triangle_document([0, 1, 2]);
    document["meshes"][0]["primitives"][0]["mode"] = json!(1);
    assert!(matches!(
        import_json(&document, None),
        Err(ImportError::NoGeometry { .. })
    ));
}

#[test]
fn degenerate_triangles_are_removed_and_counted() {
    let mut document = triangle_document([0, 1, 1]);
    let err = import_json(&document, None).expect_err("only a degenerate triangle: nothing left");
    assert!(matches!(err, ImportError::Mesh { .. }), "{err}");
    document["meshes"][0]["primitives"][0]["mode"] = json!(5); // strip 0,1,1: also degenerate
    assert!(import_json(&document, None).is_err());
}

#[test]
fn garbage_bytes_are_a_document_error() {
    for bytes in [
        &b""[..],
        b"{",
        b"glTF\x02\0\0\0\xff\xff\xff\xff",
        b"\x00\x01\x02 not json",
        b"{\"asset\": 3}",
    ] {
        let err = import_gltf_slice(bytes, None, Path::new("junk.glb")).expect_err("garbage must fail");
        assert!(matches!(err, ImportError::Document { .. }), "{err}");
    }
}

/// A triangle written as gltfpack writes meshes under `KHR_mesh_quantization` (a
/// required extension): unnormalised u16 positions that the node scales by 1/1000,
/// normalised i8 normals and normalised i16 texture coordinates, each attribute
/// padded to a 4-byte stride. It imports with the float values glTF defines.
#[test]
fn quantized_attributes_import_as_their_float_values() {
    let mut bytes = Vec::new();
    for p in [[0u16, 0, 0], [1000, 0, 0], [0, 1000, 0]] {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&[0, 0]);
    }
    for _ in 0..3 {
        bytes.extend_from_slice(&[0, 0, 127, 0]);
    }
    for uv in [[0i16, 0], [32767, 0], [0, -32768]] {
        for c in uv {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, 1, 1);
    encoder.set_color(png::ColorType::Rgb);
    let mut writer = encoder.write_header().expect("header");
    writer.write_image_data(&[255, 255, 255]).expect("pixel");
    writer.finish().expect("finish");
    let data = |mime: &str, bytes: &[u8]| {
        format!(
            "data:{mime};base64,{}",
            base64::engine::general_purpose::STANDARD.encode(bytes)
        )
    };
    let document = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_mesh_quantization"],
        "extensionsRequired": ["KHR_mesh_quantization"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "scale": [0.001, 0.001, 0.001]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0}}],
        "textures": [{"source": 0}],
        "images": [{"uri": data("image/png", &png)}],
        "accessors": [
            {"bufferView": 0, "componentType": 5123, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1000, 1000, 0]},
            {"bufferView": 1, "componentType": 5120, "normalized": true, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5122, "normalized": true, "count": 3, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 24, "byteStride": 8},
            {"buffer": 0, "byteOffset": 24, "byteLength": 12, "byteStride": 4},
            {"buffer": 0, "byteOffset": 36, "byteLength": 12, "byteStride": 4},
            {"buffer": 0, "byteOffset": 48, "byteLength": 6}
        ],
        "buffers": [{"byteLength": bytes.len(), "uri": data("application/octet-stream", &bytes)}]
    });
    let description = import_json(&document, None).expect("a quantised mesh imports");
    let mesh = &description.meshes[0];
    assert_eq!(
        mesh.mesh.positions,
        vec![Vec3::ZERO, Vec3::new(1000.0, 0.0, 0.0), Vec3::new(0.0, 1000.0, 0.0)]
    );
    assert!(
        mesh.mesh.normals.iter().all(|n| (*n - Vec3::Z).length() < 1e-6),
        "{:?}",
        mesh.mesh.normals
    );
    let uvs = mesh.corner_uvs.as_ref().expect("texture coordinates");
    assert_eq!(uvs[0], [glam::Vec2::ZERO, glam::Vec2::X, glam::Vec2::NEG_Y]);
    let object = description
        .objects
        .iter()
        .find(|o| matches!(o.kind, ObjectKind::Mesh { .. }))
        .expect("the mesh object");
    let corner = object.world.transform_point3(Vec3::new(1000.0, 0.0, 0.0));
    assert!((corner - Vec3::X).length() < 1e-5, "{corner}");
}

/// Material features the renderer does not read are named in one warning per
/// material, with what is drawn instead.
#[test]
fn unread_material_features_are_named() {
    let mut document = triangle_document([0, 1, 2]);
    document["meshes"][0]["primitives"][0]["material"] = json!(0);
    // The normal map's image is never opened, so it need not exist. Emission is drawn,
    // so it is not named.
    document["materials"] = json!([{
        "name": "Leaves", "alphaMode": "MASK", "emissiveFactor": [1.0, 0.5, 0.0], "normalTexture": {"index": 0}
    }]);
    document["textures"] = json!([{"source": 0}]);
    document["images"] = json!([{"uri": "leaves_normal.png"}]);
    let description = import_json(&document, None).expect("imports");
    let warning = description
        .warnings
        .iter()
        .find(|w| w.contains("does not read"))
        .unwrap_or_else(|| panic!("no warning in {:?}", description.warnings));
    assert!(
        warning.contains("Leaves")
            && warning.contains("alphaMode Mask (drawn opaque)")
            && warning.contains("normalTexture")
            && !warning.contains("emission"),
        "{warning}"
    );
    let plain = import_json(&triangle_document([0, 1, 2]), None).expect("imports");
    assert!(
        !plain.warnings.iter().any(|w| w.contains("does not read")),
        "{:?}",
        plain.warnings
    );
}

/// `emissiveFactor` times `KHR_materials_emissive_strength` is radiance the surface
/// gives off: a black emissive triangle seen straight on has exactly that radiance,
/// and a negative strength is refused by name.
#[test]
fn emission_is_seen_as_the_factor_times_the_strength() {
    use engine::render::integrators::Integrator;
    use glam::Vec3A;
    let mut document = triangle_document([0, 1, 2]);
    document["extensionsUsed"] = json!(["KHR_materials_emissive_strength"]);
    document["meshes"][0]["primitives"][0]["material"] = json!(0);
    document["materials"] = json!([{
        "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0},
        "emissiveFactor": [0.2, 0.4, 0.8],
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 5.0}}
    }]);
    let description = import_json(&document, None).expect("imports");
    assert!(
        description.materials[0].mapping.contains("emission"),
        "{}",
        description.materials[0].mapping
    );
    let mut rt = runtime(8, 8);
    rt.spawn(&description);
    rt.run_frame();
    let whitted = system_tests::whitted();
    let scene = rt.world.resource::<RenderScene>();
    let seen = whitted.radiance(scene, Vec3A::new(0.25, 0.25, 1.0), Vec3A::NEG_Z);
    assert!((seen - Vec3::new(1.0, 2.0, 4.0)).abs().max_element() < 1e-6, "{seen}");
    let missed = whitted.radiance(scene, Vec3A::new(2.0, 2.0, 1.0), Vec3A::NEG_Z);
    assert_eq!(missed, Vec3::ZERO);

    document["materials"][0]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = json!(-1.0);
    let message = import_json(&document, None).expect_err("negative strength").to_string();
    assert!(message.contains("emission"), "{message}");
}

/// The triangle document with `material` on its primitive and `extensions` in
/// `extensionsUsed`; the one texture's image is never opened, so it need not exist.
fn with_material(material: Value, extensions: &[&str]) -> Value {
    let mut document = triangle_document([0, 1, 2]);
    document["meshes"][0]["primitives"][0]["material"] = json!(0);
    document["materials"] = json!([material]);
    document["textures"] = json!([{"source": 0}]);
    document["images"] = json!([{"uri": "never_opened.png"}]);
    document["extensionsUsed"] = json!(extensions);
    document
}

/// The warnings of importing `document`, which must import.
fn warnings_of(document: &Value) -> Vec<String> {
    import_json(document, None).expect("imports").warnings
}

/// The one warning containing `needle`.
fn warning_with(warnings: &[String], needle: &str) -> String {
    let found: Vec<&String> = warnings.iter().filter(|w| w.contains(needle)).collect();
    assert_eq!(found.len(), 1, "one warning with {needle:?} in {warnings:?}");
    found[0].clone()
}

/// Clear smooth glass: white, roughness 0, metallic 0, full transmission.
fn clear_glass() -> Value {
    json!({
        "name": "Glass",
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0},
        "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}
    })
}

/// What glass asks for beyond smooth clear full transmission is named, each with what
/// is drawn instead; clear glass gives no material warning.
#[test]
fn glass_simplifications_are_named() {
    let transmission = ["KHR_materials_transmission"];
    let clear = warnings_of(&with_material(clear_glass(), &transmission));
    assert!(!clear.iter().any(|w| w.contains("Glass")), "{clear:?}");

    let mut partial = clear_glass();
    partial["extensions"]["KHR_materials_transmission"]["transmissionFactor"] = json!(0.3);
    let warning = warning_with(&warnings_of(&with_material(partial, &transmission)), "Glass");
    assert!(
        warning.contains("transmissionFactor 0.30 (drawn as glass that transmits fully)"),
        "{warning}"
    );

    let mut textured = clear_glass();
    textured["extensions"]["KHR_materials_transmission"]["transmissionTexture"] = json!({"index": 0});
    textured["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    let warning = warning_with(&warnings_of(&with_material(textured, &transmission)), "Glass");
    assert!(
        warning.contains("transmissionTexture (the factor decides)"),
        "{warning}"
    );
    assert!(
        warning.contains("baseColorTexture on glass (glass is clear)"),
        "{warning}"
    );

    let mut tinted_rough = clear_glass();
    tinted_rough["pbrMetallicRoughness"] =
        json!({"baseColorFactor": [0.8, 0.2, 0.2, 1.0], "roughnessFactor": 0.5, "metallicFactor": 0.25});
    let description = import_json(&with_material(tinted_rough, &transmission), None).expect("imports");
    let warning = warning_with(&description.warnings, "Glass");
    assert!(
        warning.contains("baseColorFactor [0.80, 0.20, 0.20] on glass (glass is clear"),
        "{warning}"
    );
    assert!(
        warning.contains("roughnessFactor 0.50 on glass (drawn as smooth glass)"),
        "{warning}"
    );
    assert!(warning.contains("metallicFactor 0.25 on glass"), "{warning}");
    assert!(
        matches!(description.materials[0].material, Material::Dielectric { .. }),
        "still glass"
    );

    // glTF's defaults (roughness 1, metallic 1) on a transmissive material are named too.
    let defaults = json!({"name": "Glass", "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}});
    let warning = warning_with(&warnings_of(&with_material(defaults, &transmission)), "Glass");
    assert!(warning.contains("roughnessFactor 1.00 on glass"), "{warning}");
}

/// Extensions in `extensionsUsed` that the importer does not read are named one by one.
#[test]
fn unread_extensions_are_named() {
    let material = json!({
        "extensions": {"KHR_materials_dispersion": {"dispersion": 0.1}, "KHR_materials_clearcoat": {"clearcoatFactor": 1.0}}
    });
    let warnings = warnings_of(&with_material(
        material,
        &[
            "KHR_materials_dispersion",
            "KHR_materials_clearcoat",
            "KHR_materials_ior",
        ],
    ));
    for name in ["KHR_materials_dispersion", "KHR_materials_clearcoat"] {
        let warning = warning_with(&warnings, name);
        assert!(warning.contains("is used but not read"), "{warning}");
    }
    assert!(
        !warnings.iter().any(|w| w.contains("KHR_materials_ior")),
        "{warnings:?}"
    );
    for read in engine::import::READ_EXTENSIONS {
        let warnings = warnings_of(&with_material(json!({}), &[read]));
        assert!(!warnings.iter().any(|w| w.contains(read)), "{read}: {warnings:?}");
    }
}

/// Skins and morph targets are not applied, and say so, naming the node and the mesh.
#[test]
fn skins_and_morph_targets_are_named() {
    let mut document = triangle_document([0, 1, 2]);
    document["skins"] = json!([{"joints": [0]}]);
    document["nodes"][0]["skin"] = json!(0);
    document["nodes"][0]["name"] = json!("Body");
    document["meshes"][0]["name"] = json!("Face");
    document["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": 0}]);
    document["meshes"][0]["weights"] = json!([0.5]);
    let warnings = warnings_of(&document);
    let skins = warning_with(&warnings, "skins are not applied");
    assert!(skins.contains("node 0 'Body' (skin 0)"), "{skins}");
    let morphs = warning_with(&warnings, "morph targets are not applied");
    assert!(morphs.contains("mesh 0 'Face' (1 targets)"), "{morphs}");
}

/// A node whose scale puts its mesh beyond the coordinate limit is refused by name
/// (it would place the default camera at NaN).
#[test]
fn bounds_beyond_the_coordinate_limit_name_the_node() {
    let mut document = triangle_document([0, 1, 2]);
    document["nodes"][0]["scale"] = json!([1e30, 1e30, 1e30]);
    let error = import_json(&document, None).expect_err("bounds overflow");
    assert!(matches!(error, ImportError::Node { node: 0, .. }), "{error}");
    assert!(error.to_string().contains("beyond the 1e12 m"), "{error}");
    document["nodes"][0]["scale"] = json!([1e6, 1e6, 1e6]);
    import_json(&document, None).expect("a megametre triangle is fine");
}

/// docs/gltf.md's support table is `GLTF_FEATURES`, row for row.
#[test]
fn the_documented_support_table_is_the_importers() {
    use engine::import::GLTF_FEATURES;
    let docs = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/gltf.md"))
        .expect("read docs/gltf.md");
    let section = docs
        .split("\n## ")
        .find(|s| s.starts_with("What is read, warned about, refused"))
        .expect("docs/gltf.md has the section");
    let documented: Vec<&str> = section.lines().filter(|l| l.starts_with('|')).skip(2).collect();
    let expected: Vec<String> = GLTF_FEATURES
        .iter()
        .map(|f| format!("| {} | {} | {} |", f.feature, f.support.label(), f.note))
        .collect();
    let table = format!("| feature | handling | note |\n|---|---|---|\n{}", expected.join("\n"));
    assert_eq!(
        documented, expected,
        "docs/gltf.md's table differs from GLTF_FEATURES; the table should read:\n{table}"
    );
}
