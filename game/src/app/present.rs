//! Putting the traced image on the window: nearest-neighbour upscale, centred with
//! black borders, tone-mapped to sRGB; and saving the window's image.

use std::path::Path;

use anyhow::{Context, Result};
use engine::render::film::to_srgb8;
use engine::scene::Framebuffer;

/// Exposure the demo shows the image with (same convention as `game render`).
const EXPOSURE: f32 = 1.0;

/// Draws `image` into a `width x height` buffer of `0x00RRGGBB` pixels.
pub fn blit(image: &Framebuffer, buffer: &mut [u32], width: u32, height: u32) {
    buffer.fill(0);
    if image.width == 0 || image.height == 0 {
        return;
    }
    let scale = (width as f32 / image.width as f32).min(height as f32 / image.height as f32);
    let (shown_w, shown_h) = (
        (image.width as f32 * scale) as u32,
        (image.height as f32 * scale) as u32,
    );
    let (x0, y0) = ((width - shown_w.min(width)) / 2, (height - shown_h.min(height)) / 2);
    for y in 0..shown_h.min(height) {
        let source_y = ((y as f32 / scale) as u32).min(image.height - 1);
        for x in 0..shown_w.min(width) {
            let source_x = ((x as f32 / scale) as u32).min(image.width - 1);
            let [r, g, b] = to_srgb8(image.pixel(source_x, source_y), EXPOSURE);
            buffer[((y0 + y) * width + x0 + x) as usize] = u32::from(r) << 16 | u32::from(g) << 8 | u32::from(b);
        }
    }
}

/// Saves `0x00RRGGBB` pixels as an RGB PNG.
pub fn save_png(path: &Path, pixels: &[u32], width: u32, height: u32) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let bytes: Vec<u8> = pixels
        .iter()
        .flat_map(|p| [(p >> 16) as u8, (p >> 8) as u8, *p as u8])
        .collect();
    encoder.write_header()?.write_image_data(&bytes)?;
    Ok(())
}
