//! The adaptive grid: the engine's default caustic layout and representation (beyond
//! Wyman, Hansen and Shirley 2004, sec. 4.2 and 4.3, whose multi-resolution storage
//! it replaces: resolution where the caustic is, fixed before the photons land).
//!
//! Per light sample, a coarse grid of `C^3` cells over `[-R, R]^3` holds the light
//! everywhere, and the cells where a pilot bake finds the light least smooth (focal
//! spots, the caustic's edges and cusps) are split into bricks of `r^3` cells, and
//! their sharpest cells again, level by level, as many as the memory budget per light
//! sample allows. Every cell keeps the directional quantity (fluence and vector
//! irradiance), so a receiver of any orientation gets the light that reaches it, from
//! whatever side.
//!
//! What flows in and out:
//! - the bake (`caustics::bake`) shoots a pilot per level into the cells split so far
//!   ([`AdaptiveLayout`]), picks the cells to split next (`refine.rs`), then deposits
//!   every photon track into every level's cells with an exact nested DDA, and keeps
//!   the result as an [`AdaptiveSample`] (16-bit floats at level 0, 8-bit codes in the
//!   bricks);
//! - the volume ([`super::CausticVolume`]) stores one [`AdaptiveGrid`] of samples and
//!   writes it to its file;
//! - the frame decodes each light sample it selects into a [`DecodedSample`] (a
//!   padded coarse table and bricks with borders) once, and every hit reads it with one
//!   entry load and, where there is light, eight four-lane cells.

mod cells;
mod frame;
mod layout;
mod refine;
mod sample;

pub(crate) use cells::Field;
pub use frame::DecodedSample;
pub use layout::{AdaptiveLayout, AdaptiveShape, MAX_FINEST_CELLS, MAX_LEVELS, Refinement};
pub(crate) use refine::cells_to_split;
pub use sample::AdaptiveSample;
pub(crate) use sample::{BakedCells, brick_bytes, coarse_bytes};

use glam::{Vec3, Vec3A};

/// Light at a point: the fluence per channel and the luminance-weighted vector
/// irradiance (toward where the light comes from), per unit light irradiance.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Light {
    /// Fluence (scalar irradiance), RGB.
    pub colour: Vec3,
    /// Vector irradiance of the channels' mean.
    pub vector: Vec3,
}

impl Light {
    /// Adds `weight` times `other`.
    pub(crate) fn add_scaled(&mut self, other: Light, weight: f32) {
        self.colour += other.colour * weight;
        self.vector += other.vector * weight;
    }
}

/// Every light sample of an adaptive volume.
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptiveGrid {
    shape: AdaptiveShape,
    /// Whether every cell's three channels are equal (clear glass, grey metal): one
    /// channel is kept.
    grey: bool,
    samples: Vec<AdaptiveSample>,
}

impl AdaptiveGrid {
    /// The samples `samples` of `shape`.
    pub fn new(shape: AdaptiveShape, grey: bool, samples: Vec<AdaptiveSample>) -> Self {
        Self { shape, grey, samples }
    }

    /// The shared shape.
    pub fn shape(&self) -> &AdaptiveShape {
        &self.shape
    }

    /// Whether the light is grey.
    pub fn is_grey(&self) -> bool {
        self.grey
    }

    /// The light samples.
    pub fn samples(&self) -> &[AdaptiveSample] {
        &self.samples
    }

    /// Bytes the samples take in memory.
    pub fn memory_bytes(&self) -> usize {
        self.samples.iter().map(AdaptiveSample::memory_bytes).sum()
    }

    /// The light of sample `sample` at `d` (relative to the centre, inside the cube);
    /// nothing for a sample out of range.
    pub fn light_at(&self, sample: usize, d: Vec3A) -> Light {
        self.samples
            .get(sample)
            .map_or_else(Light::default, |s| s.light_at(&self.shape, self.grey, d))
    }

    /// Sample `sample` laid out for the lookup, or `None` out of range.
    pub fn decoded(&self, sample: usize) -> Option<DecodedSample> {
        let stored = self.samples.get(sample)?;
        Some(DecodedSample::new(stored, self.shape, self.grey))
    }

    /// Appends the file's data section: a grey flag (u32) and every sample.
    pub(crate) fn push(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&u32::from(self.grey).to_le_bytes());
        for sample in &self.samples {
            sample.push(out);
        }
    }

    /// Reads `count` samples of `shape` from the data section `bytes`, which they must
    /// fill exactly.
    pub(crate) fn read(bytes: &[u8], shape: AdaptiveShape, count: usize) -> Result<Self, String> {
        let grey = match bytes.get(0..4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])) {
            Some(0) => false,
            Some(1) => true,
            other => return Err(format!("an adaptive volume's grey flag is {other:?}, not 0 or 1")),
        };
        let mut at = 4;
        let mut samples = Vec::with_capacity(count.min(bytes.len() / 8));
        for _ in 0..count {
            let (sample, read) = AdaptiveSample::read(&bytes[at..], &shape, grey)?;
            samples.push(sample);
            at += read;
        }
        if at != bytes.len() {
            return Err(format!(
                "{} bytes follow the adaptive volume's {count} samples",
                bytes.len() - at
            ));
        }
        Ok(Self { shape, grey, samples })
    }
}
