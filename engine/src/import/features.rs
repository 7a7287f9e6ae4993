//! What the importer does with each glTF feature: [`GLTF_FEATURES`], the table that
//! docs/gltf.md shows row for row (a test compares the two), and [`READ_EXTENSIONS`],
//! the extensions it reads (any other in `extensionsUsed` is named in a warning).

/// How the importer handles a feature.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Support {
    /// Read and drawn as the specification says.
    Read,
    /// Read, but drawn in a simpler way, with a warning saying how.
    Approximated,
    /// Not read; a warning names it and says what is drawn instead.
    NotRead,
    /// The element is left out, with a warning counting or naming it.
    Skipped,
    /// The file is refused with an error naming the element.
    Refused,
    /// Not read because it cannot change a ray-traced image here; no warning.
    NotNeeded,
}

impl Support {
    /// The words docs/gltf.md uses.
    pub fn label(self) -> &'static str {
        match self {
            Self::Read => "read",
            Self::Approximated => "approximated, with a warning",
            Self::NotRead => "not read, with a warning",
            Self::Skipped => "skipped, with a warning",
            Self::Refused => "refused with an error",
            Self::NotNeeded => "not needed",
        }
    }
}

/// One row of the support table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Feature {
    /// The feature, in glTF's words (Markdown).
    pub feature: &'static str,
    /// How it is handled.
    pub support: Support,
    /// What is drawn, or why (Markdown).
    pub note: &'static str,
}

const fn row(feature: &'static str, support: Support, note: &'static str) -> Feature {
    Feature { feature, support, note }
}

