//! Walks a glTF document (default scene, node hierarchy, meshes, materials and their
//! base-colour textures, cameras, `KHR_lights_punctual` directional lights) into a
//! [`SceneDescription`], with a warning for each thing it meets and does not read
//! (see [`super::GLTF_FEATURES`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{Affine2, Affine3A, Mat2, Mat4, Quat, Vec2, Vec3};
use gltf::mesh::Mode;
use gltf::texture::{MagFilter, MinFilter, WrappingMode};

use super::accessor::{read_attribute_vec3, read_colors, read_indices, read_texcoords, view_bytes};
use super::animation::read_animations;
use super::buffers::{load_buffers, read_uri};
use super::description::{MaterialDescription, MeshDescription, ObjectDescription, ObjectKind, SceneDescription};
use super::images::decode_image;
use super::{DEFAULT_CAMERA, ImportError, MAX_COORDINATE, MAX_NODE_DEPTH, MAX_SCENE_TRIANGLES, READ_EXTENSIONS};
use crate::geometry::Mesh;
use crate::optics::absorption_from_attenuation;
use crate::scene::{Camera, DirectionalLight, Filter, Material, Texture, Transform, Wrap};

/// Metallic factor from which a material counts as metal.
const METAL_MIN_METALLIC: f32 = 0.5;
/// Roughness up to which a metal counts as a mirror.
const MIRROR_MAX_ROUGHNESS: f32 = 0.3;

/// Imports a `.gltf` or `.glb` file.
pub fn import_gltf(path: &Path) -> Result<SceneDescription, ImportError> {
    let bytes = std::fs::read(path).map_err(|source| ImportError::Read {
        file: path.display().to_string(),
        source,
    })?;
    import_gltf_slice(&bytes, path.parent(), path)
}

/// Imports glTF or GLB bytes; `base_dir` resolves external buffer files (none when
/// `None`), `source` names the input in errors.
pub fn import_gltf_slice(
    bytes: &[u8],
    base_dir: Option<&Path>,
    source: &Path,
) -> Result<SceneDescription, ImportError> {
    let file = source.display().to_string();
    let document_error = |message: String| ImportError::Document {
        file: file.clone(),
        message,
    };
    check_glb_header(bytes).map_err(document_error)?;
    check_position_accessors(bytes).map_err(document_error)?;
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| document_error(e.to_string()))?;
    // The `gltf` crate refuses every required extension it does not know, and it does
    // not know KHR_mesh_quantization, which is a matter of reading attributes (the
    // accessor readers do it): take it off the list, then validate.
    let mut root = document.into_json();
    root.extensions_required.retain(|name| name != MESH_QUANTIZATION);
    let document = gltf::Document::from_json(root).map_err(|e| document_error(e.to_string()))?;
    let buffers = load_buffers(&document, blob, base_dir, &file)?;
    let unread_extensions: Vec<String> = document
        .extensions_used()
        .filter(|name| !READ_EXTENSIONS.contains(name))
        .map(|name| format!("extension {name} is used but not read: drawn without it"))
        .collect();
    let mut importer = Importer {
        document: &document,
        file: file.clone(),
        base_dir: base_dir.map(Path::to_owned),
        buffers,
        description: SceneDescription {
            source: source.to_owned(),
            warnings: unread_extensions,
            ..SceneDescription::default()
        },
        mesh_lookup: HashMap::new(),
        material_lookup: HashMap::new(),
        texture_lookup: HashMap::new(),
        skipped_modes: 0,
        degenerate_triangles: 0,
        skipped_lights: 0,
        skipped_cameras: 0,
        skinned_nodes: Vec::new(),
        morphed_meshes: Vec::new(),
        node_objects: HashMap::new(),
    };
    let roots: Vec<gltf::Node> = match document.default_scene().or_else(|| document.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            importer
                .description
                .warnings
                .push("the file has no scene: using every root node".into());
            let mut is_child = vec![false; document.nodes().len()];
            for node in document.nodes() {
                for child in node.children() {
                    is_child[child.index()] = true;
                }
            }
            document.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    };
    let mut on_path = vec![false; document.nodes().len()];
    for root in roots {
        importer.visit_node(&root, None, Affine3A::IDENTITY, 0, &mut on_path)?;
    }
    let (animations, warnings) = read_animations(&document, &importer.buffers, &file)?;
    importer.description.warnings.extend(warnings);
    for (node, animation) in animations {
        if let Some(&object) = importer.node_objects.get(&node) {
            importer.description.objects[object].animation = Some(animation);
        }
    }
    importer.finish()
}

/// The extension that lets vertex attributes be 8- or 16-bit integers.
const MESH_QUANTIZATION: &str = "KHR_mesh_quantization";

