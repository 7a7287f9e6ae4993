//! What scales a surface's base colour beyond its material's factor, as the glTF
//! specification multiplies `baseColorFactor` by them: a base-colour texture
//! (`pbrMetallicRoughness.baseColorTexture`), an sRGB image and its sampler read at a
//! hit's texture coordinates; and vertex colours (`COLOR_0`), linear RGB interpolated
//! across each triangle. Both scale a diffuse surface's albedo or a mirror metal's
//! reflectance.
//!
//! Sampling follows glTF's sampler: `REPEAT`, `CLAMP_TO_EDGE` or `MIRRORED_REPEAT` per
//! axis, and bilinear filtering unless the magnification filter asks for `NEAREST`.
//! A texture seen from far away is read from a mip pyramid (each level a 2x2 box
//! filter of the one above, in linear light), trilinearly at the level the hit's
//! footprint asks for: the footprint is a ray cone's width at the hit (Akenine-Moller
//! et al. 2019, "Texture Level of Detail Strategies for Real-Time Ray Tracing", Ray
//! Tracing Gems ch. 20), and each triangle's texels per metre turn it into texels. A
//! minification filter of `NEAREST` or `LINEAR` (no mipmaps) reads the full-size image
//! at every distance. Alpha is not read.

use std::sync::{Arc, LazyLock};

use bevy_ecs::prelude::*;
use glam::{Vec2, Vec3};

use crate::geometry::Mesh;

/// How texture coordinates outside `[0, 1]` map back into the image, per axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// The image tiles the plane (glTF's default).
    Repeat,
    /// Coordinates are clamped to the edge texels.
    ClampToEdge,
    /// The image tiles the plane, every other tile mirrored.
    MirroredRepeat,
}

impl Wrap {
    /// Texel index `i` of an axis of `n` texels, brought into `0..n`.
    #[inline(always)]
    fn index(self, i: i64, n: i64) -> usize {
        // Most reads fall inside the image: no division.
        if (0..n).contains(&i) {
            return i as usize;
        }
        let wrapped = match self {
            Wrap::Repeat => i.rem_euclid(n),
            Wrap::ClampToEdge => i.clamp(0, n - 1),
            Wrap::MirroredRepeat => {
                let m = i.rem_euclid(2 * n);
                if m < n { m } else { 2 * n - 1 - m }
            }
        };
        wrapped as usize
    }
}

/// How a texture is read between texel centres.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// The nearest texel.
    Nearest,
    /// Bilinear interpolation of the four nearest texels, in linear light.
    Linear,
}

/// Why pixels cannot make a texture.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum TextureError {
    /// A side is zero or the texel count is above [`Texture::MAX_TEXELS`].
    #[error(
        "{width}x{height} texels: each side must be at least 1 and the total at most {}",
        Texture::MAX_TEXELS
    )]
    Size {
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
    },
    /// The texel list does not hold `width * height` texels.
    #[error("{width}x{height} texels need {} of them, got {got}", *width as usize * *height as usize)]
    TexelCount {
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
        /// Texels given.
        got: usize,
    },
}

/// An sRGB image with its sampler and mip pyramid. Texels are rows from the top of
/// the image, whose top-left corner is texture coordinate (0, 0) in glTF.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// The image, then each level half the size of the one before (rounded down, at
    /// least 1), down to 1 x 1; the image alone when mipmaps are off.
    levels: Vec<MipLevel>,
    wrap: [Wrap; 2],
    filter: Filter,
}

/// One level of a texture's mip pyramid.
#[derive(Clone, Debug, PartialEq)]
struct MipLevel {
    width: u32,
    height: u32,
    /// sRGB-encoded RGB, 8 bits per channel, row-major.
    texels: Vec<[u8; 3]>,
}

impl MipLevel {
    /// The linear colour of texel `(i, j)`, brought into the level by `wrap`.
    #[inline(always)]
    fn texel(&self, wrap: [Wrap; 2], i: i64, j: i64) -> Vec3 {
        let (w, h) = (i64::from(self.width), i64::from(self.height));
        let index = wrap[1].index(j, h) * self.width as usize + wrap[0].index(i, w);
        let [r, g, b] = self.texels[index];
        let linear = &*SRGB_TO_LINEAR;
        Vec3::new(linear[r as usize], linear[g as usize], linear[b as usize])
    }

