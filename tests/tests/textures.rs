//! Base-colour textures and vertex colours through the real importer and frame
//! schedule: the radiance of a textured Lambertian floor is
//! `factor * texel / pi * E cos(theta)` at each texel,
//! unreadable images and missing texture coordinates are warnings that leave the
//! factor alone, and hits on merged (flattened) static objects read the same texels
//! as before the merge, mirrored parts included.

use std::f32::consts::PI;
use std::path::Path;
use std::sync::Arc;

use base64::Engine as _;
use engine::geometry::{Mesh, shapes};
use engine::import::import_gltf_slice;
use engine::prelude::*;
use engine::render::integrators::Integrator;
use engine::scene::{BaseColorTexture, Filter, Texture, Wrap};
use glam::{Vec2, Vec3, Vec3A};
use serde_json::{Value, json};
use system_tests::{add_light, add_mesh, diffuse, runtime};

/// Linear value of an 8-bit sRGB code.
fn linear(code: u8) -> f32 {
    let v = f32::from(code) / 255.0;
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// 2 x 2 texels, rows from the top: red, green / blue, grey 188.
const TEXELS: [[u8; 3]; 4] = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [188, 188, 188]];

fn png_2x2() -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, 2, 2);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().expect("header");
    writer.write_image_data(TEXELS.as_flattened()).expect("pixels");
    writer.finish().expect("finish");
    out
}

fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// A 2 m square floor at y = 0 whose texture coordinates are `u = (x + 1) / 2`,
/// `v = (z + 1) / 2`, with a material of base colour factor 0.5 and a texture whose
/// image is `image_uri`, read with nearest filtering. `with_uvs: false` leaves out
/// TEXCOORD_0.
fn textured_floor(image_uri: &str, with_uvs: bool) -> Value {
    let mut bytes = Vec::new();
    let corners = [[-1.0f32, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]];
    for [x, z] in corners {
        for c in [x, 0.0, z] {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for _ in corners {
        for c in [0.0f32, 1.0, 0.0] {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for [x, z] in corners {
        for c in [(x + 1.0) / 2.0, (z + 1.0) / 2.0] {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    let mut attributes = json!({"POSITION": 0, "NORMAL": 1});
    if with_uvs {
        attributes["TEXCOORD_0"] = json!(2);
    }
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        // A light of 2 W/m^2 shining straight down: its node turns -Z to -Y.
        "nodes": [
            {"mesh": 0},
            {"rotation": [-std::f32::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f32::consts::FRAC_1_SQRT_2],
             "extensions": {"KHR_lights_punctual": {"light": 0}}}
        ],
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 2.0}]}},
        "meshes": [{"primitives": [{"attributes": attributes, "indices": 3, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {
            "baseColorFactor": [0.5, 0.5, 0.5, 1.0],
            "baseColorTexture": {"index": 0},
            "metallicFactor": 0.0
        }}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}],
        "images": [{"uri": image_uri}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48},
            {"buffer": 0, "byteOffset": 96, "byteLength": 32},
            {"buffer": 0, "byteOffset": 128, "byteLength": 12}
        ],
        "buffers": [{"byteLength": 140, "uri": data_uri("application/octet-stream", &bytes)}]
    })
}

/// Imports `document` into a runtime and runs a frame; returns the runtime and the
/// import's warnings.
fn render(document: &Value) -> (Runtime, Vec<String>) {
    let description =
        import_gltf_slice(document.to_string().as_bytes(), None, Path::new("floor.gltf")).expect("import");
    let mut rt = runtime(16, 16);
    rt.spawn(&description);
    rt.run_frame();
    (rt, description.warnings)
}

/// Radiance seen straight down onto the floor at `(x, z)`.
fn radiance_at(rt: &Runtime, x: f32, z: f32) -> Vec3 {
    let whitted = system_tests::whitted();
    let scene = rt.world.resource::<RenderScene>();
    whitted.radiance(scene, Vec3A::new(x, 2.0, z), Vec3A::NEG_Y)
}

