//! A `.glb` writer for meshes with our materials (and PNG base-colour textures) and
//! keyframed motion (one glTF animation), one perspective camera and directional lights
//! (`KHR_lights_punctual`), with glass as `KHR_materials_transmission` +
//! `KHR_materials_ior` + `KHR_materials_volume`.

use glam::{Vec2, Vec3};
use gltf::json::Value;
use serde_json::json;

use crate::geometry::Mesh;
use crate::scene::{DirectionalLight, KeyframeAnimation, KeyframeInterpolation, Material, Transform};

/// A mesh placed in the exported scene.
#[derive(Clone, Debug)]
pub struct ExportObject {
    /// Node and mesh name.
    pub name: String,
    /// The geometry (with normals).
    pub mesh: Mesh,
    /// Its material.
    pub material: Material,
    /// Its placement.
    pub transform: Transform,
    /// Keyframed motion, written as channels of the file's one animation.
    pub animation: Option<KeyframeAnimation>,
    /// A base-colour texture, written into the binary chunk.
    pub base_color_texture: Option<ExportTexture>,
}

/// A PNG image a material's base colour is multiplied by, repeated over the surface.
#[derive(Clone, Debug)]
pub struct ExportTexture {
    /// The PNG file's bytes.
    pub png: Vec<u8>,
    /// Texture coordinates (`TEXCOORD_0`), one per vertex of the object's mesh.
    pub uvs: Vec<Vec2>,
}

/// A scene to write.
#[derive(Clone, Debug, Default)]
pub struct ExportScene {
    /// Meshes.
    pub objects: Vec<ExportObject>,
    /// Camera placement and vertical field of view (radians).
    pub camera: Option<(Transform, f32)>,
    /// Directional lights with their placement (light travels along local -Z).
    pub lights: Vec<(Transform, DirectionalLight)>,
}

fn transform_json(t: &Transform) -> Value {
    json!({
        "translation": t.translation.to_array(),
        "rotation": t.rotation.to_array(),
        "scale": t.scale.to_array(),
    })
}

