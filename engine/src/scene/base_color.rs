//! What scales a surface's base colour beyond its material's factor, as the glTF
//! specification multiplies `baseColorFactor` by them: a base-colour texture
//! (`pbrMetallicRoughness.baseColorTexture`), an sRGB image and its sampler read at a
//! hit's texture coordinates; and vertex colours (`COLOR_0`), linear RGB interpolated
//! across each triangle. Both scale a diffuse surface's albedo or a mirror metal's
//! reflectance.
//!
//! Sampling follows glTF's sampler: `REPEAT`, `CLAMP_TO_EDGE` or `MIRRORED_REPEAT` per
//! axis, and bilinear filtering unless the magnification filter asks for `NEAREST`.
//! There are no mipmaps, so a texture seen from far away aliases. Alpha is not read.

use std::sync::{Arc, LazyLock};

use bevy_ecs::prelude::*;
use glam::{Vec2, Vec3};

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
    fn index(self, i: i64, n: i64) -> usize {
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

/// An sRGB image with its sampler. Texels are rows from the top of the image, whose
/// top-left corner is texture coordinate (0, 0) in glTF.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: u32,
    height: u32,
    /// sRGB-encoded RGB, 8 bits per channel, row-major.
    texels: Vec<[u8; 3]>,
    wrap: [Wrap; 2],
    filter: Filter,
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
    /// `wrap` (s, then t) and `filter`.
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
        Ok(Self {
            width,
            height,
            texels,
            wrap,
            filter,
        })
    }

    /// Width and height in texels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The linear RGB colour at texture coordinate `uv`. Non-finite coordinates read
    /// an edge texel.
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        let (w, h) = (i64::from(self.width), i64::from(self.height));
        let x = uv.x * self.width as f32;
        let y = uv.y * self.height as f32;
        let texel = |i: i64, j: i64| {
            let index = self.wrap[1].index(j, h) * self.width as usize + self.wrap[0].index(i, w);
            Vec3::from_array(self.texels[index].map(|code| SRGB_TO_LINEAR[code as usize]))
        };
        match self.filter {
            // `as` saturates, and takes NaN to 0.
            Filter::Nearest => texel(x.floor() as i64, y.floor() as i64),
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
                let top = texel(i, j).lerp(texel(i1, j), fx);
                let bottom = texel(i, j1).lerp(texel(i1, j1), fx);
                top.lerp(bottom, fy)
            }
        }
    }
}

/// A surface's base-colour texture and the texture coordinates of its mesh's
/// triangle corners, in the mesh's triangle order.
#[derive(Component, Clone, Debug)]
pub struct BaseColorTexture {
    /// The image and its sampler.
    pub texture: Arc<Texture>,
    /// Per triangle, the texture coordinates of its three corners.
    pub corner_uvs: Arc<[[Vec2; 3]]>,
}

impl BaseColorTexture {
    /// The linear colour at a point of triangle `triangle` with weights `barycentric`
    /// of its second and third corners; white for a triangle the list does not have.
    pub fn sample(&self, triangle: u32, barycentric: Vec2) -> Vec3 {
        let Some(&[a, b, c]) = self.corner_uvs.get(triangle as usize) else {
            return Vec3::ONE;
        };
        let Vec2 { x: u, y: v } = barycentric;
        self.texture.sample(a * (1.0 - u - v) + b * u + c * v)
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

    #[test]
    fn corners_interpolate_to_the_hit() {
        let texture = BaseColorTexture {
            texture: Arc::new(checker(Wrap::Repeat, Filter::Nearest)),
            corner_uvs: Arc::from(vec![[Vec2::new(0.1, 0.1), Vec2::new(0.9, 0.1), Vec2::new(0.1, 0.9)]]),
        };
        assert_eq!(texture.sample(0, Vec2::ZERO), Vec3::ZERO);
        assert_eq!(texture.sample(0, Vec2::X), Vec3::ONE);
        assert_eq!(texture.sample(0, Vec2::Y), Vec3::X);
        assert_eq!(texture.sample(1, Vec2::ZERO), Vec3::ONE, "a triangle past the list");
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