fn assert_close(got: Vec3, expected: Vec3, what: &str) {
    assert!(
        (got - expected).abs().max_element() <= 1e-4 * expected.max_element().max(1.0),
        "{what}: radiance {got}, expected {expected}"
    );
}

/// Each texel's quarter of the floor has radiance `0.5 * texel / pi * E`.
#[test]
fn an_imported_texture_scales_the_albedo_where_its_coordinates_say() {
    let (rt, warnings) = render(&textured_floor(&data_uri("image/png", &png_2x2()), true));
    assert!(
        !warnings.iter().any(|w| w.contains("texture") || w.contains("TEXCOORD")),
        "{warnings:?}"
    );
    assert_each_texel(&rt, "data URI");
}

/// Each quarter of the floor shows its texel: `0.5 * texel / pi * E`.
fn assert_each_texel(rt: &Runtime, what: &str) {
    // Texel centres: u = (x + 1) / 2 = 0.25 or 0.75, v likewise from z.
    for (texel, (x, z)) in TEXELS.iter().zip([(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)]) {
        let expected = Vec3::from_array(texel.map(linear)) * (0.5 / PI * 2.0);
        assert_close(
            radiance_at(rt, x, z),
            expected,
            &format!("{what}: texel {texel:?} at ({x}, {z})"),
        );
    }
}

/// An image in a buffer view is read even without the `mimeType` the specification
/// asks for (the decoder knows PNG by its signature), and an image with neither a
/// `uri` nor a `bufferView` is a warning that leaves the factor. The `gltf` crate
/// panics on both (found by the mutation property test).
#[test]
fn images_in_buffer_views_need_no_mime_type_and_sourceless_images_warn() {
    let png = png_2x2();
    let mut in_view = textured_floor("unused.png", true);
    in_view["images"][0] = json!({"bufferView": 4});
    in_view["bufferViews"]
        .as_array_mut()
        .expect("views")
        .push(json!({"buffer": 1, "byteLength": png.len()}));
    in_view["buffers"].as_array_mut().expect("buffers").push(json!({
        "byteLength": png.len(), "uri": data_uri("application/octet-stream", &png)
    }));
    let (rt, warnings) = render(&in_view);
    assert!(!warnings.iter().any(|w| w.contains("texture")), "{warnings:?}");
    assert_each_texel(&rt, "buffer view without mimeType");

    let mut sourceless = textured_floor("unused.png", true);
    sourceless["images"][0] = json!({"name": "nothing"});
    let (rt, warnings) = render(&sourceless);
    assert!(
        warnings.iter().any(|w| w.contains("neither a uri nor a bufferView")),
        "{warnings:?}"
    );
    assert_close(
        radiance_at(&rt, 0.5, 0.5),
        Vec3::splat(0.5 / PI * 2.0),
        "sourceless image",
    );
}

/// An image that is not PNG or JPEG, or a primitive without the coordinates the
/// texture reads or with too few of them, is a warning, and the floor takes the factor alone (0.5 / pi * E).
#[test]
fn unreadable_textures_and_missing_coordinates_leave_the_factor() {
    let factor_only = Vec3::splat(0.5 / PI * 2.0);
    let mut short_uvs = textured_floor(&data_uri("image/png", &png_2x2()), true);
    short_uvs["accessors"][2]["count"] = json!(3);
    let cases = [
        (short_uvs, "TEXCOORD_0 has 3 values for 4 vertices"),
        (
            textured_floor(&data_uri("image/png", b"GIF89a not a png"), true),
            "neither PNG nor JPEG",
        ),
        (
            textured_floor(&data_uri("image/png", &png_2x2()[..40]), true),
            "not a readable PNG",
        ),
        (textured_floor("missing.png", true), "given as bytes"),
        (
            textured_floor(&data_uri("image/png", &png_2x2()), false),
            "no TEXCOORD_0",
        ),
    ];
    for (document, said) in cases {
        let (rt, warnings) = render(&document);
        assert!(
            warnings.iter().any(|w| w.contains(said)),
            "expected {said:?} in {warnings:?}"
        );
        for (x, z) in [(-0.5, -0.5), (0.5, 0.5)] {
            assert_close(radiance_at(&rt, x, z), factor_only, &format!("{said}: at ({x}, {z})"));
        }
    }
}