    /// The linear colour at `uv` under `filter`. Non-finite coordinates read an edge
    /// texel.
    #[inline]
    fn sample(&self, wrap: [Wrap; 2], filter: Filter, uv: Vec2) -> Vec3 {
        let x = uv.x * self.width as f32;
        let y = uv.y * self.height as f32;
        match filter {
            // `as` saturates, and takes NaN to 0.
            Filter::Nearest => self.texel(wrap, x.floor() as i64, y.floor() as i64),
            Filter::Linear => {
                // Texel centres sit at half-integers.
                let (x, y) = (x - 0.5, y - 0.5);
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = (x - x0, y - y0);
                let (fx, fy) = if fx.is_finite() && fy.is_finite() {
                    (fx, fy)
                } else {
                    (0.0, 0.0)
                };
                let (i, j) = (x0 as i64, y0 as i64);
                let (i1, j1) = (i.saturating_add(1), j.saturating_add(1));
                let top = self.texel(wrap, i, j).lerp(self.texel(wrap, i1, j), fx);
                let bottom = self.texel(wrap, i, j1).lerp(self.texel(wrap, i1, j1), fx);
                top.lerp(bottom, fy)
            }
        }
    }

    /// The next level: half the size (rounded down, at least 1), each texel the mean
    /// in linear light of the 2 x 2 texels above it (clamped at an odd edge).
    fn halved(&self) -> Self {
        let (width, height) = ((self.width / 2).max(1), (self.height / 2).max(1));
        let clamp = [Wrap::ClampToEdge; 2];
        let mut texels = Vec::with_capacity(width as usize * height as usize);
        for j in 0..i64::from(height) {
            for i in 0..i64::from(width) {
                let sum = self.texel(clamp, 2 * i, 2 * j)
                    + self.texel(clamp, 2 * i + 1, 2 * j)
                    + self.texel(clamp, 2 * i, 2 * j + 1)
                    + self.texel(clamp, 2 * i + 1, 2 * j + 1);
                texels.push((sum * 0.25).to_array().map(srgb_code));
            }
        }
        Self { width, height, texels }
    }
}

/// The 8-bit sRGB code of a linear value in `[0, 1]`, rounded.
fn srgb_code(linear: f32) -> u8 {
    let v = linear.clamp(0.0, 1.0);
    let encoded = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (encoded * 255.0 + 0.5) as u8
}

/// Linear value of each 8-bit sRGB code (IEC 61966-2-1).
static SRGB_TO_LINEAR: LazyLock<[f32; 256]> = LazyLock::new(|| {
    std::array::from_fn(|code| {
        let v = code as f32 / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    })
});

impl Texture {
    /// Most texels a texture may hold (an 8192 x 8192 image).
    pub const MAX_TEXELS: usize = 1 << 26;

    /// A texture of `width x height` sRGB texels, rows from the top, read with
    /// `wrap` (s, then t) and `filter`, with its mip pyramid.
    pub fn new(
        width: u32,
        height: u32,
        texels: Vec<[u8; 3]>,
        wrap: [Wrap; 2],
        filter: Filter,
    ) -> Result<Self, TextureError> {
        let count = width as usize * height as usize;
        if width == 0 || height == 0 || count > Self::MAX_TEXELS {
            return Err(TextureError::Size { width, height });
        }
        if texels.len() != count {
            return Err(TextureError::TexelCount {
                width,
                height,
                got: texels.len(),
            });
        }
        let mut levels = vec![MipLevel { width, height, texels }];
        while let Some(last) = levels.last()
            && (last.width > 1 || last.height > 1)
        {
            let next = last.halved();
            levels.push(next);
        }
        Ok(Self { levels, wrap, filter })
    }

    /// The same texture without its mip pyramid: the full-size image is read at every
    /// distance (glTF's minification filters `NEAREST` and `LINEAR`).
    pub fn without_mipmaps(mut self) -> Self {
        self.levels.truncate(1);
        self
    }

    /// Width and height in texels.
    pub fn size(&self) -> (u32, u32) {
        (self.levels[0].width, self.levels[0].height)
    }