/// Rejects GLB headers whose declared length is impossible before the parser sees them.
fn check_glb_header(bytes: &[u8]) -> Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let Some(length_bytes) = bytes.get(8..12) else {
        return Err(format!("GLB header is truncated ({} bytes)", bytes.len()));
    };
    let declared = u32::from_le_bytes([length_bytes[0], length_bytes[1], length_bytes[2], length_bytes[3]]) as usize;
    if declared < 12 || declared > bytes.len() {
        return Err(format!(
            "GLB header declares {declared} bytes, the file has {}",
            bytes.len()
        ));
    }
    Ok(())
}

/// gltf-json 1.4.1 validates a primitive by indexing the accessor list with its
/// POSITION index before that index is checked, and panics on a bad one (found by the
/// property tests): check those indices first.
fn check_position_accessors(bytes: &[u8]) -> Result<(), String> {
    let json = if bytes.starts_with(b"glTF") {
        gltf::Glb::from_slice(bytes).map_err(|e| e.to_string())?.json
    } else {
        std::borrow::Cow::Borrowed(bytes)
    };
    // A document that does not deserialise is reported by the real parse.
    let Ok(root) = gltf::json::Root::from_slice(&json) else {
        return Ok(());
    };
    let positions = gltf::json::validation::Checked::Valid(gltf::json::mesh::Semantic::Positions);
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(index) = primitive.attributes.get(&positions)
                && index.value() >= root.accessors.len()
            {
                return Err(format!(
                    "mesh {m} primitive {p}: POSITION refers to accessor {}, but the file has {} accessor(s)",
                    index.value(),
                    root.accessors.len()
                ));
            }
        }
    }
    Ok(())
}

struct Importer<'a> {
    /// The parsed document, for the JSON fields the `gltf` crate reads with an unchecked
    /// `unwrap` (an image's source, a camera's projection).
    document: &'a gltf::Document,
    file: String,
    /// The folder external images are read from (none for a document given as bytes).
    base_dir: Option<PathBuf>,
    buffers: Vec<Vec<u8>>,
    description: SceneDescription,
    /// (mesh index, primitive index) -> index into `description.meshes`.
    mesh_lookup: HashMap<(usize, usize), usize>,
    /// glTF material index (None: the default material) -> index into `description.materials`.
    material_lookup: HashMap<Option<usize>, usize>,
    /// glTF texture index -> the decoded texture, or `None` when it could not be read.
    texture_lookup: HashMap<usize, Option<Arc<Texture>>>,
    skipped_modes: usize,
    degenerate_triangles: usize,
    skipped_lights: usize,
    skipped_cameras: usize,
    /// "node 3 'Body' (skin 0)" for each node with a skin, which is not applied.
    skinned_nodes: Vec<String>,
    /// Each mesh with morph targets (not applied): its index and "mesh 2 'Face' (4 targets)".
    morphed_meshes: Vec<(usize, String)>,
    /// glTF node index -> index of its object in `description.objects`.
    node_objects: HashMap<usize, usize>,
}

/// "mesh 3 'Name' primitive 1": where a primitive's mesh and warnings came from.
fn primitive_label(mesh: &gltf::Mesh, primitive: &gltf::Primitive) -> String {
    format!(
        "{} primitive {}",
        label("mesh", mesh.index(), mesh.name()),
        primitive.index()
    )
}

fn label(kind: &str, index: usize, name: Option<&str>) -> String {
    match name {
        Some(name) => format!("{kind} {index} '{name}'"),
        None => format!("{kind} {index}"),
    }
}