/// `KHR_texture_transform` turns the coordinates a quarter turn counter-clockwise,
/// `(u, v) -> (v, -u)`, then moves them by (0, 1): each quarter of the floor reads
/// the texel its turned coordinates name.
#[test]
fn texture_transforms_move_the_coordinates() {
    let mut document = textured_floor(&data_uri("image/png", &png_2x2()), true);
    document["extensionsUsed"] = json!(["KHR_lights_punctual", "KHR_texture_transform"]);
    document["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] = json!({
        "KHR_texture_transform": {"offset": [0.0, 1.0], "rotation": std::f32::consts::FRAC_PI_2}
    });
    let (rt, warnings) = render(&document);
    assert!(
        !warnings.iter().any(|w| w.contains("texture") || w.contains("TEXCOORD")),
        "{warnings:?}"
    );
    // (x, z) -> (u, v) = ((x + 1) / 2, (z + 1) / 2) -> (v, 1 - u): the texel there.
    let seen = [((-0.5, -0.5), 2), ((0.5, -0.5), 0), ((-0.5, 0.5), 3), ((0.5, 0.5), 1)];
    for ((x, z), texel) in seen {
        let expected = Vec3::from_array(TEXELS[texel].map(linear)) * (0.5 / PI * 2.0);
        assert_close(radiance_at(&rt, x, z), expected, &format!("turned, at ({x}, {z})"));
    }
}

/// `COLOR_0` (normalised u8 RGBA here: red, green, blue, white at the four corners)
/// scales the factor, interpolated across each triangle: at `(x, z) = (0, 0.5)`, a
/// quarter of the way along both edges of the first triangle from its red corner.
#[test]
fn vertex_colours_scale_the_albedo() {
    let mut document = textured_floor(&data_uri("image/png", &png_2x2()), false);
    document["materials"][0]["pbrMetallicRoughness"]
        .as_object_mut()
        .expect("pbr")
        .remove("baseColorTexture");
    let colours: [u8; 16] = [255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255];
    document["buffers"].as_array_mut().expect("buffers").push(json!({
        "byteLength": 16, "uri": data_uri("application/octet-stream", &colours)
    }));
    document["bufferViews"]
        .as_array_mut()
        .expect("views")
        .push(json!({"buffer": 1, "byteLength": 16}));
    document["accessors"].as_array_mut().expect("accessors").push(json!({
        "bufferView": 4, "componentType": 5121, "normalized": true, "count": 4, "type": "VEC4"
    }));
    document["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = json!(4);
    let (rt, warnings) = render(&document);
    assert!(!warnings.iter().any(|w| w.contains("COLOR_0")), "{warnings:?}");
    let expected = Vec3::new(0.5, 0.25, 0.25) * (0.5 / PI * 2.0);
    assert_close(radiance_at(&rt, 0.0, 0.5), expected, "between the corners");
    // Near the white corner (-1, -1) of the second triangle (red, blue, white corners):
    // weights 0.0005 red, 0.0005 blue, 0.999 white.
    assert_close(
        radiance_at(&rt, -0.999, -0.999),
        Vec3::new(0.9995, 0.999, 0.9995) * (0.5 / PI * 2.0),
        "near the white corner",
    );
}

/// An image file next to the `.gltf` is read; one outside its folder is refused with
/// a warning.
#[test]
fn image_files_next_to_the_document_are_read() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(dir.path().join("stones.png"), png_2x2()).expect("write image");
    for (uri, texture_read) in [("stones.png", true), ("../stones.png", false)] {
        let path = dir.path().join("floor.gltf");
        std::fs::write(&path, textured_floor(uri, true).to_string()).expect("write document");
        let description = engine::import::import_gltf(&path).expect("import");
        let mapping = &description.materials[0].mapping;
        assert_eq!(
            mapping.contains("base colour texture"),
            texture_read,
            "{uri}: {mapping}"
        );
        let refused = description
            .warnings
            .iter()
            .any(|w| w.contains("outside the document's folder"));
        assert_eq!(refused, !texture_read, "{uri}: {:?}", description.warnings);
    }
}

