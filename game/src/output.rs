//! `render`'s output files: the image format an extension names (`.png`, `.exr`,
//! `.pfm`), the frame-number placeholder of an image sequence (`{}` or `{:04}`), and
//! the `--frames A..B` range.

use std::path::{Path, PathBuf};

use anyhow::Result;
use engine::render::film::{write_hdr, write_png};
use engine::scene::Framebuffer;

/// An image format `render` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// 8-bit sRGB after the exposure.
    Png,
    /// OpenEXR, 32-bit float linear radiance.
    Exr,
    /// Portable float map, linear radiance.
    Pfm,
}

impl ImageFormat {
    /// The format a file name's extension names (any case), if any.
    pub fn of(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "png" => Some(Self::Png),
            "exr" => Some(Self::Exr),
            "pfm" => Some(Self::Pfm),
            _ => None,
        }
    }

    /// Whether the format holds linear radiance.
    pub fn is_linear(self) -> bool {
        self != Self::Png
    }
}

/// Writes `image` to `path` in the format its extension names; PNG applies `exposure`.
pub fn write_image(path: &Path, image: &Framebuffer, exposure: f32) -> Result<()> {
    match ImageFormat::of(path) {
        Some(ImageFormat::Png) => write_png(path, image, exposure)?,
        _ => write_hdr(path, image)?,
    }
    Ok(())
}

/// Parses `--out`: a name ending in .png, .exr or .pfm.
pub fn parse_image_path(text: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(text);
    match ImageFormat::of(&path) {
        Some(_) => Ok(path),
        None => Err(format!(
            "the extension {} names no image format this writes: use .png, .exr or .pfm",
            describe_extension(&path)
        )),
    }
}

/// Parses `--hdr`: a name ending in .exr or .pfm.
pub fn parse_linear_image_path(text: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(text);
    match ImageFormat::of(&path) {
        Some(format) if format.is_linear() => Ok(path),
        _ => Err(format!(
            "the extension {} is not a linear format: use .exr or .pfm",
            describe_extension(&path)
        )),
    }
}

fn describe_extension(path: &Path) -> String {
    path.extension()
        .map_or_else(|| "(none)".to_owned(), |e| format!("\".{}\"", e.to_string_lossy()))
}

/// A file name with one frame-number placeholder: `{}` (the number as is) or `{:0N}`
/// (zero-padded to N digits, 1 to 9).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FramePattern {
    before: String,
    after: String,
    width: usize,
}

impl FramePattern {
    /// The placeholder in `path`, `Ok(None)` when it has none, or why it cannot be
    /// used (an unknown `{...}`, or more than one).
    pub fn find(path: &Path) -> Result<Option<Self>, String> {
        let text = path.to_string_lossy();
        let Some(open) = text.find('{') else {
            return Ok(None);
        };
        let close = text[open..]
            .find('}')
            .map(|i| open + i)
            .ok_or_else(|| format!("{text}: a '{{' without its '}}'"))?;
        let spec = &text[open + 1..close];
        let width = match spec {
            "" => 0,
            _ => spec
                .strip_prefix(":0")
                .and_then(|digits| digits.parse::<usize>().ok())
                .filter(|width| (1..=9).contains(width))
                .ok_or_else(|| format!("{text}: unknown placeholder {{{spec}}}: use {{}} or {{:04}}"))?,
        };
        let after = &text[close + 1..];
        if after.contains('{') || after.contains('}') {
            return Err(format!("{text}: more than one frame-number placeholder"));
        }
        Ok(Some(Self {
            before: text[..open].to_owned(),
            after: after.to_owned(),
            width,
        }))
    }

    /// The file name of frame `frame`.
    pub fn path(&self, frame: u32) -> PathBuf {
        PathBuf::from(format!(
            "{}{frame:0width$}{}",
            self.before,
            self.after,
            width = self.width
        ))
    }
}

/// Frames `first` to `last`, both included.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRange {
    /// The first frame.
    pub first: u32,
    /// The last frame (not before the first).
    pub last: u32,
}

/// Most frames one `--frames` range may hold.
pub const MAX_FRAMES: u32 = 100_000;

/// Parses `--frames`: `A..B` (A to B, both included) or a single frame `N`.
pub fn parse_frame_range(text: &str) -> Result<FrameRange, String> {
    let number = |part: &str| {
        part.trim()
            .parse::<u32>()
            .map_err(|_| format!("{part:?} is not a frame number (0 or more)"))
    };
    let (first, last) = match text.split_once("..") {
        Some((a, b)) => (number(a)?, number(b)?),
        None => {
            let n = number(text)?;
            (n, n)
        }
    };
    if last < first {
        return Err(format!("the range {first}..{last} ends before it starts"));
    }
    if last - first >= MAX_FRAMES {
        return Err(format!(
            "{} frames, above the limit of {MAX_FRAMES}",
            u64::from(last - first) + 1
        ));
    }
    Ok(FrameRange { first, last })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_follow_the_extension_in_any_case() {
        assert_eq!(ImageFormat::of(Path::new("a/b.PNG")), Some(ImageFormat::Png));
        assert_eq!(ImageFormat::of(Path::new("b.exr")), Some(ImageFormat::Exr));
        assert_eq!(ImageFormat::of(Path::new("b.pfm")), Some(ImageFormat::Pfm));
        assert_eq!(ImageFormat::of(Path::new("b.jpg")), None);
        assert_eq!(ImageFormat::of(Path::new("b")), None);
        assert!(parse_image_path("x.tiff").expect_err("tiff").contains("\".tiff\""));
        assert!(parse_linear_image_path("x.png").is_err());
        assert!(parse_linear_image_path("x.exr").is_ok());
    }

    #[test]
    fn placeholders_pad_and_bad_ones_are_refused() {
        let pattern = FramePattern::find(Path::new("out/frame_{:04}.png"))
            .expect("valid")
            .expect("has one");
        assert_eq!(pattern.path(7), PathBuf::from("out/frame_0007.png"));
        assert_eq!(pattern.path(123_456), PathBuf::from("out/frame_123456.png"));
        let plain = FramePattern::find(Path::new("f{}.exr"))
            .expect("valid")
            .expect("has one");
        assert_eq!(plain.path(12), PathBuf::from("f12.exr"));
        assert_eq!(FramePattern::find(Path::new("still.png")), Ok(None));
        assert!(FramePattern::find(Path::new("f{:x}.png")).is_err());
        assert!(FramePattern::find(Path::new("f{}{}.png")).is_err());
        assert!(FramePattern::find(Path::new("f{.png")).is_err());
    }

    #[test]
    fn frame_ranges_include_both_ends() {
        assert_eq!(parse_frame_range("3..5"), Ok(FrameRange { first: 3, last: 5 }));
        assert_eq!(parse_frame_range("4"), Ok(FrameRange { first: 4, last: 4 }));
        assert!(parse_frame_range("5..3").is_err());
        assert!(parse_frame_range("-1..3").is_err());
        assert!(parse_frame_range("0..200000").is_err());
    }
}