    /// Levels in the mip pyramid, the full-size image included.
    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// The linear RGB colour at texture coordinate `uv` of the full-size image.
    /// Non-finite coordinates read an edge texel.
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        self.levels[0].sample(self.wrap, self.filter, uv)
    }

    /// The linear RGB colour at `uv` for a footprint `level_of_detail` mip levels
    /// down (log2 of the footprint's width in full-size texels): the full-size image
    /// with the texture's filter at or below 0, otherwise bilinear in the two nearest
    /// levels and blended between them (trilinear). A NaN level reads the full-size
    /// image.
    pub fn sample_level(&self, uv: Vec2, level_of_detail: f32) -> Vec3 {
        // NaN is not greater than 0 either.
        let minified = level_of_detail > 0.0;
        if !minified || self.levels.len() == 1 {
            return self.sample(uv);
        }
        let deepest = (self.levels.len() - 1) as f32;
        let level = level_of_detail.min(deepest);
        let upper = level.floor();
        let blend = level - upper;
        let at = |index: f32| self.levels[index as usize].sample(self.wrap, Filter::Linear, uv);
        if blend == 0.0 {
            at(upper)
        } else {
            at(upper).lerp(at(upper + 1.0), blend)
        }
    }
}

/// A surface's base-colour texture, the texture coordinates of its mesh's triangle
/// corners and each triangle's full-size texels per metre, in the mesh's triangle
/// order.
#[derive(Component, Clone, Debug)]
pub struct BaseColorTexture {
    texture: Arc<Texture>,
    corner_uvs: Arc<[[Vec2; 3]]>,
    /// Per triangle, `sqrt(texel area / area)` in the mesh's frame: a footprint of
    /// width `w` m covers `w` times this many texels across (0 for a degenerate
    /// triangle or texture mapping, which reads the full-size image).
    texels_per_metre: Arc<[f32]>,
}

impl BaseColorTexture {
    /// `texture` mapped onto `mesh` by `corner_uvs` (per triangle, the texture
    /// coordinates of its three corners, in the mesh's triangle order).
    pub fn new(texture: Arc<Texture>, corner_uvs: Arc<[[Vec2; 3]]>, mesh: &Mesh) -> Self {
        let (width, height) = texture.size();
        let texels = width as f32 * height as f32;
        let texels_per_metre = corner_uvs
            .iter()
            .zip(&mesh.triangles)
            .map(|(&[a, b, c], triangle)| {
                let [p, q, r] = triangle.map(|i| mesh.positions.get(i as usize).copied().unwrap_or_default());
                let area = (q - p).cross(r - p).length();
                let uv_area = (b - a).perp_dot(c - a).abs();
                let density = (texels * uv_area / area).sqrt();
                if density.is_finite() { density } else { 0.0 }
            })
            .collect();
        Self {
            texture,
            corner_uvs,
            texels_per_metre,
        }
    }

    /// The image and its sampler.
    pub fn texture(&self) -> &Arc<Texture> {
        &self.texture
    }

    /// The linear colour at a point of triangle `triangle` with weights `barycentric`
    /// of its second and third corners, for a footprint `footprint` m wide in the
    /// mesh's frame (0: the full-size image); white for a triangle the list does not
    /// have.
    pub fn sample(&self, triangle: u32, barycentric: Vec2, footprint: f32) -> Vec3 {
        let Some(&[a, b, c]) = self.corner_uvs.get(triangle as usize) else {
            return Vec3::ONE;
        };
        let Vec2 { x: u, y: v } = barycentric;
        let uv = a * (1.0 - u - v) + b * u + c * v;
        let density = self.texels_per_metre.get(triangle as usize).copied().unwrap_or(0.0);
        self.texture.sample_level(uv, (footprint * density).log2())
    }
}

/// Linear RGB colours of a mesh's triangle corners, in the mesh's triangle order.
#[derive(Component, Clone, Debug)]
pub struct VertexColors {
    /// Per triangle, the colours of its three corners.
    pub corner_colors: Arc<[[Vec3; 3]]>,
}