impl Importer<'_> {
    fn push_object(&mut self, object: ObjectDescription) -> usize {
        self.description.objects.push(object);
        self.description.objects.len() - 1
    }

    fn visit_node(
        &mut self,
        node: &gltf::Node,
        parent: Option<usize>,
        parent_world: Affine3A,
        depth: usize,
        on_path: &mut [bool],
    ) -> Result<(), ImportError> {
        let file = self.file.clone();
        let node_error = |message: String| ImportError::Node {
            file: file.clone(),
            node: node.index(),
            message,
        };
        if on_path[node.index()] {
            return Err(node_error("is its own ancestor (the node graph has a cycle)".into()));
        }
        if depth > MAX_NODE_DEPTH {
            return Err(node_error(format!("is nested deeper than {MAX_NODE_DEPTH} levels")));
        }
        let transform = node_transform(node).map_err(node_error)?;
        let world = parent_world * transform.to_affine();
        let origin = label("node", node.index(), node.name());
        let name = node.name().map_or_else(|| origin.clone(), str::to_owned);
        let this = self.push_object(ObjectDescription {
            name: name.clone(),
            origin: origin.clone(),
            parent,
            transform,
            world,
            kind: ObjectKind::Group,
            animation: None,
        });
        self.node_objects.entry(node.index()).or_insert(this);
        if let Some(skin) = self.document.as_json().nodes[node.index()].skin {
            self.skinned_nodes.push(format!("{origin} (skin {})", skin.value()));
        }
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                let Some(mesh_index) = self.mesh_for(&mesh, &primitive)? else {
                    continue;
                };
                if let Some((lo, hi)) = self.description.meshes[mesh_index].mesh.bounds() {
                    let reach = corners(lo, hi)
                        .map(|corner| world.transform_point3(corner))
                        .map(|p| {
                            if p.is_finite() {
                                p.abs().max_element()
                            } else {
                                f32::INFINITY
                            }
                        })
                        .into_iter()
                        .fold(0.0, f32::max);
                    if reach > MAX_COORDINATE {
                        return Err(node_error(format!(
                            "places {} at coordinates up to {reach:e} m, beyond the {MAX_COORDINATE:e} m the \
                             renderer's arithmetic holds (check the node's scale and translation)",
                            primitive_label(&mesh, &primitive)
                        )));
                    }
                }
                let material = self.material_for(&primitive.material())?;
                self.push_object(ObjectDescription {
                    name: format!("{name} / primitive {}", primitive.index()),
                    origin: format!("{origin} / {}", self.description.meshes[mesh_index].origin),
                    parent: Some(this),
                    transform: Transform::IDENTITY,
                    world,
                    kind: ObjectKind::Mesh {
                        mesh: mesh_index,
                        material,
                    },
                    animation: None,
                });
            }
        }
        if let Some(camera) = node.camera() {
            match self.has_perspective(&camera).then(|| camera.projection()) {
                Some(gltf::camera::Projection::Perspective(p))
                    if p.yfov().is_finite() && p.yfov() > 0.0 && p.yfov() < 3.1 =>
                {
                    let reach = match world.translation.is_finite() {
                        true => world.translation.abs().max_element(),
                        false => f32::INFINITY,
                    };
                    if reach > MAX_COORDINATE {
                        return Err(node_error(format!(
                            "places its camera at {:e} m, beyond the {MAX_COORDINATE:e} m the renderer's \
                             arithmetic holds",
                            reach
                        )));
                    }
                    self.push_object(ObjectDescription {
                        name: camera.name().map_or_else(|| format!("{name} camera"), str::to_owned),
                        origin: format!("{origin} / {}", label("camera", camera.index(), camera.name())),
                        parent: Some(this),
                        transform: Transform::IDENTITY,
                        world,
                        kind: ObjectKind::Camera(Camera { vertical_fov: p.yfov() }),
                        animation: None,
                    });
                }
                _ => self.skipped_cameras += 1,
            }
        }
        if let Some(light) = node.light() {
            let usable = matches!(light.kind(), gltf::khr_lights_punctual::Kind::Directional)
                && light.intensity().is_finite()
                && light.intensity() >= 0.0
                && light.color().iter().all(|c| c.is_finite() && *c >= 0.0);
            if usable {
                self.push_object(ObjectDescription {
                    name: light.name().map_or_else(|| format!("{name} light"), str::to_owned),
                    origin: format!("{origin} / {}", label("light", light.index(), light.name())),
                    parent: Some(this),
                    transform: Transform::IDENTITY,
                    world,
                    kind: ObjectKind::Light(DirectionalLight {
                        irradiance: light.intensity(),
                        color: Vec3::from(light.color()),
                    }),
                    animation: None,
                });
            } else {
                self.skipped_lights += 1;
            }
        }
        on_path[node.index()] = true;
        for child in node.children() {
            self.visit_node(&child, Some(this), world, depth + 1, on_path)?;
        }
        on_path[node.index()] = false;
        Ok(())
    }

    /// The description index of a primitive's mesh, reading it the first time; `None`
    /// for primitives that are not triangles (counted as a warning).
    fn mesh_for(&mut self, mesh: &gltf::Mesh, primitive: &gltf::Primitive) -> Result<Option<usize>, ImportError> {
        let key = (mesh.index(), primitive.index());
        if let Some(&index) = self.mesh_lookup.get(&key) {
            return Ok(Some(index));
        }
        if !matches!(
            primitive.mode(),
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.skipped_modes += 1;
            return Ok(None);
        }
        let targets = self.document.as_json().meshes[mesh.index()].primitives[primitive.index()]
            .targets
            .as_ref()
            .map_or(0, Vec::len);
        if targets > 0 && !self.morphed_meshes.iter().any(|(m, _)| *m == mesh.index()) {
            let mesh_label = label("mesh", mesh.index(), mesh.name());
            self.morphed_meshes
                .push((mesh.index(), format!("{mesh_label} ({targets} targets)")));
        }
        let accessor_error = |accessor: &gltf::Accessor, role: &'static str, message: String| ImportError::Accessor {
            file: self.file.clone(),
            accessor: accessor.index(),
            role,
            mesh: mesh.index(),
            primitive: primitive.index(),
            message,
        };
        let file = self.file.clone();
        let mesh_error = |source| ImportError::Mesh {
            file: file.clone(),
            mesh: mesh.index(),
            primitive: primitive.index(),
            source,
        };
        let Some(position_accessor) = primitive.get(&gltf::Semantic::Positions) else {
            return Err(ImportError::Document {
                file: self.file.clone(),
                message: format!(
                    "mesh {} primitive {} has no POSITION attribute",
                    mesh.index(),
                    primitive.index()
                ),
            });
        };
        let positions = read_attribute_vec3(&position_accessor, &self.buffers)
            .map_err(|m| accessor_error(&position_accessor, "POSITION", m))?;
        let corners = match primitive.indices() {
            Some(accessor) => {
                read_indices(&accessor, &self.buffers).map_err(|m| accessor_error(&accessor, "indices", m))?
            }
            None => (0..positions.len() as u32).collect(),
        };
        let triangles = assemble_triangles(&corners, primitive.mode());
        let normals = match primitive.get(&gltf::Semantic::Normals) {
            Some(accessor) => {
                let normals = read_attribute_vec3(&accessor, &self.buffers)
                    .map_err(|m| accessor_error(&accessor, "NORMAL", m))?;
                (normals.len() == positions.len() && normals.iter().all(|n| n.is_finite() && n.length_squared() > 0.0))
                    .then(|| normals.into_iter().map(Vec3::normalize).collect::<Vec<_>>())
            }
            None => None,
        };
        let origin = primitive_label(mesh, primitive);
        let mut geometry = Mesh {
            name: origin.clone(),
            positions,
            normals: Vec::new(),
            triangles,
        };
        // Validate indices and positions before anything indexes with them.
        geometry.normals = vec![Vec3::Y; geometry.positions.len()];
        match geometry.validate() {
            Ok(()) | Err(crate::geometry::MeshError::Empty) => {}
            Err(e) => return Err(mesh_error(e)),
        }
        self.degenerate_triangles += geometry.remove_degenerate_triangles();
        let corner_uvs = self.corner_uvs(mesh, primitive, &geometry)?;
        let corner_colors = self.corner_colors(mesh, primitive, &geometry)?;
        match normals {
            Some(normals) => geometry.normals = normals,
            None => geometry = flat_shaded(geometry),
        }
        geometry.validate().map_err(mesh_error)?;
        let total = self
            .description
            .meshes
            .iter()
            .map(|m| m.mesh.triangles.len())
            .sum::<usize>()
            + geometry.triangles.len();
        if total > MAX_SCENE_TRIANGLES {
            return Err(ImportError::TooLarge {
                file: self.file.clone(),
                what: "the triangle count".into(),
                count: total,
                limit: MAX_SCENE_TRIANGLES,
            });
        }
        self.description.meshes.push(MeshDescription {
            origin,
            mesh: geometry,
            corner_uvs,
            corner_colors,
        });
        let index = self.description.meshes.len() - 1;
        self.mesh_lookup.insert(key, index);
        Ok(Some(index))
    }

    fn material_for(&mut self, material: &gltf::Material) -> Result<usize, ImportError> {
        if let Some(&index) = self.material_lookup.get(&material.index()) {
            return Ok(index);
        }
        let mut description = map_material(material).map_err(|message| ImportError::Material {
            file: self.file.clone(),
            material: material.index().unwrap_or(usize::MAX),
            message,
        })?;
        let glass = matches!(description.material, Material::Dielectric { .. });
        if let Some(info) = material
            .pbr_metallic_roughness()
            .base_color_texture()
            .filter(|_| !glass)
        {
            let texture = self.texture_for(&info.texture(), &description.origin);
            if let Some(texture) = &texture {
                let (width, height) = texture.size();
                let transformed = if info.texture_transform().is_some() {
                    ", KHR_texture_transform"
                } else {
                    ""
                };
                description.mapping += &format!(
                    ", base colour texture {} ({width}x{height}, TEXCOORD_{}{transformed})",
                    info.texture().index(),
                    texture_coordinate_set(&info)
                );
            }
            description.base_color_texture = texture;
        }
        let ignored = ignored_material_features(material);
        if !ignored.is_empty() {
            self.description.warnings.push(format!(
                "{} uses what the renderer does not read: {}",
                description.origin,
                ignored.join(", ")
            ));
        }
        self.description.materials.push(description);
        let index = self.description.materials.len() - 1;
        self.material_lookup.insert(material.index(), index);
        Ok(index)
    }

    /// The decoded texture `texture`, read the first time it is asked for; `None`, with a
    /// warning naming `material`, when its image cannot be read.
    fn texture_for(&mut self, texture: &gltf::Texture, material: &str) -> Option<Arc<Texture>> {
        if let Some(known) = self.texture_lookup.get(&texture.index()) {
            return known.clone();
        }
        let decoded = match self.read_texture(texture) {
            Ok(decoded) => Some(Arc::new(decoded)),
            Err(message) => {
                let image = texture.source();
                self.description.warnings.push(format!(
                    "texture {} ({}) {message}: {material} uses its base colour factor alone",
                    texture.index(),
                    label("image", image.index(), image.name()),
                ));
                None
            }
        };
        self.texture_lookup.insert(texture.index(), decoded.clone());
        decoded
    }

    /// Whether `camera` is a perspective camera with its parameters present. The `gltf`
    /// crate's validation only asks for one of the two projections, and
    /// `Camera::projection` panics when the declared type's object is missing.
    fn has_perspective(&self, camera: &gltf::Camera) -> bool {
        self.document.as_json().cameras.get(camera.index()).is_some_and(|json| {
            json.perspective.is_some()
                && json.type_ == gltf::json::validation::Checked::Valid(gltf::json::camera::Type::Perspective)
        })
    }

    /// The encoded bytes of `texture`'s image. Read from the JSON because the `gltf`
    /// crate's `Image::source` panics on an image with no `uri` and no `bufferView`, and
    /// on a `bufferView` without a `mimeType` (the decoder tells formats apart by their
    /// signature, so the MIME type is not needed).
    fn image_bytes(&self, texture: &gltf::Texture) -> Result<std::borrow::Cow<'_, [u8]>, String> {
        let json = self.document.as_json();
        let image = json
            .images
            .get(texture.source().index())
            .ok_or("refers to a missing image")?;
        if let Some(view_index) = image.buffer_view {
            let view = self
                .document
                .views()
                .nth(view_index.value())
                .ok_or("refers to a missing buffer view")?;
            let bytes = view_bytes(&view, &self.buffers).map_err(|e| format!("image data: {e}"))?;
            Ok(std::borrow::Cow::Borrowed(bytes))
        } else if let Some(uri) = &image.uri {
            let bytes = read_uri(uri, self.base_dir.as_deref()).map_err(|e| format!("image URI {e}"))?;
            Ok(std::borrow::Cow::Owned(bytes))
        } else {
            Err("has neither a uri nor a bufferView".into())
        }
    }

    fn read_texture(&self, texture: &gltf::Texture) -> Result<Texture, String> {
        let bytes = self.image_bytes(texture)?;
        let image = decode_image(&bytes)?;
        let sampler = texture.sampler();
        let wrap = [sampler.wrap_s(), sampler.wrap_t()].map(|mode| match mode {
            WrappingMode::ClampToEdge => Wrap::ClampToEdge,
            WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
            WrappingMode::Repeat => Wrap::Repeat,
        });
        let filter = match sampler.mag_filter() {
            Some(MagFilter::Nearest) => Filter::Nearest,
            _ => Filter::Linear,
        };
        let texture =
            Texture::new(image.width, image.height, image.texels, wrap, filter).map_err(|e| format!("is {e}"))?;
        // Minification without mipmaps: the full-size image at every distance.
        Ok(match sampler.min_filter() {
            Some(MinFilter::Nearest | MinFilter::Linear) => texture.without_mipmaps(),
            _ => texture,
        })
    }

    /// Per triangle of `geometry` (the primitive's triangles, before any flat shading
    /// gives them their own vertices), the texture coordinates of its corners in the set
    /// its material's base-colour texture reads, through the texture's
    /// `KHR_texture_transform` if it has one; `None` without such a texture, or with a
    /// warning when the primitive lacks that set.
    fn corner_uvs(
        &mut self,
        mesh: &gltf::Mesh,
        primitive: &gltf::Primitive,
        geometry: &Mesh,
    ) -> Result<Option<Arc<[[Vec2; 3]]>>, ImportError> {
        let Some(info) = primitive.material().pbr_metallic_roughness().base_color_texture() else {
            return Ok(None);
        };
        let set = texture_coordinate_set(&info);
        let primitive_label = primitive_label(mesh, primitive);
        let Some(accessor) = primitive.get(&gltf::Semantic::TexCoords(set)) else {
            self.description.warnings.push(format!(
                "{primitive_label} has no TEXCOORD_{set}, which its material's base colour texture reads: drawn with the base colour factor alone"
            ));
            return Ok(None);
        };
        let uvs = read_texcoords(&accessor, &self.buffers)
            .map_err(|message| self.attribute_error(&accessor, "TEXCOORD", (mesh, primitive), message))?;
        let uvs = match info.texture_transform().map(|t| uv_transform(&t)) {
            Some(transform) => uvs.into_iter().map(|uv| transform.transform_point2(uv)).collect(),
            None => uvs,
        };
        let attribute = format!("{primitive_label} TEXCOORD_{set}");
        Ok(self.per_corner(&uvs, geometry, &attribute, "drawn with the base colour factor alone"))
    }

    /// Per triangle of `geometry` (before any flat shading), the linear `COLOR_0` of
    /// its corners; `None` without vertex colours, or with a warning when their count
    /// is not the vertex count.
    fn corner_colors(
        &mut self,
        mesh: &gltf::Mesh,
        primitive: &gltf::Primitive,
        geometry: &Mesh,
    ) -> Result<Option<Arc<[[Vec3; 3]]>>, ImportError> {
        let Some(accessor) = primitive.get(&gltf::Semantic::Colors(0)) else {
            return Ok(None);
        };
        let colors = read_colors(&accessor, &self.buffers)
            .map_err(|message| self.attribute_error(&accessor, "COLOR_0", (mesh, primitive), message))?;
        let primitive_label = primitive_label(mesh, primitive);
        let attribute = format!("{primitive_label} COLOR_0");
        Ok(self.per_corner(&colors, geometry, &attribute, "drawn without vertex colours"))
    }

    /// The error of a vertex attribute's accessor that cannot be read.
    fn attribute_error(
        &self,
        accessor: &gltf::Accessor,
        role: &'static str,
        (mesh, primitive): (&gltf::Mesh, &gltf::Primitive),
        message: String,
    ) -> ImportError {
        ImportError::Accessor {
            file: self.file.clone(),
            accessor: accessor.index(),
            role,
            mesh: mesh.index(),
            primitive: primitive.index(),
            message,
        }
    }

    /// Per triangle of `geometry`, the values of vertex attribute `attribute` at its
    /// three corners; `None`, with a warning that says what is done `instead`, when
    /// there is not one value per vertex.
    fn per_corner<T: Copy>(
        &mut self,
        values: &[T],
        geometry: &Mesh,
        attribute: &str,
        instead: &str,
    ) -> Option<Arc<[[T; 3]]>> {
        if values.len() != geometry.positions.len() {
            self.description.warnings.push(format!(
                "{attribute} has {} values for {} vertices: {instead}",
                values.len(),
                geometry.positions.len()
            ));
            return None;
        }
        let corners: Vec<[T; 3]> = geometry
            .triangles
            .iter()
            .map(|triangle| triangle.map(|vertex| values[vertex as usize]))
            .collect();
        Some(Arc::from(corners))
    }

    fn finish(mut self) -> Result<SceneDescription, ImportError> {
        let warnings = &mut self.description.warnings;
        if self.skipped_modes > 0 {
            warnings.push(format!(
                "{} primitive(s) skipped: points and lines are not rendered, only triangles",
                self.skipped_modes
            ));
        }
        if self.degenerate_triangles > 0 {
            warnings.push(format!(
                "{} degenerate (zero-area) triangle(s) removed",
                self.degenerate_triangles
            ));
        }
        if self.skipped_lights > 0 {
            warnings.push(format!(
                "{} light(s) skipped: only directional lights with finite, non-negative intensity are supported",
                self.skipped_lights
            ));
        }
        if self.skipped_cameras > 0 {
            warnings.push(format!(
                "{} camera(s) skipped: only perspective cameras with a valid yfov are supported",
                self.skipped_cameras
            ));
        }
        if !self.skinned_nodes.is_empty() {
            warnings.push(format!(
                "skins are not applied: {} drawn unskinned, as the mesh's positions and the node place it",
                self.skinned_nodes.join(", ")
            ));
        }
        if !self.morphed_meshes.is_empty() {
            warnings.push(format!(
                "morph targets are not applied: {} drawn with the base geometry",
                self.morphed_meshes
                    .iter()
                    .map(|(_, m)| m.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        let Some((min, max)) = world_bounds(&self.description) else {
            return Err(ImportError::NoGeometry { file: self.file });
        };
        let has_camera = self
            .description
            .objects
            .iter()
            .any(|o| matches!(o.kind, ObjectKind::Camera(_)));
        let has_light = self
            .description
            .objects
            .iter()
            .any(|o| matches!(o.kind, ObjectKind::Light(_)));
        if !has_camera {
            let camera = Camera::default();
            let center = (min + max) * 0.5;
            let radius = ((max - min).length() * 0.5).max(1e-3);
            let distance = radius / (camera.vertical_fov * 0.5).tan() * 1.1;
            let eye = center + Vec3::new(0.0, 0.45, 1.0).normalize() * distance;
            let transform = Transform::looking_at(eye, center, Vec3::Y);
            self.description.warnings.push(format!(
                "the scene has no camera: placed a default one at {eye:.2} looking at {center:.2}"
            ));
            self.description.objects.push(ObjectDescription {
                name: DEFAULT_CAMERA.into(),
                origin: DEFAULT_CAMERA.into(),
                parent: None,
                world: transform.to_affine(),
                transform,
                kind: ObjectKind::Camera(camera),
                animation: None,
            });
        }
        if !has_light {
            let to_light = Vec3::new(0.35, 1.0, 0.25).normalize();
            let transform = Transform::looking_at(to_light, Vec3::ZERO, Vec3::Y);
            let light = DirectionalLight {
                irradiance: 3.0,
                color: Vec3::ONE,
            };
            self.description.warnings.push(format!(
                "the scene has no directional light: added one of {} W/m^2 toward {to_light:.2}",
                light.irradiance
            ));
            self.description.objects.push(ObjectDescription {
                name: "default light".into(),
                origin: "default light".into(),
                parent: None,
                world: transform.to_affine(),
                transform,
                kind: ObjectKind::Light(light),
                animation: None,
            });
        }
        Ok(self.description)
    }
}

fn node_transform(node: &gltf::Node) -> Result<Transform, String> {
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => {
            let matrix = Mat4::from_cols_array_2d(&matrix);
            if !matrix.is_finite() {
                return Err("has a non-finite matrix".into());
            }
            if matrix.determinant().abs() < 1e-12 {
                return Err("has a singular matrix (zero scale)".into());
            }
            Ok(Transform::from_matrix(matrix))
        }
        gltf::scene::Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => {
            let transform = Transform {
                translation: Vec3::from(translation),
                rotation: Quat::from_array(rotation),
                scale: Vec3::from(scale),
            };
            if !transform.is_finite() {
                return Err("has a non-finite translation, rotation or scale".into());
            }
            if transform.rotation.length_squared() < 1e-12 || transform.scale.abs().min_element() < 1e-12 {
                return Err("has a zero rotation quaternion or a zero scale".into());
            }
            Ok(Transform {
                rotation: transform.rotation.normalize(),
                ..transform
            })
        }
    }
}

/// Triangles from the corner list of a triangle list, strip or fan.
fn assemble_triangles(corners: &[u32], mode: Mode) -> Vec<[u32; 3]> {
    match mode {
        Mode::TriangleStrip => (0..corners.len().saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [corners[i], corners[i + 1], corners[i + 2]]
                } else {
                    [corners[i + 1], corners[i], corners[i + 2]]
                }
            })
            .collect(),
        Mode::TriangleFan => (1..corners.len().saturating_sub(1))
            .map(|i| [corners[0], corners[i], corners[i + 1]])
            .collect(),
        _ => corners.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    }
}

