//! The procedural texture of the `tiles` asset: 4 x 4 sandstone flagstones with grout
//! between them, each stone its own shade with a fine grain, as a 256 x 256 PNG that
//! repeats seamlessly. Deterministic: every texel is hashed from its coordinates.

use anyhow::{Context, Result};

/// Texels per side of the image.
pub const TILE_TEXTURE_SIDE: u32 = 256;
/// Stones per side of the image.
const STONES: u32 = 4;
/// Grout width, in texels on each side of a joint.
const GROUT: u32 = 3;

/// A value in [0, 1) hashed from two integers (SplitMix64 finaliser).
fn hashed(a: u32, b: u32, seed: u64) -> f32 {
    let mut z = (u64::from(a) << 32 | u64::from(b)) ^ seed.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

/// The sRGB colour of texel `(x, y)`.
fn texel(x: u32, y: u32) -> [u8; 3] {
    let stone_side = TILE_TEXTURE_SIDE / STONES;
    let (sx, sy) = (x % stone_side, y % stone_side);
    let in_grout = sx < GROUT || sy < GROUT || sx >= stone_side - GROUT || sy >= stone_side - GROUT;
    let grain = hashed(x, y, 1) - 0.5;
    if in_grout {
        let v = (150.0 + 20.0 * grain) as u8;
        return [v, v, (f32::from(v) * 0.97) as u8];
    }
    let (stone_x, stone_y) = (x / stone_side, y / stone_side);
    let shade = 0.8 + 0.35 * hashed(stone_x, stone_y, 2);
    let warmth = hashed(stone_x, stone_y, 3);
    let base = [214.0 + 20.0 * warmth, 180.0 + 10.0 * warmth, 136.0 - 10.0 * warmth];
    base.map(|c| (c * shade + 18.0 * grain).clamp(0.0, 255.0) as u8)
}

/// The texture as PNG bytes.
pub fn tile_texture_png() -> Result<Vec<u8>> {
    let side = TILE_TEXTURE_SIDE;
    let pixels: Vec<u8> = (0..side)
        .flat_map(|y| (0..side).flat_map(move |x| texel(x, y)))
        .collect();
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, side, side);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().context("tile texture PNG header")?;
    writer.write_image_data(&pixels).context("tile texture PNG pixels")?;
    writer.finish().context("tile texture PNG")?;
    Ok(png)
}