impl VertexColors {
    /// The colour at a point of triangle `triangle` with weights `barycentric` of its
    /// second and third corners; white for a triangle the list does not have.
    pub fn at(&self, triangle: u32, barycentric: Vec2) -> Vec3 {
        let Some(&[a, b, c]) = self.corner_colors.get(triangle as usize) else {
            return Vec3::ONE;
        };
        let Vec2 { x: u, y: v } = barycentric;
        a * (1.0 - u - v) + b * u + c * v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2 x 2: black, white / red, sRGB 188 (linear 0.5029).
    fn checker(wrap: Wrap, filter: Filter) -> Texture {
        let texels = vec![[0, 0, 0], [255, 255, 255], [255, 0, 0], [188, 188, 188]];
        Texture::new(2, 2, texels, [wrap; 2], filter).expect("texture")
    }

    #[test]
    fn texel_centres_read_their_linear_value() {
        let t = checker(Wrap::Repeat, Filter::Linear);
        assert_eq!(t.sample(Vec2::new(0.25, 0.25)), Vec3::ZERO);
        assert_eq!(t.sample(Vec2::new(0.75, 0.25)), Vec3::ONE);
        assert_eq!(t.sample(Vec2::new(0.25, 0.75)), Vec3::X);
        let grey = t.sample(Vec2::new(0.75, 0.75));
        assert!((grey - Vec3::splat(0.5029)).abs().max_element() < 1e-4, "{grey}");
    }

    #[test]
    fn bilinear_blends_in_linear_light_and_nearest_does_not() {
        let linear = checker(Wrap::ClampToEdge, Filter::Linear);
        // Halfway between the black and the white texel of the top row.
        assert!(
            (linear.sample(Vec2::new(0.5, 0.25)) - Vec3::splat(0.5))
                .abs()
                .max_element()
                < 1e-6
        );
        let nearest = checker(Wrap::ClampToEdge, Filter::Nearest);
        assert_eq!(nearest.sample(Vec2::new(0.49, 0.25)), Vec3::ZERO);
        assert_eq!(nearest.sample(Vec2::new(0.51, 0.25)), Vec3::ONE);
    }

    #[test]
    fn wrap_modes_map_outside_coordinates() {
        let at = |wrap, u: f32| checker(wrap, Filter::Nearest).sample(Vec2::new(u, 0.25));
        // Texel columns: 0 black, 1 white.
        assert_eq!(at(Wrap::Repeat, 1.25), Vec3::ZERO);
        assert_eq!(at(Wrap::Repeat, -0.25), Vec3::ONE);
        assert_eq!(at(Wrap::ClampToEdge, 7.0), Vec3::ONE);
        assert_eq!(at(Wrap::ClampToEdge, -7.0), Vec3::ZERO);
        assert_eq!(at(Wrap::MirroredRepeat, 1.25), Vec3::ONE);
        assert_eq!(at(Wrap::MirroredRepeat, 1.75), Vec3::ZERO);
        assert_eq!(at(Wrap::MirroredRepeat, -0.25), Vec3::ZERO);
    }

    #[test]
    fn non_finite_coordinates_read_a_texel() {
        for filter in [Filter::Nearest, Filter::Linear] {
            let t = checker(Wrap::Repeat, filter);
            for uv in [Vec2::NAN, Vec2::INFINITY, Vec2::NEG_INFINITY, Vec2::splat(1e30)] {
                assert!(t.sample(uv).is_finite(), "{filter:?} {uv}");
            }
        }
    }

    #[test]
    fn bad_sizes_are_refused() {
        assert!(matches!(
            Texture::new(0, 4, vec![], [Wrap::Repeat; 2], Filter::Linear),
            Err(TextureError::Size { .. })
        ));
        assert!(matches!(
            Texture::new(2, 2, vec![[0; 3]; 3], [Wrap::Repeat; 2], Filter::Linear),
            Err(TextureError::TexelCount { got: 3, .. })
        ));
    }

    /// One right triangle with legs of 2 m along x and z.
    fn triangle_mesh() -> Mesh {
        Mesh {
            name: "triangle".into(),
            positions: vec![Vec3::ZERO, Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 2.0)],
            normals: vec![Vec3::Y; 3],
            triangles: vec![[0, 2, 1]],
        }
    }

    #[test]
    fn corners_interpolate_to_the_hit() {
        let texture = BaseColorTexture::new(
            Arc::new(checker(Wrap::Repeat, Filter::Nearest)),
            Arc::from(vec![[Vec2::new(0.1, 0.1), Vec2::new(0.9, 0.1), Vec2::new(0.1, 0.9)]]),
            &triangle_mesh(),
        );
        assert_eq!(texture.sample(0, Vec2::ZERO, 0.0), Vec3::ZERO);
        assert_eq!(texture.sample(0, Vec2::X, 0.0), Vec3::ONE);
        assert_eq!(texture.sample(0, Vec2::Y, 0.0), Vec3::X);
        assert_eq!(
            texture.sample(1, Vec2::ZERO, 0.0),
            Vec3::ONE,
            "a triangle past the list"
        );
    }