/// Gives every triangle its own three vertices with the face normal, as glTF asks of
/// meshes without normals.
fn flat_shaded(mesh: Mesh) -> Mesh {
    let mut flat = Mesh {
        name: mesh.name,
        ..Mesh::default()
    };
    for &[a, b, c] in &mesh.triangles {
        let [pa, pb, pc] = [a, b, c].map(|i| mesh.positions[i as usize]);
        let normal = (pb - pa).cross(pc - pa).normalize_or(Vec3::Y);
        let base = flat.positions.len() as u32;
        flat.positions.extend([pa, pb, pc]);
        flat.normals.extend([normal; 3]);
        flat.triangles.push([base, base + 1, base + 2]);
    }
    flat
}

/// The texture coordinate set a texture reads: its `KHR_texture_transform`'s
/// `texCoord` where given, else its own.
fn texture_coordinate_set(info: &gltf::texture::Info) -> u32 {
    info.texture_transform()
        .and_then(|transform| transform.tex_coord())
        .unwrap_or(info.tex_coord())
}

/// `KHR_texture_transform`'s matrix, translation * rotation * scale, where the rotation
/// turns coordinates counter-clockwise by `rotation` radians (the image clockwise).
fn uv_transform(transform: &gltf::texture::TextureTransform) -> Affine2 {
    let (sin, cos) = transform.rotation().sin_cos();
    let rotation = Mat2::from_cols(Vec2::new(cos, -sin), Vec2::new(sin, cos));
    Affine2::from_translation(Vec2::from(transform.offset()))
        * Affine2::from_mat2(rotation)
        * Affine2::from_scale(Vec2::from(transform.scale()))
}