/// Every glTF feature the importer meets, and what it does with each.
pub const GLTF_FEATURES: &[Feature] = &[
    row(
        "`.gltf` with `.bin` files or base64 data URIs; `.glb`",
        Support::Read,
        "files a `.gltf` names are read from its folder",
    ),
    row(
        "the default scene (else the first)",
        Support::Read,
        "a file without scenes shows every root node, with a warning",
    ),
    row(
        "nodes: TRS or matrix, hierarchies up to 256 levels",
        Support::Read,
        "a non-finite or singular transform, a cycle or deeper nesting is an error naming the node",
    ),
    row(
        "world-space coordinates beyond 1e12 m",
        Support::Refused,
        "an error naming the node (the ray arithmetic would overflow)",
    ),
    row(
        "triangle lists, strips and fans, indexed or not",
        Support::Read,
        "8-, 16- and 32-bit indices",
    ),
    row(
        "`POSITION`, `NORMAL`",
        Support::Read,
        "flat normals are computed when `NORMAL` is absent or unusable",
    ),
    row(
        "`KHR_mesh_quantization`",
        Support::Read,
        "8- and 16-bit positions, normals and texture coordinates",
    ),
    row("points and lines", Support::Skipped, "a warning counts them"),
    row(
        "degenerate (zero-area) triangles",
        Support::Skipped,
        "removed; a warning counts them",
    ),
    row(
        "`KHR_materials_transmission` with `transmissionFactor` 1",
        Support::Read,
        "glass (a smooth dielectric) that casts a caustic",
    ),
    row(
        "`transmissionFactor` between 0 and 1",
        Support::Approximated,
        "drawn as glass that transmits fully",
    ),
    row("`transmissionTexture`", Support::NotRead, "the factor decides"),
    row(
        "`KHR_materials_ior`",
        Support::Read,
        "the index of glass, 1 to 4 (default 1.5)",
    ),
    row(
        "`KHR_materials_volume` `attenuationColor`, `attenuationDistance`",
        Support::Read,
        "Beer absorption inside glass",
    ),
    row(
        "`KHR_materials_volume` `thicknessFactor`, `thicknessTexture`",
        Support::NotNeeded,
        "the mesh itself is traced, so the thickness hint for rasterizers is not used",
    ),
    row(
        "`baseColorFactor` other than white on glass (a tint)",
        Support::NotRead,
        "glass is clear; `KHR_materials_volume` absorption colours it",
    ),
    row("`baseColorTexture` on glass", Support::NotRead, "glass is clear"),
    row(
        "`roughnessFactor` > 0 on glass (rough glass)",
        Support::Approximated,
        "drawn as smooth glass",
    ),
    row(
        "`metallicFactor` > 0 on glass",
        Support::Approximated,
        "drawn as glass, not as the metal-glass blend",
    ),
    row(
        "`metallicFactor` >= 0.5 with `roughnessFactor` <= 0.3",
        Support::Read,
        "a mirror metal reflecting `baseColorFactor`, which casts a caustic",
    ),
    row(
        "any other material, and a primitive without one",
        Support::Read,
        "Lambertian, albedo `baseColorFactor` (white without a material)",
    ),
    row(
        "`baseColorTexture` (PNG or JPEG, in a buffer view, a data URI or a file)",
        Support::Read,
        "scales a diffuse albedo and a metal's reflectance as the camera sees them; caustics are baked from the factors",
    ),
    row(
        "samplers: wrap modes, magnification filter, mipmaps or not",
        Support::Read,
        "repeat, clamp or mirrored repeat; bilinear or nearest; trilinear between mip levels",
    ),
    row(
        "`KHR_texture_transform`",
        Support::Read,
        "on the base colour texture: offset, rotation, scale, `texCoord`",
    ),
    row(
        "`COLOR_0`",
        Support::Read,
        "scales the colour of diffuse and metal surfaces; alpha is dropped",
    ),
    row(
        "`emissiveFactor`, `KHR_materials_emissive_strength`",
        Support::Read,
        "seen by the camera and in mirrors and glass; lights nothing",
    ),
    row("`alphaMode` `MASK` or `BLEND`", Support::Approximated, "drawn opaque"),
    row(
        "`normalTexture`, `occlusionTexture`, `metallicRoughnessTexture`, `emissiveTexture`",
        Support::NotRead,
        "one warning per material names each; the mesh's normals and the factors are used",
    ),
    row(
        "a texture image that cannot be read, or a primitive without the `TEXCOORD_n` it needs",
        Support::Skipped,
        "the factor alone is drawn",
    ),
    row(
        "`TEXCOORD_n` or `COLOR_0` with the wrong count",
        Support::Skipped,
        "the factor alone, or no vertex colours",
    ),
    row(
        "`doubleSided`",
        Support::NotNeeded,
        "every surface is drawn from both sides; culling only speeds a rasterizer up",
    ),
    row(
        "perspective cameras (`yfov`)",
        Support::Read,
        "`render --camera N` picks one",
    ),
    row(
        "camera `aspectRatio`, `znear`, `zfar`",
        Support::NotNeeded,
        "the image size sets the aspect; rays are not clipped",
    ),
    row(
        "orthographic cameras, or a `yfov` out of range",
        Support::Skipped,
        "the other cameras, or a default one, are used",
    ),
    row(
        "`KHR_lights_punctual` directional lights",
        Support::Read,
        "`intensity` is the irradiance in W/m^2",
    ),
    row(
        "point and spot lights, or a negative or non-finite intensity",
        Support::Skipped,
        "only directional lights light the scene",
    ),
    row(
        "no camera, or no directional light",
        Support::Approximated,
        "a default one is added (the light: 3 W/m^2)",
    ),
    row(
        "the first animation: translation, rotation and scale; step, linear and cubic-spline",
        Support::Read,
        "played looping (`render --time`, `--frames`)",
    ),
    row("further animations", Support::NotRead, "not played"),
    row(
        "morph targets and their weight channels",
        Support::NotRead,
        "drawn with the base geometry",
    ),
    row(
        "skins (`JOINTS_0`, `WEIGHTS_0`)",
        Support::NotRead,
        "drawn unskinned, as the mesh's positions and its node place it",
    ),
    row("`extras`", Support::NotNeeded, "bake settings go in a sidecar file"),
    row("sparse accessors", Support::Refused, "an error names the accessor"),
    row(
        "`KHR_draco_mesh_compression`, `EXT_meshopt_compression`, or any other required extension not read",
        Support::Refused,
        "an error names the extension",
    ),
    row(
        "any other extension in `extensionsUsed` (e.g. `KHR_materials_clearcoat`, `KHR_materials_dispersion`)",
        Support::NotRead,
        "a warning names each; the material is drawn without it",
    ),
];

/// The extensions the importer reads; others in `extensionsUsed` are named in a
/// warning, and others in `extensionsRequired` refuse the file.
pub const READ_EXTENSIONS: &[&str] = &[
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_materials_volume",
    "KHR_materials_emissive_strength",
    "KHR_lights_punctual",
    "KHR_texture_transform",
    "KHR_mesh_quantization",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_read_extension_has_a_row_that_reads_it() {
        for extension in READ_EXTENSIONS {
            assert!(
                GLTF_FEATURES
                    .iter()
                    .any(|f| f.support == Support::Read && f.feature.contains(extension)),
                "{extension} has no row"
            );
        }
    }

    #[test]
    fn cells_are_filled_and_hold_no_pipe() {
        for f in GLTF_FEATURES {
            assert!(!f.feature.contains('|') && !f.note.contains('|'), "{f:?}");
            assert!(!f.feature.is_empty() && !f.note.is_empty(), "{f:?}");
        }
    }
}