    /// A 4 x 4 texture whose texels alternate black and white.
    fn fine_checker() -> Texture {
        let texels = (0..16u32)
            .map(|i| {
                if (i % 4 + i / 4).is_multiple_of(2) {
                    [0; 3]
                } else {
                    [255; 3]
                }
            })
            .collect();
        Texture::new(4, 4, texels, [Wrap::Repeat; 2], Filter::Linear).expect("texture")
    }

    #[test]
    fn the_pyramid_halves_down_to_one_texel_averaging_in_linear_light() {
        let t = fine_checker();
        assert_eq!(t.level_count(), 3, "4x4, 2x2, 1x1");
        // Every texel below the image is the linear mean 0.5: sRGB code 188, linear 0.5029.
        for level in [1.0, 1.5, 2.0, 7.0] {
            for uv in [Vec2::new(0.1, 0.3), Vec2::new(0.6, 0.9)] {
                let got = t.sample_level(uv, level);
                assert!(
                    (got - Vec3::splat(0.5029)).abs().max_element() < 1e-3,
                    "level {level} at {uv}: {got}"
                );
            }
        }
        // At or below level 0, and for NaN, the full-size image as `sample` reads it.
        for level in [0.0, -3.0, f32::NEG_INFINITY, f32::NAN] {
            assert_eq!(t.sample_level(Vec2::new(0.125, 0.125), level), Vec3::ZERO);
        }
        // Halfway between the image (black at this texel centre) and level 1 (0.5029).
        let half = t.sample_level(Vec2::new(0.125, 0.125), 0.5);
        assert!((half - Vec3::splat(0.2515)).abs().max_element() < 1e-3, "{half}");
        assert_eq!(
            t.clone().without_mipmaps().sample_level(Vec2::new(0.125, 0.125), 2.0),
            Vec3::ZERO
        );
        // Odd sizes round down and keep at least one texel per side.
        let odd = Texture::new(5, 1, vec![[255; 3]; 5], [Wrap::Repeat; 2], Filter::Linear).expect("texture");
        assert_eq!(odd.level_count(), 3, "5x1, 2x1, 1x1");
        assert_eq!(odd.sample_level(Vec2::splat(0.5), 2.0), Vec3::ONE);
    }

    #[test]
    fn the_footprint_picks_the_level_from_the_triangles_texels_per_metre() {
        // The triangle maps 2 m onto the whole 4-texel width: 2 texels per metre.
        let texture = BaseColorTexture::new(
            Arc::new(fine_checker()),
            Arc::from(vec![[Vec2::ZERO, Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0)]]),
            &triangle_mesh(),
        );
        let at = Vec2::splat(0.125); // uv (0.125, 0.125): a black texel centre
        assert_eq!(texture.sample(0, at, 0.5), Vec3::ZERO, "a footprint of one texel");
        let level_one = texture.sample(0, at, 1.0);
        assert!(
            (level_one - Vec3::splat(0.5029)).abs().max_element() < 1e-3,
            "{level_one}"
        );
        // A degenerate triangle reads the full-size image at any footprint.
        let mut flat = triangle_mesh();
        flat.positions[2] = Vec3::new(1.0, 0.0, 0.0);
        let degenerate = BaseColorTexture::new(
            Arc::new(fine_checker()),
            Arc::from(vec![[Vec2::ZERO, Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0)]]),
            &flat,
        );
        assert_eq!(degenerate.sample(0, at, 100.0), Vec3::ZERO);
    }

    #[test]
    fn vertex_colours_interpolate_across_the_triangle() {
        let colors = VertexColors {
            corner_colors: Arc::from(vec![[Vec3::X, Vec3::Y, Vec3::Z]]),
        };
        assert_eq!(colors.at(0, Vec2::ZERO), Vec3::X);
        assert_eq!(colors.at(0, Vec2::new(0.5, 0.25)), Vec3::new(0.25, 0.5, 0.25));
        assert_eq!(colors.at(3, Vec2::ZERO), Vec3::ONE, "a triangle past the list");
    }
}