/// The parts of `material` that change its look in other renderers but are not read
/// here, each named with what is drawn instead.
fn ignored_material_features(material: &gltf::Material) -> Vec<String> {
    let mut ignored = glass_simplifications(material);
    match material.alpha_mode() {
        gltf::material::AlphaMode::Opaque => {}
        mode => ignored.push(format!("alphaMode {mode:?} (drawn opaque)")),
    }
    if material.emissive_texture().is_some() {
        ignored.push("emissiveTexture (the factor alone is drawn)".to_owned());
    }
    if material.normal_texture().is_some() {
        ignored.push("normalTexture (the mesh's normals are used)".to_owned());
    }
    if material.occlusion_texture().is_some() {
        ignored.push("occlusionTexture".to_owned());
    }
    if material.pbr_metallic_roughness().metallic_roughness_texture().is_some() {
        ignored.push("metallicRoughnessTexture (the factors decide)".to_owned());
    }
    ignored
}

/// What a transmissive material asks for that the smooth clear glass it becomes does not
/// do, each named with what is drawn instead.
fn glass_simplifications(material: &gltf::Material) -> Vec<String> {
    let mut simpler = Vec::new();
    let Some(transmission) = material.transmission() else {
        return simpler;
    };
    if transmission.transmission_texture().is_some() {
        simpler.push("transmissionTexture (the factor decides)".to_owned());
    }
    let factor = transmission.transmission_factor();
    if factor <= 0.0 {
        return simpler;
    }
    if factor < 1.0 {
        simpler.push(format!(
            "transmissionFactor {factor:.2} (drawn as glass that transmits fully)"
        ));
    }
    let pbr = material.pbr_metallic_roughness();
    let [r, g, b, _] = pbr.base_color_factor();
    if [r, g, b] != [1.0; 3] {
        simpler.push(format!(
            "baseColorFactor [{r:.2}, {g:.2}, {b:.2}] on glass (glass is clear; KHR_materials_volume absorption colours it)"
        ));
    }
    if pbr.base_color_texture().is_some() {
        simpler.push("baseColorTexture on glass (glass is clear)".to_owned());
    }
    if pbr.roughness_factor() > 0.0 {
        simpler.push(format!(
            "roughnessFactor {:.2} on glass (drawn as smooth glass)",
            pbr.roughness_factor()
        ));
    }
    if pbr.metallic_factor() > 0.0 {
        simpler.push(format!(
            "metallicFactor {:.2} on glass (drawn as glass, not a metal blend)",
            pbr.metallic_factor()
        ));
    }
    simpler
}