fn material_json(name: &str, material: &Material) -> Value {
    match *material {
        Material::Diffuse { albedo } => json!({
            "name": name,
            "pbrMetallicRoughness": {"baseColorFactor": [albedo.x, albedo.y, albedo.z, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
        }),
        Material::Metal { reflectance } => json!({
            "name": name,
            "pbrMetallicRoughness": {"baseColorFactor": [reflectance.x, reflectance.y, reflectance.z, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.02},
        }),
        Material::Dielectric { ior, absorption } => {
            let mut extensions = json!({
                "KHR_materials_transmission": {"transmissionFactor": 1.0},
                "KHR_materials_ior": {"ior": ior},
            });
            if absorption != Vec3::ZERO {
                // Light keeps exp(-sigma * 1 m) of its energy over the 1 m attenuation distance.
                let color = (-absorption).exp();
                extensions["KHR_materials_volume"] =
                    json!({"thicknessFactor": 1.0, "attenuationDistance": 1.0, "attenuationColor": color.to_array()});
            }
            json!({
                "name": name,
                "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0},
                "extensions": extensions,
            })
        }
    }
}

/// Encodes the scene as GLB bytes.
pub fn write_glb(scene: &ExportScene) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: &[u8], target: u32| {
        let offset = bin.len();
        bin.extend_from_slice(bytes);
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut view = json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if target != 0 {
            view["target"] = json!(target);
        }
        views.push(view);
        views.len() - 1
    };
    let (mut meshes, mut materials, mut nodes) = (Vec::new(), Vec::new(), Vec::new());
    let (mut samplers, mut channels) = (Vec::new(), Vec::new());
    let (mut textures, mut images) = (Vec::new(), Vec::new());
    for object in &scene.objects {
        let mesh = &object.mesh;
        let floats = |v: &[Vec3]| {
            v.iter()
                .flat_map(|p| p.to_array())
                .flat_map(f32::to_le_bytes)
                .collect::<Vec<u8>>()
        };
        let (lo, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
        let position_view = push_view(&mut bin, &floats(&mesh.positions), 34962);
        let normal_view = push_view(&mut bin, &floats(&mesh.normals), 34962);
        let index_bytes: Vec<u8> = mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
        let index_view = push_view(&mut bin, &index_bytes, 34963);
        let count = mesh.positions.len();
        accessors.push(json!({"bufferView": position_view, "componentType": 5126, "count": count, "type": "VEC3", "min": lo.to_array(), "max": hi.to_array()}));
        accessors.push(json!({"bufferView": normal_view, "componentType": 5126, "count": count, "type": "VEC3"}));
        accessors.push(json!({"bufferView": index_view, "componentType": 5125, "count": mesh.triangles.len() * 3, "type": "SCALAR"}));
        let first = accessors.len() - 3;
        let mut attributes = json!({"POSITION": first, "NORMAL": first + 1});
        let mut material = material_json(&object.name, &object.material);
        if let Some(texture) = &object.base_color_texture {
            let uv_bytes: Vec<u8> = texture
                .uvs
                .iter()
                .flat_map(|uv| uv.to_array())
                .flat_map(f32::to_le_bytes)
                .collect();
            let uv_view = push_view(&mut bin, &uv_bytes, 34962);
            accessors.push(
                json!({"bufferView": uv_view, "componentType": 5126, "count": texture.uvs.len(), "type": "VEC2"}),
            );
            attributes["TEXCOORD_0"] = json!(accessors.len() - 1);
            let image_view = push_view(&mut bin, &texture.png, 0);
            images.push(json!({"bufferView": image_view, "mimeType": "image/png"}));
            textures.push(json!({"source": images.len() - 1}));
            material["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": textures.len() - 1});
        }
        materials.push(material);
        meshes.push(json!({
            "name": object.name,
            "primitives": [{"attributes": attributes, "indices": first + 2, "material": materials.len() - 1, "mode": 4}],
        }));
        let mut node = transform_json(&object.transform);
        node["name"] = json!(object.name);
        node["mesh"] = json!(meshes.len() - 1);
        nodes.push(node);
        let Some(animation) = &object.animation else {
            continue;
        };
        let node = nodes.len() - 1;
        let tracks: [(&str, Option<(&[f32], Vec<f32>, KeyframeInterpolation, &str)>); 3] = [
            (
                "translation",
                animation.translation.as_ref().map(|t| {
                    let values = t.values().iter().flat_map(|v| v.to_array()).collect();
                    (t.times(), values, t.interpolation(), "VEC3")
                }),
            ),
            (
                "rotation",
                animation.rotation.as_ref().map(|t| {
                    let values = t.values().iter().flat_map(|v| v.to_array()).collect();
                    (t.times(), values, t.interpolation(), "VEC4")
                }),
            ),
            (
                "scale",
                animation.scale.as_ref().map(|t| {
                    let values = t.values().iter().flat_map(|v| v.to_array()).collect();
                    (t.times(), values, t.interpolation(), "VEC3")
                }),
            ),
        ];
        for (path, track) in tracks {
            let Some((times, values, interpolation, kind)) = track else {
                continue;
            };
            let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
            let time_view = push_view(&mut bin, &bytes(times), 0);
            let value_view = push_view(&mut bin, &bytes(&values), 0);
            let (first, last) = (times[0], times[times.len() - 1]);
            accessors.push(json!({"bufferView": time_view, "componentType": 5126, "count": times.len(), "type": "SCALAR", "min": [first], "max": [last]}));
            let per_value = if kind == "VEC4" { 4 } else { 3 };
            accessors.push(json!({"bufferView": value_view, "componentType": 5126, "count": values.len() / per_value, "type": kind}));
            let interpolation = match interpolation {
                KeyframeInterpolation::Step => "STEP",
                KeyframeInterpolation::Linear => "LINEAR",
                KeyframeInterpolation::CubicSpline => "CUBICSPLINE",
            };
            samplers.push(
                json!({"input": accessors.len() - 2, "output": accessors.len() - 1, "interpolation": interpolation}),
            );
            channels.push(json!({"sampler": samplers.len() - 1, "target": {"node": node, "path": path}}));
        }
    }
    let mut root = json!({
        "asset": {"version": "2.0", "generator": "caustics engine asset writer"},
        "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume", "KHR_lights_punctual"],
    });
    if let Some((transform, yfov)) = &scene.camera {
        root["cameras"] = json!([{"type": "perspective", "perspective": {"yfov": yfov, "znear": 0.01}}]);
        let mut node = transform_json(transform);
        node["name"] = json!("Camera");
        node["camera"] = json!(0);
        nodes.push(node);
    }
    if !scene.lights.is_empty() {
        let lights: Vec<Value> = scene
            .lights
            .iter()
            .map(|(_, l)| json!({"type": "directional", "intensity": l.irradiance, "color": l.color.to_array()}))
            .collect();
        root["extensions"] = json!({"KHR_lights_punctual": {"lights": lights}});
        for (i, (transform, _)) in scene.lights.iter().enumerate() {
            let mut node = transform_json(transform);
            node["name"] = json!(format!("Sun {i}"));
            node["extensions"] = json!({"KHR_lights_punctual": {"light": i}});
            nodes.push(node);
        }
    }
    if !channels.is_empty() {
        root["animations"] = json!([{"name": "Motion", "samplers": samplers, "channels": channels}]);
    }
    root["scene"] = json!(0);
    root["scenes"] = json!([{"nodes": (0..nodes.len()).collect::<Vec<_>>()}]);
    root["nodes"] = Value::Array(nodes);
    root["meshes"] = Value::Array(meshes);
    root["materials"] = Value::Array(materials);
    if !textures.is_empty() {
        root["textures"] = Value::Array(textures);
        root["images"] = Value::Array(images);
    }
    root["accessors"] = Value::Array(accessors);
    root["bufferViews"] = Value::Array(views);
    root["buffers"] = json!([{"byteLength": bin.len()}]);
    glb_bytes(root.to_string().into_bytes(), bin)
}

/// Packs a JSON chunk and a binary chunk into a GLB container.
fn glb_bytes(mut json: Vec<u8>, bin: Vec<u8>) -> Vec<u8> {
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}