/// Texture coordinates `(x, z)` mapped from the floor's square `[-1, 1]^2` to `[0, 1]^2`.
fn planar_uvs(mesh: &Mesh) -> Arc<[[Vec2; 3]]> {
    mesh.triangles
        .iter()
        .map(|t| t.map(|v| (Vec2::new(mesh.positions[v as usize].x, mesh.positions[v as usize].z) + 1.0) / 2.0))
        .collect()
}

/// Two interleaved halves of a checkerboard, one mirrored in x, both textured in their
/// own frame, merge from the second frame on: every point reads the same texel before
/// and after, the one its own frame's coordinates name. The texels are finer than the
/// tiles, so a hit's corner weights read in the wrong order would read another texel.
#[test]
fn merged_and_mirrored_objects_read_their_own_texels() {
    const SIDE: usize = 16;
    let texels: Vec<[u8; 3]> = (0..SIDE * SIDE)
        .map(|i| [i as u8, 255 - i as u8, (i * 7 % 256) as u8])
        .collect();
    let texture = Texture::new(
        SIDE as u32,
        SIDE as u32,
        texels.clone(),
        [Wrap::Repeat; 2],
        Filter::Nearest,
    );
    let texture = Arc::new(texture.expect("texture"));
    let mut rt = runtime(8, 8);
    for mirrored in [false, true] {
        let mesh = shapes::checker_floor("half", 1.0, 4, 0);
        let corner_uvs = planar_uvs(&mesh);
        let scale = if mirrored { Vec3::new(-1.0, 1.0, 1.0) } else { Vec3::ONE };
        let entity = add_mesh(
            &mut rt,
            mesh.clone(),
            diffuse(1.0),
            Transform {
                scale,
                ..Transform::IDENTITY
            },
        );
        rt.world
            .entity_mut(entity)
            .insert(BaseColorTexture::new(texture.clone(), corner_uvs, &mesh));
    }
    add_light(&mut rt, Vec3::Y, 2.0);
    let expected = |x: f32, z: f32| {
        // Parity-0 tiles of 0.5 m are the first object's; the mirrored one covers the others.
        let (column, row) = (((x + 1.0) * 2.0) as u32, ((z + 1.0) * 2.0) as u32);
        let local_x = if (column + row) % 2 == 0 { x } else { -x };
        let texel = |c: f32| ((c + 1.0) / 2.0 * SIDE as f32) as usize;
        Vec3::from_array(texels[texel(z) * SIDE + texel(local_x)].map(linear)) * (2.0 / PI)
    };
    // In every tile, points off its diagonal on both of its triangles.
    let points: Vec<(f32, f32)> = [-0.75f32, -0.25, 0.25, 0.75]
        .into_iter()
        .flat_map(|x| [-0.75f32, -0.25, 0.25, 0.75].map(|z| (x, z)))
        .flat_map(|(x, z)| [(x + 0.17, z + 0.06), (x - 0.08, z - 0.19)])
        .collect();
    for frame in 0..2 {
        rt.run_frame();
        let merged = rt.world.resource::<RenderScene>().merged_instance_count();
        assert_eq!(merged, if frame == 0 { 0 } else { 2 }, "frame {frame}");
        for &(x, z) in &points {
            assert_close(
                radiance_at(&rt, x, z),
                expected(x, z),
                &format!("frame {frame}, ({x}, {z})"),
            );
        }
    }
}