fn map_material(material: &gltf::Material) -> Result<MaterialDescription, String> {
    let origin = match material.index() {
        Some(index) => label("material", index, material.name()),
        None => "default material".into(),
    };
    let pbr = material.pbr_metallic_roughness();
    let [r, g, b, _] = pbr.base_color_factor();
    let base_color = Vec3::new(r, g, b);
    if !base_color.is_finite() {
        return Err("baseColorFactor is not finite".into());
    }
    let base_color = base_color.clamp(Vec3::ZERO, Vec3::ONE);
    let emission = Vec3::from(material.emissive_factor()) * material.emissive_strength().unwrap_or(1.0);
    if !emission.is_finite() || emission.min_element() < 0.0 {
        return Err(format!("emission {emission} is not finite and non-negative"));
    }
    let transmission = material.transmission().map_or(0.0, |t| t.transmission_factor());
    let (metallic, roughness) = (pbr.metallic_factor(), pbr.roughness_factor());
    let (material, mapping) = if transmission > 0.0 {
        let ior = material.ior().unwrap_or(1.5);
        if !ior.is_finite() || !(1.0..=4.0).contains(&ior) {
            return Err(format!("ior {ior} is outside [1, 4]"));
        }
        let (attenuation_color, attenuation_distance) = material.volume().map_or((Vec3::ONE, f32::INFINITY), |v| {
            (Vec3::from(v.attenuation_color()), v.attenuation_distance())
        });
        if !attenuation_color.is_finite() || attenuation_distance.is_nan() {
            return Err("KHR_materials_volume attenuation is not finite".into());
        }
        let absorption = absorption_from_attenuation(attenuation_color, attenuation_distance);
        (
            Material::Dielectric { ior, absorption },
            format!("transmission {transmission:.2} -> dielectric, IOR {ior}, absorption {absorption:.3} /m"),
        )
    } else if metallic >= METAL_MIN_METALLIC && roughness <= MIRROR_MAX_ROUGHNESS {
        (
            Material::Metal {
                reflectance: base_color,
            },
            format!("metallic {metallic:.2}, roughness {roughness:.2} -> mirror metal, reflectance {base_color:.2}"),
        )
    } else {
        (
            Material::Diffuse { albedo: base_color },
            format!("metallic {metallic:.2}, roughness {roughness:.2} -> diffuse, albedo {base_color:.2}"),
        )
    };
    let mapping = if emission == Vec3::ZERO {
        mapping
    } else {
        format!("{mapping}, emission {emission:.2} W/m^2/sr")
    };
    Ok(MaterialDescription {
        origin,
        material,
        mapping,
        base_color_texture: None,
        emission,
    })
}

