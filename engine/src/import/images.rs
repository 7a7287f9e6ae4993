//! A texture's image, decoded: PNG or JPEG bytes (told apart by their signature, as
//! glTF's `mimeType` is optional for URIs) to 8-bit sRGB RGB texels, rows from the
//! top. Grey, palette, 16-bit and alpha images are brought to RGB; alpha is dropped.
//! Sizes are checked before the pixels are allocated.

use std::io::Cursor;

use zune_jpeg::JpegDecoder;
use zune_jpeg::zune_core::bytestream::ZCursor;
use zune_jpeg::zune_core::colorspace::ColorSpace;
use zune_jpeg::zune_core::options::DecoderOptions;

use crate::scene::Texture;

/// Largest side accepted, in texels.
const MAX_SIDE: u32 = 8192;

/// Width, height and texels of an image.
pub(super) struct DecodedImage {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[u8; 3]>,
}

/// Decodes PNG or JPEG `bytes`.
pub(super) fn decode_image(bytes: &[u8]) -> Result<DecodedImage, String> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        decode_png(bytes)
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        decode_jpeg(bytes)
    } else {
        Err("is neither PNG nor JPEG (the only image formats read)".into())
    }
}

fn check_size(width: u32, height: u32) -> Result<(), String> {
    let texels = width as usize * height as usize;
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE || texels > Texture::MAX_TEXELS {
        return Err(format!("is {width}x{height}: each side must be 1 to {MAX_SIDE} texels"));
    }
    Ok(())
}

fn decode_png(bytes: &[u8]) -> Result<DecodedImage, String> {
    let mut decoder = png::Decoder::new_with_limits(
        Cursor::new(bytes),
        // An 8192^2 RGBA image of 16-bit channels, and no more.
        png::Limits {
            bytes: Texture::MAX_TEXELS * 8,
        },
    );
    // Palettes and low bit depths to 8-bit channels, 16-bit channels to 8.
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let error = |e: png::DecodingError| format!("is not a readable PNG: {e}");
    let mut reader = decoder.read_info().map_err(error)?;
    let (width, height) = (reader.info().width, reader.info().height);
    check_size(width, height)?;
    let size = reader.output_buffer_size().ok_or("is too large a PNG to decode")?;
    let mut pixels = vec![0; size];
    let frame = reader.next_frame(&mut pixels).map_err(error)?;
    let channels = match frame.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err("has a palette the decoder did not expand".into()),
    };
    let row_bytes = frame.line_size;
    let texels = (0..height as usize)
        .flat_map(|row| {
            let line = &pixels[row * row_bytes..][..width as usize * channels];
            line.chunks_exact(channels).map(move |p| match channels {
                1 | 2 => [p[0]; 3],
                _ => [p[0], p[1], p[2]],
            })
        })
        .collect();
    Ok(DecodedImage { width, height, texels })
}

fn decode_jpeg(bytes: &[u8]) -> Result<DecodedImage, String> {
    let options = DecoderOptions::default()
        .set_max_width(MAX_SIDE as usize)
        .set_max_height(MAX_SIDE as usize)
        .jpeg_set_out_colorspace(ColorSpace::RGB);
    let mut decoder = JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    let error = |e| format!("is not a readable JPEG: {e:?}");
    decoder.decode_headers().map_err(error)?;
    let (width, height) = decoder.dimensions().ok_or("is a JPEG without a size")?;
    let (width, height) = (width as u32, height as u32);
    check_size(width, height)?;
    let pixels = decoder.decode().map_err(error)?;
    if pixels.len() != width as usize * height as usize * 3 {
        return Err(format!(
            "is a JPEG whose {} decoded bytes do not make {width}x{height} RGB texels",
            pixels.len()
        ));
    }
    let texels = pixels.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    Ok(DecodedImage { width, height, texels })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG of `width x height` pixels of `channels` 8-bit channels (1 grey, 3 RGB,
    /// 4 RGBA).
    fn png_bytes(width: u32, height: u32, channels: usize, pixels: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(match channels {
            1 => png::ColorType::Grayscale,
            3 => png::ColorType::Rgb,
            _ => png::ColorType::Rgba,
        });
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().expect("header");
        writer.write_image_data(pixels).expect("pixels");
        writer.finish().expect("finish");
        out
    }

    #[test]
    fn pngs_of_each_layout_decode_to_rgb_rows_from_the_top() {
        let rgb = png_bytes(2, 1, 3, &[255, 0, 0, 0, 0, 255]);
        let image = decode_image(&rgb).expect("rgb");
        assert_eq!((image.width, image.height), (2, 1));
        assert_eq!(image.texels, vec![[255, 0, 0], [0, 0, 255]]);
        let rgba = png_bytes(1, 2, 4, &[1, 2, 3, 0, 4, 5, 6, 255]);
        assert_eq!(decode_image(&rgba).expect("rgba").texels, vec![[1, 2, 3], [4, 5, 6]]);
        let grey = png_bytes(1, 1, 1, &[77]);
        assert_eq!(decode_image(&grey).expect("grey").texels, vec![[77; 3]]);
    }

    /// 16 x 8 JPEGs (quality 95, no chroma subsampling): red (220, 40, 30) on the left
    /// half and blue (30, 60, 200) on the right; and the same in grey.
    #[test]
    fn jpegs_in_colour_and_grey_decode_to_rgb() {
        let image = decode_image(include_bytes!("testdata/two_halves.jpg")).expect("colour JPEG");
        assert_eq!((image.width, image.height), (16, 8));
        let near = |got: [u8; 3], want: [u8; 3]| got.iter().zip(want).all(|(&g, w)| g.abs_diff(w) <= 6);
        for (i, texel) in image.texels.iter().enumerate() {
            let want = if i % 16 < 8 { [220, 40, 30] } else { [30, 60, 200] };
            assert!(near(*texel, want), "texel {i}: {texel:?}, expected about {want:?}");
        }
        let grey = decode_image(include_bytes!("testdata/grey.jpg")).expect("grey JPEG");
        assert!(
            grey.texels.iter().all(|t| t[0] == t[1] && t[1] == t[2]),
            "grey stays grey"
        );
    }

    #[test]
    fn bad_images_are_errors() {
        let rgb = png_bytes(2, 2, 3, &[9; 12]);
        for bad in [
            &b"GIF89a"[..],
            &rgb[..rgb.len() / 2],
            &[0xFF, 0xD8, 0xFF, 0xE0, 0, 16][..],
        ] {
            let message = decode_image(bad).err().expect("an error");
            assert!(message.starts_with("is "), "{message}");
        }
    }
}