/// A floor 2 m wide under a 256 x 256 texture of one-texel black and white squares,
/// read nearest-texel when magnified, lit by 2 W/m^2 from straight above, rendered
/// through the frame schedule (16 x 16 pixels, camera straight down from `height` m).
/// `scaled` makes the floor a 1 m mesh scaled by 2, which must look the same.
fn fine_checker_frame(height: f32, fov_degrees: f32, scaled: bool) -> Vec<Vec3> {
    const SIDE: usize = 256;
    let texels = (0..SIDE * SIDE)
        .map(|i| {
            if (i % SIDE + i / SIDE).is_multiple_of(2) {
                [0; 3]
            } else {
                [255; 3]
            }
        })
        .collect();
    let texture = Texture::new(SIDE as u32, SIDE as u32, texels, [Wrap::Repeat; 2], Filter::Nearest);
    let mut rt = runtime(16, 16);
    // The same triangles and texture coordinates either way.
    let unit = shapes::floor("floor", 1.0);
    let corner_uvs = planar_uvs(&unit);
    let (mesh, transform) = if scaled {
        let scale = Vec3::splat(2.0);
        (
            shapes::floor("floor", 0.5),
            Transform {
                scale,
                ..Transform::IDENTITY
            },
        )
    } else {
        (unit, Transform::IDENTITY)
    };
    let floor = add_mesh(&mut rt, mesh.clone(), diffuse(1.0), transform);
    rt.world.entity_mut(floor).insert(BaseColorTexture::new(
        Arc::new(texture.expect("texture")),
        corner_uvs,
        &mesh,
    ));
    add_light(&mut rt, Vec3::Y, 2.0);
    system_tests::add_camera(&mut rt, Vec3::new(0.0, height, 0.0), Vec3::ZERO, fov_degrees);
    rt.run_frame();
    rt.world.resource::<Framebuffer>().pixels.clone()
}

/// Seen from far away (a pixel spans about 15 texels), each pixel of the fine
/// checker reads its mip pyramid's mean (sRGB 188, linear 0.5029) instead of aliasing
/// to single black or white texels; seen from close by (a pixel spans a third of a
/// texel), the same frame path reads the full-size texels.
#[test]
fn distant_textures_read_their_mip_pyramid_and_close_ones_the_texels() {
    let white = 2.0 / PI;
    // 1.5 m of floor across 16 pixels: 12 texels per pixel at the centre.
    let far = fine_checker_frame(10.0, 2.0 * (0.75f32 / 10.0).atan().to_degrees(), false);
    for (i, pixel) in far.iter().enumerate() {
        let expected = 0.5029 * white;
        assert!(
            (pixel.x - expected).abs() <= 0.01 * expected,
            "far pixel {i}: {pixel}, expected {expected}"
        );
    }
    // 4 cm across 16 pixels: a pixel spans a third of a texel, also on a floor whose
    // transform scales it by 2 (a footprint taken into its frame the wrong way would
    // read a level 2 deeper, past the full-size image).
    for scaled in [false, true] {
        let near = fine_checker_frame(0.2, 2.0 * (0.02f32 / 0.2).atan().to_degrees(), scaled);
        for (i, pixel) in near.iter().enumerate() {
            assert!(
                pixel.x.abs() < 1e-6 || (pixel.x - white).abs() < 1e-4 * white,
                "near pixel {i} (scaled: {scaled}): {pixel} is not one texel"
            );
        }
        assert!(near.iter().any(|p| p.x > 0.5) && near.iter().any(|p| p.x < 0.1));
    }
}

/// The sampler's minification filter says whether the pyramid is built: none given or
/// a `*_MIPMAP_*` filter builds it (a 2 x 2 image has two levels), `NEAREST` or
/// `LINEAR` reads the full-size image at every distance.
#[test]
fn the_minification_filter_decides_the_mip_pyramid() {
    for (min_filter, levels) in [
        (None, 2),
        (Some(9987), 2),
        (Some(9984), 2),
        (Some(9728), 1),
        (Some(9729), 1),
    ] {
        let mut document = textured_floor(&data_uri("image/png", &png_2x2()), true);
        if let Some(filter) = min_filter {
            document["samplers"][0]["minFilter"] = json!(filter);
        }
        let description =
            import_gltf_slice(document.to_string().as_bytes(), None, Path::new("floor.gltf")).expect("import");
        let texture = description.materials[0].base_color_texture.as_ref().expect("texture");
        assert_eq!(texture.level_count(), levels, "minFilter {min_filter:?}");
    }
}