/// The eight corners of the box from `lo` to `hi`.
fn corners(lo: Vec3, hi: Vec3) -> [Vec3; 8] {
    std::array::from_fn(|i| {
        Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// World-space bounds of all mesh objects, or `None` when there are none.
fn world_bounds(description: &SceneDescription) -> Option<(Vec3, Vec3)> {
    let mut bounds: Option<(Vec3, Vec3)> = None;
    for object in &description.objects {
        let ObjectKind::Mesh { mesh, .. } = object.kind else {
            continue;
        };
        let Some((lo, hi)) = description.meshes[mesh].mesh.bounds() else {
            continue;
        };
        for corner in corners(lo, hi) {
            let p = object.world.transform_point3(corner);
            bounds = Some(bounds.map_or((p, p), |(a, b)| (a.min(p), b.max(p))));
        }
    }
    bounds
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_and_fans_assemble_counter_clockwise() {
        assert_eq!(
            assemble_triangles(&[0, 1, 2, 3], Mode::TriangleStrip),
            vec![[0, 1, 2], [2, 1, 3]]
        );
        assert_eq!(
            assemble_triangles(&[0, 1, 2, 3], Mode::TriangleFan),
            vec![[0, 1, 2], [0, 2, 3]]
        );
        assert_eq!(assemble_triangles(&[0, 1], Mode::TriangleStrip), Vec::<[u32; 3]>::new());
    }

    #[test]
    fn truncated_glb_header_is_an_error_not_a_panic() {
        assert!(check_glb_header(b"glTF\x02\0\0\0\x05\0\0\0").is_err());
        assert!(check_glb_header(b"glTF").is_err());
    }
}
