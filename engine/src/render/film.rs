//! Image files: sRGB PNG with a stated exposure, and linear HDR radiance as PFM or
//! OpenEXR (written by the file extension, read by the file's first bytes).
//!
//! PNG pixels are `srgb_encode(clamp(exposure * L, 0, 1))` of the linear radiance L;
//! HDR files hold L itself (W/m^2/sr per channel).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::scene::Framebuffer;

/// Why an image could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FilmError {
    /// The file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The output path.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The encoder refused the image.
    #[error("{path}: {message}")]
    Encode {
        /// The output path.
        path: PathBuf,
        /// What the encoder said.
        message: String,
    },
    /// The extension names no format we write.
    #[error("{path}: unknown image format (use .png, .pfm or .exr)")]
    UnknownFormat {
        /// The output path.
        path: PathBuf,
    },
}

/// Encodes a linear value in [0, 1] with the sRGB transfer curve.
#[inline]
pub fn srgb_encode(linear: f32) -> f32 {
    let c = linear.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// 8-bit sRGB of a radiance value after multiplying by `exposure`. NaN maps to 0.
#[inline]
pub fn to_srgb8(radiance: Vec3, exposure: f32) -> [u8; 3] {
    let scaled = radiance * exposure;
    scaled.to_array().map(|c| {
        let c = if c.is_nan() { 0.0 } else { c };
        (srgb_encode(c) * 255.0 + 0.5) as u8
    })
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> FilmError + '_ {
    move |source| FilmError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes the framebuffer as an 8-bit sRGB PNG.
pub fn write_png(path: &Path, image: &Framebuffer, exposure: f32) -> Result<(), FilmError> {
    let file = File::create(path).map_err(io_error(path))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), image.width, image.height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let encode_error = |e: png::EncodingError| FilmError::Encode {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let mut writer = encoder.write_header().map_err(encode_error)?;
    let bytes: Vec<u8> = image.pixels.iter().flat_map(|&p| to_srgb8(p, exposure)).collect();
    writer.write_image_data(&bytes).map_err(encode_error)?;
    writer.finish().map_err(encode_error)
}

/// Writes linear radiance as a little-endian colour PFM (rows bottom to top, as the
/// format specifies).
pub fn write_pfm(path: &Path, image: &Framebuffer) -> Result<(), FilmError> {
    let file = File::create(path).map_err(io_error(path))?;
    let mut out = BufWriter::new(file);
    write!(out, "PF\n{} {}\n-1.0\n", image.width, image.height).map_err(io_error(path))?;
    for row in image.pixels.chunks(image.width.max(1) as usize).rev() {
        for p in row {
            for c in p.to_array() {
                out.write_all(&c.to_le_bytes()).map_err(io_error(path))?;
            }
        }
    }
    out.flush().map_err(io_error(path))
}

/// Reads a colour PFM (either byte order) written by any tool; rows are returned top
/// to bottom like the framebuffer.
pub fn read_pfm(path: &Path) -> Result<Framebuffer, FilmError> {
    let bytes = std::fs::read(path).map_err(io_error(path))?;
    let malformed = |message: &str| FilmError::Encode {
        path: path.to_owned(),
        message: format!("not a colour PFM: {message}"),
    };
    // Three whitespace-separated header tokens, then one whitespace byte, then data.
    let mut tokens = Vec::new();
    let mut at = 0;
    while tokens.len() < 4 && at < bytes.len().min(256) {
        while at < bytes.len() && bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        let start = at;
        while at < bytes.len() && !bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        tokens.push(String::from_utf8_lossy(&bytes[start..at]).into_owned());
    }
    let [kind, width, height, scale] = &tokens[..] else {
        return Err(malformed("truncated header"));
    };
    if kind != "PF" {
        return Err(malformed("expected PF (colour)"));
    }
    let parse = |t: &str| t.parse::<u32>().ok().filter(|v| (1..=65_536).contains(v));
    let (Some(width), Some(height)) = (parse(width), parse(height)) else {
        return Err(malformed("bad size"));
    };
    let scale: f32 = scale.parse().map_err(|_| malformed("bad scale"))?;
    let data = &bytes[(at + 1).min(bytes.len())..];
    let count = width as usize * height as usize * 3;
    if data.len() < count * 4 {
        return Err(malformed("data shorter than the size says"));
    }
    let floats: Vec<f32> = data[..count * 4]
        .chunks_exact(4)
        .map(|c| {
            let b = [c[0], c[1], c[2], c[3]];
            if scale < 0.0 {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            }
        })
        .collect();
    let mut pixels = Vec::with_capacity(count / 3);
    for row in (0..height as usize).rev() {
        let line = &floats[row * width as usize * 3..(row + 1) * width as usize * 3];
        pixels.extend(line.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
    }
    Ok(Framebuffer {
        width,
        height,
        pixels,
        frame: 0,
    })
}

/// Writes linear radiance as an OpenEXR file (32-bit float RGB).
pub fn write_exr(path: &Path, image: &Framebuffer) -> Result<(), FilmError> {
    let width = image.width as usize;
    exr::prelude::write_rgb_file(path, width, image.height as usize, |x, y| {
        let p = image.pixels[y * width + x];
        (p.x, p.y, p.z)
    })
    .map_err(|e| FilmError::Encode {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Largest image `read_exr` accepts, in pixels (checked before allocating).
const MAX_READ_PIXELS: usize = 1 << 26;

/// Reads the red, green and blue channels of an OpenEXR file's first layer (at full
/// resolution) as linear radiance, rows top to bottom like the framebuffer.
pub fn read_exr(path: &Path) -> Result<Framebuffer, FilmError> {
    let malformed = |message: String| FilmError::Encode {
        path: path.to_owned(),
        message: format!("not a readable OpenEXR image: {message}"),
    };
    let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| malformed(e.to_string()))?;
    if let Some(size) = meta
        .headers
        .iter()
        .map(|header| header.layer_size)
        .find(|size| size.area() > MAX_READ_PIXELS)
    {
        return Err(malformed(format!(
            "a {}x{} layer, above the limit of {MAX_READ_PIXELS} pixels",
            size.width(),
            size.height()
        )));
    }
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |resolution, _| (resolution.width(), vec![Vec3::ZERO; resolution.area()]),
        |(width, pixels): &mut (usize, Vec<Vec3>), at, (r, g, b, _): (f32, f32, f32, f32)| {
            if let Some(pixel) = pixels.get_mut(at.y() * *width + at.x()) {
                *pixel = Vec3::new(r, g, b);
            }
        },
    )
    .map_err(|e| malformed(e.to_string()))?;
    let size = image.layer_data.size;
    let (_, pixels) = image.layer_data.channel_data.pixels;
    Ok(Framebuffer {
        width: size.width() as u32,
        height: size.height() as u32,
        pixels,
        frame: 0,
    })
}

/// Reads linear radiance from an OpenEXR or colour PFM file, told apart by their
/// first bytes whatever the name.
pub fn read_hdr(path: &Path) -> Result<Framebuffer, FilmError> {
    let mut magic = [0u8; 4];
    let read = File::open(path)
        .and_then(|mut file| std::io::Read::read(&mut file, &mut magic))
        .map_err(io_error(path))?;
    match &magic[..read] {
        [0x76, 0x2f, 0x31, 0x01] => read_exr(path),
        [b'P', b'F', ..] => read_pfm(path),
        _ => Err(FilmError::Encode {
            path: path.to_owned(),
            message: "neither an OpenEXR nor a colour PFM image".into(),
        }),
    }
}

/// Writes linear radiance in the HDR format the extension names (`.pfm` or `.exr`).
pub fn write_hdr(path: &Path, image: &Framebuffer) -> Result<(), FilmError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("pfm") => write_pfm(path, image),
        Some("exr") => write_exr(path, image),
        _ => Err(FilmError::UnknownFormat { path: path.to_owned() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pfm_rows_run_bottom_to_top() {
        let image = Framebuffer {
            width: 1,
            height: 2,
            pixels: vec![Vec3::splat(1.0), Vec3::splat(2.0)],
            frame: 0,
        };
        let dir = std::env::temp_dir().join(format!("film-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("a.pfm");
        write_pfm(&path, &image).expect("write pfm");
        let bytes = std::fs::read(&path).expect("read back");
        let header = b"PF\n1 2\n-1.0\n";
        assert_eq!(&bytes[..header.len()], header);
        let first = f32::from_le_bytes(bytes[header.len()..header.len() + 4].try_into().expect("4 bytes"));
        assert_eq!(first, 2.0, "first stored row must be the bottom row");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn pfm_round_trips_and_refuses_garbage() {
        let image = Framebuffer {
            width: 3,
            height: 2,
            pixels: (0..6).map(|i| Vec3::new(i as f32, 0.5, -1.0)).collect(),
            frame: 0,
        };
        let dir = std::env::temp_dir().join(format!("film-pfm-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("b.pfm");
        write_pfm(&path, &image).expect("write");
        assert_eq!(read_pfm(&path).expect("read").pixels, image.pixels);
        std::fs::write(&path, b"PF\n3 2\n-1.0\n\x00\x01").expect("write short");
        assert!(read_pfm(&path).is_err(), "short data must be refused");
        std::fs::write(&path, b"P6\n3 2\n255\n").expect("write ppm");
        assert!(read_pfm(&path).is_err(), "not a PFM");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn exr_and_pfm_read_back_as_written_and_other_files_are_refused() {
        let image = Framebuffer {
            width: 3,
            height: 2,
            pixels: (0..6).map(|i| Vec3::new(i as f32, 0.25, 1e3)).collect(),
            frame: 0,
        };
        let dir = std::env::temp_dir().join(format!("film-exr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        for name in ["c.exr", "c.pfm"] {
            let path = dir.join(name);
            write_hdr(&path, &image).expect("write");
            let back = read_hdr(&path).expect("read");
            assert_eq!((back.width, back.height), (3, 2), "{name}");
            assert_eq!(back.pixels, image.pixels, "{name}");
        }
        let png = dir.join("c.png");
        write_png(&png, &image, 1.0).expect("write png");
        let message = read_hdr(&png).expect_err("a PNG").to_string();
        assert!(message.contains("neither an OpenEXR nor a colour PFM"), "{message}");
        std::fs::write(dir.join("d.exr"), [0x76, 0x2f, 0x31, 0x01, 2, 0]).expect("write stub");
        assert!(read_hdr(&dir.join("d.exr")).is_err(), "a truncated EXR");
        assert!(read_hdr(&dir.join("missing.exr")).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn srgb_endpoints_and_midpoint() {
        assert_eq!(to_srgb8(Vec3::ZERO, 1.0), [0, 0, 0]);
        assert_eq!(to_srgb8(Vec3::ONE, 1.0), [255, 255, 255]);
        // Linear 0.5 is sRGB 0.7354, i.e. 188/255; exposure 2 takes linear 0.25 there too.
        assert_eq!(to_srgb8(Vec3::splat(0.5), 1.0)[0], 188);
        assert_eq!(to_srgb8(Vec3::splat(0.25), 2.0)[0], 188);
    }
}
