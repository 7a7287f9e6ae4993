//! The `CausticVolume` asset (sec. 4.3, full table): for every light sample, the RGB
//! caustic value of every cell, per unit light irradiance, in the object's local frame.
//!
//! File format (little-endian), version [`FORMAT_VERSION`]:
//!
//! ```text
//! "CAUSTVOL"            8 bytes magic
//! version               u32
//! header length         u32, then the header as JSON (VolumeHeader: centre and
//!                       bounding radius in the object frame, layout, light samples and
//!                       symmetry, deposited quantity, photons, bounces)
//! encoding              u8 (0 = f32, 1 = f16, 2 = 8-bit, 5 and 6 = sparse bricks,
//!                       10 = wavelets, 11 = adaptive grid), 3 bytes zero
//! scale                 f32: stored value = value / scale
//! samples, cells        u32, u32
//! data                  samples * cells * 3 values, sample-major (8-bit: after one
//!                       f32 peak per sample; directional: then a scale and the vectors)
//! checksum              32 bytes: BLAKE3 of everything before it
//! ```
//!
//! Sparse bricks (multi-resolution, grid only; encoding 5, or 6 with 8-bit cells)
//! replace the data with: tolerance f32, block count u32, full brick count u32, node
//! code count u32, `samples * regions` u32 region entries, `blocks * 64` u32 brick
//! slots, the u32 node codes, one f32 peak per sample (which the constants and
//! nodes scale), then the full bricks: 64 * 3 f32 each, or (encoding 6) one f32 peak per
//! brick followed by 64 * 3 codes per brick; see `sparse_bricks.rs`. Encodings 3 and 4
//! were bricks with constant blocks (before the nodes) and are refused as stale.
//! Directional volumes follow it with a second such section for the vectors.
//!
//! Wavelets (multi-resolution, grid only; encoding 10) replace the data with the
//! tolerance f32 and, per light sample, its lattices of the light's generalised
//! Anscombe transform: its offset, root values, table entries, blocks and codes (see
//! `wavelets.rs`); directional volumes follow it with a second such section for the
//! vectors. Encodings 7, 8 and 9 were the wavelets of the light itself, of its square
//! root and of the transform's cells (56 surpluses per block) and are refused as
//! stale.
//!
//! Shell harmonics (header `shell_harmonics`, the paper's SH per shell per light
//! sample) store in place of each table's cells its `shells * (order + 1)^2` RGB
//! coefficients (f32 or f16; `cells` counts the coefficients); see `shell_harmonics.rs`.
//!
//! Adaptive grids (layout `adaptive`, encoding 11; `cells` counts the coarse cells)
//! replace the data with a grey flag (u32) and, per light sample, its refined cells and
//! its coarse and fine cells' 16-bit channels; see `adaptive/`.

use std::borrow::Cow;

use rayon::prelude::*;

use glam::{Vec3, Vec3A};
use half::f16;
use serde::{Deserialize, Serialize};

use super::adaptive::{AdaptiveGrid, AdaptiveShape};
use super::cell_table::{CellStorage, CellTable, square_root_code, weighted_sum_of};
use super::layout::{CellWeights, GridLayout, ShellLayout, VolumeLayout};
use super::light_samples::LightSampleSet;
use super::settings::{DepositQuantity, ValueEncoding};
use super::shell_harmonics::{self, ShellHarmonics};
use super::sparse_bricks::{BrickCells, BrickParts, MAX_BRICK_RESOLUTION, SparseBricks, SparseSample};
use super::wavelets::{WaveletSample, Wavelets};
use super::{components, harmonics};

/// Version of the file format; files of any other version are refused as stale.
pub const FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"CAUSTVOL";
/// Largest data section accepted (4 GiB), checked before allocating.
const MAX_DATA_BYTES: u64 = 1 << 32;
/// Most axial light samples a file may declare (the bake settings allow 4096).
const MAX_AXIAL_SAMPLES: u32 = 4096;

/// How the cells are laid out, as stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LayoutDescription {
    /// A grid of `resolution^3` cells over `[-half_extent, half_extent]^3`.
    Grid {
        /// Cells per axis.
        resolution: u32,
        /// R (m).
        half_extent: f32,
    },
    /// Shells at `radii` (m) of level-`direction_level` geodesic directions.
    Shells {
        /// Radii (m), increasing.
        radii: Vec<f32>,
        /// Geodesic level of the directions.
        direction_level: u32,
    },
    /// A coarse grid of `coarse^3` cells over `[-half_extent, half_extent]^3`, each light
    /// sample splitting some of them into bricks of `refinement^3` cells, down to
    /// `levels` levels (`adaptive/`).
    Adaptive {
        /// Level-0 cells per axis.
        coarse: u32,
        /// Cells per axis of a brick.
        refinement: u32,
        /// Levels of bricks.
        levels: u32,
        /// R (m).
        half_extent: f32,
    },
}

impl LayoutDescription {
    /// The shape of an adaptive layout, if it is one and its sizes are in range.
    pub fn adaptive_shape(&self) -> Option<AdaptiveShape> {
        match *self {
            LayoutDescription::Adaptive {
                coarse,
                refinement,
                levels,
                half_extent,
            } => Some(AdaptiveShape {
                coarse,
                refinement,
                levels,
                half_extent,
            })
            .filter(AdaptiveShape::is_valid),
            _ => None,
        }
    }

    /// A short name of the layout: `grid 64^3`, `32 shells x 642`, `adaptive 32^3 x 8^3`.
    pub fn summary(&self) -> String {
        match self {
            LayoutDescription::Grid { resolution, .. } => format!("grid {resolution}^3"),
            LayoutDescription::Shells { radii, direction_level } => {
                format!("{} shells x {}", radii.len(), 10 * 4usize.pow(*direction_level) + 2)
            }
            LayoutDescription::Adaptive {
                coarse,
                refinement,
                levels,
                ..
            } => format!("adaptive {coarse}^3, {levels} levels of {refinement}^3"),
        }
    }

    /// Builds the layout (for an adaptive one, its coarse grid).
    pub fn build(&self) -> Result<VolumeLayout, String> {
        match self {
            LayoutDescription::Adaptive {
                coarse,
                refinement,
                levels,
                ..
            } => {
                let shape = self.adaptive_shape().ok_or_else(|| {
                    format!("bad adaptive grid: {coarse} cells split in {refinement}^3 down {levels} levels")
                })?;
                Ok(VolumeLayout::Grid(GridLayout {
                    resolution: shape.coarse,
                    half_extent: shape.half_extent,
                }))
            }
            LayoutDescription::Grid {
                resolution,
                half_extent,
            } => {
                if !((2..=MAX_BRICK_RESOLUTION).contains(resolution) && half_extent.is_finite() && *half_extent > 0.0) {
                    return Err(format!("bad grid {resolution} cells, half extent {half_extent}"));
                }
                Ok(VolumeLayout::Grid(GridLayout {
                    resolution: *resolution,
                    half_extent: *half_extent,
                }))
            }
            LayoutDescription::Shells { radii, direction_level } => {
                if *direction_level > super::geodesic::MAX_GEODESIC_LEVEL {
                    return Err(format!("shell direction level {direction_level} above 6"));
                }
                Ok(VolumeLayout::Shells(ShellLayout::new(radii.clone(), *direction_level)?))
            }
        }
    }
}

/// What a volume is and where it sits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VolumeHeader {
    /// Centre of the object's bounding sphere, in its local frame (m).
    pub centre: [f32; 3],
    /// Bounding radius r of the object (m).
    pub bounding_radius: f32,
    /// Cell layout (its radius is R).
    pub layout: LayoutDescription,
    /// The light directions baked, in the object's frame.
    pub light_samples: LightSampleSet,
    /// What each cell stores.
    pub quantity: DepositQuantity,
    /// Photons shot per light sample.
    pub photons_per_sample: u64,
    /// Longest specular chain followed.
    pub max_bounces: u32,
    /// When set, the tables are not light samples but the `(order + 1)^2` spherical
    /// harmonic coefficients (over light directions) fitted to them; see
    /// `harmonics.rs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub harmonics: Option<u32>,
    /// When set, the tables are the mean and principal components of the light samples
    /// and this holds each sample's coordinates; see `components.rs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<ComponentCoordinates>,
    /// When set (shell layouts), each table holds per shell the `(order + 1)^2`
    /// spherical harmonic coefficients over the shell's directions fitted to its values
    /// (the paper's SH per shell per light sample); see `shell_harmonics.rs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shell_harmonics: Option<u32>,
}

/// Each light sample's coordinates in a component basis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComponentCoordinates {
    /// Components besides the mean.
    pub count: u32,
    /// Per light sample, `count + 1` coordinates (the mean's first).
    pub coordinates: Vec<f32>,
}

impl VolumeHeader {
    /// Number of tables stored: light samples, harmonic coefficients, or the mean and
    /// principal components.
    pub fn table_count(&self) -> usize {
        match (&self.harmonics, &self.components) {
            (Some(order), _) => harmonics::coefficient_count(*order),
            (None, Some(components)) => components.count as usize + 1,
            (None, None) => self.light_samples.len(),
        }
    }

    /// Whether the tables hold signed values (harmonics or components).
    fn has_signed_tables(&self) -> bool {
        self.harmonics.is_some() || self.components.is_some() || self.shell_harmonics.is_some()
    }
}

/// Why bytes are not a usable volume.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum VolumeError {
    /// Not a caustic volume file, or cut short.
    #[error("not a caustic volume: {0}")]
    Malformed(String),
    /// Written by another format version: must be re-baked.
    #[error("caustic volume format version {found}, this build reads version {FORMAT_VERSION}")]
    StaleVersion {
        /// The file's version.
        found: u32,
    },
    /// The checksum does not match: the file is corrupt.
    #[error("caustic volume checksum mismatch: the file is corrupt")]
    Corrupt,
}

/// A baked caustic volume.
#[derive(Clone, Debug)]
pub struct CausticVolume {
    header: VolumeHeader,
    layout: VolumeLayout,
    /// `samples * cells` RGB values, sample-major, per unit light irradiance, in the
    /// memory form of the file they came from (8-bit files stay 8-bit).
    values: CellTable,
    /// Vector irradiance per value (directional storage), else empty; in the same
    /// memory form as the values (bricks when they are bricks).
    vectors: CellTable,
    /// Which samples hold baked values, for a volume still baking (empty: all).
    baked: Vec<bool>,
    /// The light samples of an adaptive layout, which keep no tables (`values` and
    /// `vectors` are empty).
    adaptive: Option<AdaptiveGrid>,
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], VolumeError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(VolumeError::Malformed(format!("truncated at byte {}", self.at)));
        };
        let slice = &self.bytes[self.at..end];
        self.at = end;
        Ok(slice)
    }

    fn u32(&mut self) -> Result<u32, VolumeError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

/// Appends `values` as f32, or as f16 divided by `half_scale` when given.
fn push_values(out: &mut Vec<u8>, values: &[[f32; 3]], half_scale: Option<f32>) {
    for &v in values.iter().flatten() {
        match half_scale {
            None => out.extend_from_slice(&v.to_le_bytes()),
            Some(scale) => out.extend_from_slice(&f16::from_f32(v / scale).to_le_bytes()),
        }
    }
}

/// Appends each light sample's peak (f32), then every value as 8-bit square-root codes
/// against its sample's peak.
fn push_companded(out: &mut Vec<u8>, values: &[[f32; 3]], cells: usize) {
    let peaks: Vec<f32> = values
        .chunks(cells.max(1))
        .map(|sample| sample.iter().flatten().fold(0.0f32, |m, &v| m.max(v)))
        .collect();
    for peak in &peaks {
        out.extend_from_slice(&peak.to_le_bytes());
    }
    for (sample, &peak) in values.chunks(cells.max(1)).zip(&peaks) {
        for &v in sample.iter().flatten() {
            let code = if peak > 0.0 {
                square_root_code(v / peak, 255.0)
            } else {
                0.0
            };
            out.push(code as u8);
        }
    }
}

/// Reads 8-bit square-root codes of `samples` light samples of `cells` cells, after
/// their peaks, and keeps them as codes.
fn read_companded(peaks: &[u8], codes: &[u8], cells: usize) -> Result<CellTable, VolumeError> {
    let peaks: Vec<f32> = peaks
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if peaks.iter().any(|p| !p.is_finite() || *p < 0.0) {
        return Err(VolumeError::Malformed(
            "a light sample's peak is not finite and >= 0".into(),
        ));
    }
    Ok(CellTable::Companded {
        codes: codes.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        peaks,
        cells,
    })
}

/// Reads `count` RGB triples in the encoding of `width` bytes per number.
fn read_values(data: &[u8], width: u64, scale: f32) -> Vec<[f32; 3]> {
    let floats: Vec<f32> = match width {
        4 => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        _ => data
            .chunks_exact(2)
            .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32() * scale)
            .collect(),
    };
    floats.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

impl CausticVolume {
    /// A volume from its header and values; checks that they fit together.
    pub fn new(header: VolumeHeader, values: Vec<[f32; 3]>) -> Result<Self, VolumeError> {
        Self::with_vectors(header, values, Vec::new())
    }

    /// A volume from its header, values and, for directional storage, one vector per
    /// value (empty otherwise); checks that they fit together.
    pub fn with_vectors(
        header: VolumeHeader,
        values: Vec<[f32; 3]>,
        vectors: Vec<[f32; 3]>,
    ) -> Result<Self, VolumeError> {
        Self::from_table(header, CellTable::F32(values), CellTable::F32(vectors))
    }

    /// [`Self::with_vectors`] with the values in any memory form.
    fn from_table(header: VolumeHeader, values: CellTable, vectors: CellTable) -> Result<Self, VolumeError> {
        let layout = header.layout.build().map_err(VolumeError::Malformed)?;
        match header.light_samples {
            LightSampleSet::Geodesic { level, .. } if level > super::geodesic::MAX_GEODESIC_LEVEL => {
                return Err(VolumeError::Malformed(format!("light-sample level {level} above 6")));
            }
            LightSampleSet::Axial { count, .. } if count > MAX_AXIAL_SAMPLES => {
                return Err(VolumeError::Malformed(format!(
                    "{count} axial light samples, above the limit of {MAX_AXIAL_SAMPLES}"
                )));
            }
            _ => {}
        }
        if let Some(order) = header.harmonics {
            let light_samples = header.light_samples.len();
            if !(1..=harmonics::MAX_ORDER).contains(&order) || light_samples < harmonics::coefficient_count(order) {
                return Err(VolumeError::Malformed(format!(
                    "harmonics of order {order} from {light_samples} light samples"
                )));
            }
        }
        if let Some(components) = &header.components {
            let light_samples = header.light_samples.len();
            let count = components.count as usize;
            if header.harmonics.is_some()
                || count == 0
                || count >= light_samples
                || components.coordinates.len() != light_samples * (count + 1)
                || !components.coordinates.iter().all(|c| c.is_finite())
            {
                return Err(VolumeError::Malformed(format!(
                    "{count} components with {} coordinates for {light_samples} light samples",
                    components.coordinates.len()
                )));
            }
        }
        let (values, vectors) = match header.shell_harmonics {
            Some(order) => Self::shell_harmonics_tables(&header, &layout, order, values, vectors)?,
            None => (values, vectors),
        };
        let expected = header.table_count().saturating_mul(layout.cell_count());
        if values.cell_count() != expected {
            return Err(VolumeError::Malformed(format!(
                "{} values, expected {expected}",
                values.cell_count()
            )));
        }
        let directional = header.quantity == DepositQuantity::Directional;
        if vectors.cell_count() != if directional { values.cell_count() } else { 0 } {
            return Err(VolumeError::Malformed(format!(
                "{} vectors for {} values of a {} volume",
                vectors.cell_count(),
                values.cell_count(),
                if directional { "directional" } else { "non-directional" }
            )));
        }
        if header.layout.adaptive_shape().is_some() {
            return Err(VolumeError::Malformed(
                "an adaptive layout keeps its samples, not tables".into(),
            ));
        }
        Ok(Self {
            header,
            layout,
            values,
            vectors,
            baked: Vec::new(),
            adaptive: None,
        })
    }

    /// A volume of adaptive-grid light samples; checks that they fit the header.
    pub(crate) fn from_adaptive(header: VolumeHeader, grid: AdaptiveGrid) -> Result<Self, VolumeError> {
        let layout = header.layout.build().map_err(VolumeError::Malformed)?;
        let fits = header.layout.adaptive_shape().as_ref() == Some(grid.shape())
            && grid.samples().len() == header.light_samples.len()
            && header.quantity == DepositQuantity::Directional
            && !header.has_signed_tables();
        if !fits {
            return Err(VolumeError::Malformed(format!(
                "{} adaptive samples of {:?} do not fit a {:?} volume of {} light samples",
                grid.samples().len(),
                grid.shape(),
                header.quantity,
                header.light_samples.len()
            )));
        }
        Ok(Self {
            header,
            layout,
            values: CellTable::F32(Vec::new()),
            vectors: CellTable::F32(Vec::new()),
            baked: Vec::new(),
            adaptive: Some(grid),
        })
    }

    /// The adaptive grid's light samples, for a volume of that layout.
    pub fn adaptive(&self) -> Option<&AdaptiveGrid> {
        self.adaptive.as_ref()
    }

    /// The coefficient tables of a volume of shell harmonics of `order` (values and
    /// vectors as they were read or fitted) as the storage that rebuilds their cells.
    fn shell_harmonics_tables(
        header: &VolumeHeader,
        layout: &VolumeLayout,
        order: u32,
        values: CellTable,
        vectors: CellTable,
    ) -> Result<(CellTable, CellTable), VolumeError> {
        let VolumeLayout::Shells(shells) = layout else {
            return Err(VolumeError::Malformed("shell harmonics need a shell layout".into()));
        };
        if header.harmonics.is_some() || header.components.is_some() {
            return Err(VolumeError::Malformed(
                "shell harmonics of harmonics or components".into(),
            ));
        }
        let basis = shell_harmonics::basis_table(order, shells).map_err(VolumeError::Malformed)?;
        // An empty table stays empty (the vectors of a non-directional volume).
        let wrap = |table: CellTable| match table {
            CellTable::F32(coefficients) if coefficients.is_empty() => Ok(CellTable::F32(coefficients)),
            CellTable::F32(coefficients) => ShellHarmonics::new(order, shells, coefficients, basis.clone())
                .map(CellTable::ShellHarmonics)
                .map_err(VolumeError::Malformed),
            _ => Err(VolumeError::Malformed(
                "shell harmonics are kept as 32-bit coefficients".into(),
            )),
        };
        Ok((wrap(values)?, wrap(vectors)?))
    }

    /// Values per table as stored: the layout's cells, or for shell harmonics their
    /// coefficients.
    fn stored_cells(&self) -> usize {
        match (self.header.shell_harmonics, &self.layout) {
            (Some(order), VolumeLayout::Shells(shells)) => shells.radii().len() * harmonics::coefficient_count(order),
            _ => self.layout.cell_count(),
        }
    }

    /// The values and vectors as stored (coefficients for shell harmonics).
    fn stored_tables(&self) -> [Cow<'_, [[f32; 3]]>; 2] {
        [&self.values, &self.vectors].map(|table| match table {
            CellTable::ShellHarmonics(harmonics) => Cow::Borrowed(harmonics.coefficients()),
            other => other.range(0, other.cell_count()),
        })
    }

    /// Whether a frame may sum this volume's light samples into one table
    /// ([`super::pre_blend`]): its values, and its vectors if it has them, are dense,
    /// bricks or wavelets.
    pub(crate) fn sums_in_bulk(&self) -> bool {
        self.adaptive.is_none() && self.values.sums_in_bulk() && (!self.is_directional() || self.vectors.sums_in_bulk())
    }

    /// Adds `weight` times table `sample`'s values (and vectors, for directional storage)
    /// from cell `first_cell` on to `values` and `vectors`, one entry per cell. See
    /// [`CellTable::add_weighted`].
    pub(crate) fn add_weighted_sample(
        &self,
        sample: usize,
        weight: f32,
        first_cell: usize,
        values: &mut [[f32; 3]],
        vectors: &mut [[f32; 3]],
    ) {
        let cells = self.layout.cell_count();
        self.values.add_weighted(sample, cells, first_cell, weight, values);
        if self.is_directional() {
            self.vectors.add_weighted(sample, cells, first_cell, weight, vectors);
        }
    }

    /// Every cell's values (and vectors, for directional storage, else empty) of table
    /// `sample`, for volumes whose tables decode a whole sample at once (wavelets), else
    /// `None`. See [`CellTable::decoded_sample`].
    pub(crate) fn decoded_sample(&self, sample: usize) -> Option<(Vec<[f32; 3]>, Vec<[f32; 3]>)> {
        let values = self.values.decoded_sample(sample)?;
        if !self.is_directional() {
            return Some((values, Vec::new()));
        }
        Some((values, self.vectors.decoded_sample(sample)?))
    }

    /// Whether the volume stores directions (see [`DepositQuantity::Directional`]).
    #[inline]
    pub fn is_directional(&self) -> bool {
        self.adaptive.is_some() || self.vectors.cell_count() > 0
    }

    /// The vector irradiance of light sample `sample`, per cell (directional storage).
    pub fn sample_vectors(&self, sample: usize) -> Option<Cow<'_, [[f32; 3]]>> {
        let cells = self.layout.cell_count();
        self.is_directional().then(|| self.vectors.range(sample * cells, cells))
    }

    /// `sum of w * vector` of light sample `sample` over `weights`' cells (directional
    /// storage), else `None`.
    #[inline]
    pub fn weighted_vector_sum(&self, sample: usize, weights: &CellWeights) -> Option<Vec3> {
        self.is_directional().then(|| {
            self.vectors
                .weighted_sum(sample, sample * self.layout.cell_count(), weights)
        })
    }

    /// The same volume marked as partly baked: only samples with `baked[s]` hold
    /// values (a progressive bake's snapshot; never written to the cache).
    pub fn with_baked(mut self, baked: Vec<bool>) -> Self {
        if baked.len() == self.sample_count() && baked.iter().any(|b| !b) {
            self.baked = baked;
        }
        self
    }

    /// Whether light sample `sample` holds baked values.
    pub fn is_baked(&self, sample: usize) -> bool {
        self.baked.get(sample).copied().unwrap_or(true)
    }

    /// How many light samples hold baked values.
    pub fn baked_count(&self) -> usize {
        if self.baked.is_empty() {
            self.sample_count()
        } else {
            self.baked.iter().filter(|&&b| b).count()
        }
    }

    /// The header.
    pub fn header(&self) -> &VolumeHeader {
        &self.header
    }

    /// The cell layout.
    pub fn layout(&self) -> &VolumeLayout {
        &self.layout
    }

    /// Centre of the volume in the object's frame.
    pub fn centre(&self) -> Vec3A {
        Vec3A::from(self.header.centre)
    }

    /// Number of light samples baked.
    pub fn sample_count(&self) -> usize {
        self.header.light_samples.len()
    }

    /// Number of tables stored: the light samples, or the harmonic coefficients.
    pub fn table_count(&self) -> usize {
        self.header.table_count()
    }

    /// The order of the spherical harmonics the tables hold, if they do.
    pub fn harmonics_order(&self) -> Option<u32> {
        self.header.harmonics
    }

    /// The RGB values of light sample `sample`, one per cell (decoded for an 8-bit
    /// volume).
    pub fn sample_values(&self, sample: usize) -> Cow<'_, [[f32; 3]]> {
        let cells = self.layout.cell_count();
        self.values.range(sample * cells, cells)
    }

    /// `sum of w * value` of light sample `sample` over `weights`' cells: the lookup's
    /// read, in whatever form the values are kept.
    #[inline]
    pub fn weighted_sum(&self, sample: usize, weights: &CellWeights) -> Vec3 {
        let first = sample * self.layout.cell_count();
        // The common case inline; the compact forms through their decoders.
        if let CellTable::F32(values) = &self.values {
            return weighted_sum_of(&values[first..], weights);
        }
        self.values.weighted_sum(sample, first, weights)
    }

    /// Bytes the volume's tables take in memory (8-bit volumes stay 8-bit; shell
    /// harmonics count their basis table once).
    pub fn memory_bytes(&self) -> usize {
        if let Some(grid) = &self.adaptive {
            return grid.memory_bytes();
        }
        let basis = match &self.values {
            CellTable::ShellHarmonics(harmonics) => harmonics.basis_bytes(),
            _ => 0,
        };
        self.values.memory_bytes() + self.vectors.memory_bytes() + basis
    }

    /// The interpolated value of light sample `sample` at `point` (object frame), per
    /// unit light irradiance; `None` outside the sampled region.
    pub fn value_at(&self, sample: usize, point: Vec3A) -> Option<Vec3> {
        if let Some(grid) = &self.adaptive {
            let d = point - self.centre();
            let inside = d.abs().max_element() <= grid.shape().half_extent && d.is_finite();
            return inside.then(|| grid.light_at(sample, d).colour);
        }
        let weights = self.layout.interpolation(point - self.centre())?;
        Some(self.weighted_sum(sample, &weights))
    }

    /// Bytes one light sample takes in `encoding` (multi-resolution volumes: the
    /// average of their bricks in memory, whatever the encoding; harmonics: all their
    /// tables shared among the light samples they were fitted to).
    pub fn bytes_per_sample(&self, encoding: ValueEncoding) -> usize {
        if self.is_multiresolution() || self.adaptive.is_some() {
            return self.memory_bytes() / self.sample_count().max(1);
        }
        // Signed tables (harmonics, components) are written in f16 for "u8".
        let width = match encoding {
            ValueEncoding::F32 => 4,
            ValueEncoding::F16 => 2,
            ValueEncoding::U8 if self.header.has_signed_tables() => 2,
            ValueEncoding::U8 => 1,
        };
        let copies = if self.is_directional() { 2 } else { 1 };
        self.table_count() * self.stored_cells() * 3 * width * copies / self.sample_count().max(1)
    }

    /// The same volume as the mean and the `count` principal components of its light
    /// samples (values and vectors fitted together), each sample kept as its
    /// coordinates. Needs more than `count` samples and a full table.
    pub fn to_components(&self, count: u32) -> Result<Self, VolumeError> {
        self.refuse_adaptive()?;
        if self.header.has_signed_tables() || self.is_multiresolution() {
            return Err(VolumeError::Malformed(
                "components are fitted to the light samples of a full table".into(),
            ));
        }
        let samples: Vec<Cow<'_, [[f32; 3]]>> = (0..self.sample_count()).map(|s| self.sample_values(s)).collect();
        let vectors: Vec<Cow<'_, [[f32; 3]]>> = (0..self.sample_count())
            .filter_map(|s| self.sample_vectors(s))
            .collect();
        let sample_refs: Vec<&[[f32; 3]]> = samples.iter().map(|t| t.as_ref()).collect();
        let vector_refs: Vec<&[[f32; 3]]> = vectors.iter().map(|t| t.as_ref()).collect();
        let basis = components::principal_components(
            &sample_refs,
            self.is_directional().then_some(&vector_refs[..]),
            count as usize,
        )
        .map_err(VolumeError::Malformed)?;
        let header = VolumeHeader {
            components: Some(ComponentCoordinates {
                count,
                coordinates: basis.coordinates,
            }),
            ..self.header.clone()
        };
        Self::with_vectors(header, basis.values, basis.vectors)
    }

    /// The components' coordinates, if the tables are a component basis.
    pub fn components(&self) -> Option<&ComponentCoordinates> {
        self.header.components.as_ref()
    }

    /// The same volume as the spherical harmonics of `order` over light directions
    /// (least-squares fit to the light samples, per cell and channel; vectors too).
    /// Needs geodesic light samples, at least `(order + 1)^2` of them, and a full table.
    pub fn to_harmonics(&self, order: u32) -> Result<Self, VolumeError> {
        self.refuse_adaptive()?;
        if !matches!(self.header.light_samples, LightSampleSet::Geodesic { .. }) || self.header.has_signed_tables() {
            return Err(VolumeError::Malformed(
                "harmonics are fitted to geodesic light samples (not to a symmetric set or to harmonics)".into(),
            ));
        }
        if self.is_multiresolution() {
            return Err(VolumeError::Malformed("harmonics of multi-resolution bricks".into()));
        }
        if !(1..=harmonics::MAX_ORDER).contains(&order) {
            return Err(VolumeError::Malformed(format!("harmonics of order {order} (1 to 15)")));
        }
        let directions = self.header.light_samples.directions();
        let projection = harmonics::projection(order, &directions).map_err(VolumeError::Malformed)?;
        let fit = |tables: Vec<Cow<'_, [[f32; 3]]>>| -> Vec<[f32; 3]> {
            let cells = self.layout.cell_count();
            let (count, samples) = (harmonics::coefficient_count(order), tables.len());
            // Coefficient-major output, computed a block of cells at a time.
            let blocks: Vec<Vec<[f32; 3]>> = (0..cells.div_ceil(256))
                .into_par_iter()
                .map(|block| {
                    let range = block * 256..((block + 1) * 256).min(cells);
                    let mut out = vec![[0.0f32; 3]; count * range.len()];
                    for (s, table) in tables.iter().enumerate() {
                        let cells = &table[range.clone()];
                        for k in 0..count {
                            let p = projection[k * samples + s];
                            let row = &mut out[k * range.len()..(k + 1) * range.len()];
                            for (o, v) in row.iter_mut().zip(cells) {
                                o[0] += p * v[0];
                                o[1] += p * v[1];
                                o[2] += p * v[2];
                            }
                        }
                    }
                    out
                })
                .collect();
            let mut values = vec![[0.0f32; 3]; count * cells];
            for (block, out) in blocks.iter().enumerate() {
                let width = out.len() / count;
                for k in 0..count {
                    let start = k * cells + block * 256;
                    values[start..start + width].copy_from_slice(&out[k * width..(k + 1) * width]);
                }
            }
            values
        };
        let values = fit((0..self.sample_count()).map(|s| self.sample_values(s)).collect());
        let vectors = if self.is_directional() {
            fit((0..self.sample_count())
                .filter_map(|s| self.sample_vectors(s))
                .collect())
        } else {
            Vec::new()
        };
        let header = VolumeHeader {
            harmonics: Some(order),
            ..self.header.clone()
        };
        Self::with_vectors(header, values, vectors)
    }

    /// The same volume with each light sample's values on each shell as their spherical
    /// harmonics of `order` over the shell's directions (the paper's SH per shell per
    /// light sample; vectors too). Needs a full table of a shell layout with at least
    /// `(order + 1)^2` directions per shell.
    pub fn to_shell_harmonics(&self, order: u32) -> Result<Self, VolumeError> {
        self.refuse_adaptive()?;
        let VolumeLayout::Shells(shells) = &self.layout else {
            return Err(VolumeError::Malformed("shell harmonics need a shell layout".into()));
        };
        if self.header.has_signed_tables() || self.is_multiresolution() {
            return Err(VolumeError::Malformed(
                "shell harmonics are fitted to a full table of light samples".into(),
            ));
        }
        let tables = |vectors: bool| -> Vec<Cow<'_, [[f32; 3]]>> {
            (0..self.sample_count())
                .filter_map(|s| {
                    if vectors {
                        self.sample_vectors(s)
                    } else {
                        Some(self.sample_values(s))
                    }
                })
                .collect()
        };
        let fit = |tables: &[Cow<'_, [[f32; 3]]>]| {
            shell_harmonics::fit(order, shells, tables).map_err(VolumeError::Malformed)
        };
        let values = fit(&tables(false))?;
        let vectors = fit(&tables(true))?;
        let header = VolumeHeader {
            shell_harmonics: Some(order),
            ..self.header.clone()
        };
        Self::with_vectors(header, values, vectors)
    }

    /// The shell harmonics' order, if the tables hold them.
    pub fn shell_harmonics_order(&self) -> Option<u32> {
        self.header.shell_harmonics
    }

    /// The same volume in multi-resolution bricks that keep every cell within
    /// `tolerance` times its light sample's peak (grid volumes only), their cells in
    /// 8-bit codes for [`ValueEncoding::U8`] and in f32 otherwise.
    pub fn to_multiresolution(&self, tolerance: f32, encoding: ValueEncoding) -> Result<Self, VolumeError> {
        self.refuse_adaptive()?;
        let VolumeLayout::Grid(grid) = &self.layout else {
            return Err(VolumeError::Malformed(
                "multi-resolution bricks need a grid layout".into(),
            ));
        };
        if self.header.has_signed_tables() {
            return Err(VolumeError::Malformed(
                "multi-resolution bricks of harmonics or components".into(),
            ));
        }
        let resolution = grid.resolution;
        let eight_bit = encoding == ValueEncoding::U8;
        let (values, vectors): (Vec<SparseSample>, Vec<SparseSample>) = (0..self.sample_count())
            .map(|s| {
                let vectors = self.sample_vectors(s);
                let (values, vectors, _) = SparseSample::within_budget(
                    resolution,
                    &self.sample_values(s),
                    vectors.as_deref(),
                    tolerance,
                    None,
                    eight_bit,
                );
                (values, vectors.unwrap_or_default())
            })
            .unzip();
        let compress = |bricks: SparseBricks, signed: bool| if eight_bit { bricks.with_codes(signed) } else { bricks };
        let vectors = self
            .is_directional()
            .then(|| compress(SparseBricks::from_samples(resolution, tolerance, vectors), true));
        Self::from_sparse(
            self.header.clone(),
            compress(SparseBricks::from_samples(resolution, tolerance, values), false),
            vectors,
        )
    }

    /// A grid volume from its header and per-sample bricks of values and, for
    /// directional storage, of vectors (each kept within the tolerance of its own peak).
    pub(crate) fn from_sparse(
        header: VolumeHeader,
        bricks: SparseBricks,
        vectors: Option<SparseBricks>,
    ) -> Result<Self, VolumeError> {
        let fits = |b: &SparseBricks| matches!(header.layout, LayoutDescription::Grid { resolution, .. } if resolution == b.resolution());
        if !fits(&bricks) || !vectors.as_ref().is_none_or(fits) {
            return Err(VolumeError::Malformed("the sparse bricks do not fit the layout".into()));
        }
        let vectors = vectors.map_or(CellTable::F32(Vec::new()), CellTable::Bricks);
        Self::from_table(header, CellTable::Bricks(bricks), vectors)
    }

    /// A grid volume from its header and per-sample wavelets of values and, for
    /// directional storage, of vectors.
    pub(crate) fn from_wavelets(
        header: VolumeHeader,
        wavelets: Wavelets,
        vectors: Option<Wavelets>,
    ) -> Result<Self, VolumeError> {
        let fits = |w: &Wavelets| matches!(header.layout, LayoutDescription::Grid { resolution, .. } if resolution == w.resolution());
        if !fits(&wavelets) || !vectors.as_ref().is_none_or(fits) {
            return Err(VolumeError::Malformed("the wavelets do not fit the layout".into()));
        }
        let vectors = vectors.map_or(CellTable::F32(Vec::new()), CellTable::Wavelets);
        Self::from_table(header, CellTable::Wavelets(wavelets), vectors)
    }

    /// The same volume as interpolating wavelets that keep every cell within
    /// `tolerance` times its light sample's peak (grid volumes only).
    pub fn to_wavelets(&self, tolerance: f32) -> Result<Self, VolumeError> {
        self.refuse_adaptive()?;
        let VolumeLayout::Grid(grid) = &self.layout else {
            return Err(VolumeError::Malformed("wavelets need a grid layout".into()));
        };
        if self.header.has_signed_tables() || self.is_multiresolution() {
            return Err(VolumeError::Malformed(
                "wavelets are made of a full table of light samples".into(),
            ));
        }
        let resolution = grid.resolution;
        let (values, vectors): (Vec<WaveletSample>, Vec<WaveletSample>) = (0..self.sample_count())
            .map(|s| {
                let vectors = self.sample_vectors(s);
                let (values, vectors, _) = WaveletSample::within_budget(
                    resolution,
                    &self.sample_values(s),
                    vectors.as_deref(),
                    tolerance,
                    None,
                );
                (values, vectors.unwrap_or_default())
            })
            .unzip();
        let vectors = self
            .is_directional()
            .then(|| Wavelets::from_samples(resolution, tolerance, vectors));
        Self::from_wavelets(
            self.header.clone(),
            Wavelets::from_samples(resolution, tolerance, values),
            vectors,
        )
    }

    /// Refuses a conversion of an adaptive volume, which keeps no tables to convert.
    fn refuse_adaptive(&self) -> Result<(), VolumeError> {
        match self.adaptive {
            Some(_) => Err(VolumeError::Malformed(
                "an adaptive volume is already multi-resolution: bake another layout to convert it".into(),
            )),
            None => Ok(()),
        }
    }

    /// Whether the values are kept as multi-resolution bricks or wavelets.
    pub fn is_multiresolution(&self) -> bool {
        matches!(self.values, CellTable::Bricks(_) | CellTable::Wavelets(_))
    }

    /// Whether the values are kept as interpolating wavelets.
    pub fn is_wavelets(&self) -> bool {
        matches!(self.values, CellTable::Wavelets(_))
    }

    /// The tolerance multi-resolution bricks keep (a fraction of each light sample's
    /// peak; a budgeted bake's largest), or `None` for a full table.
    pub fn multiresolution_tolerance(&self) -> Option<f32> {
        match &self.values {
            CellTable::Bricks(bricks) => Some(bricks.tolerance()),
            CellTable::Wavelets(wavelets) => Some(wavelets.tolerance()),
            _ => None,
        }
    }

    /// Appends the sparse-brick data section.
    fn push_bricks(out: &mut Vec<u8>, bricks: &SparseBricks) {
        let BrickParts {
            regions,
            slots,
            nodes,
            peaks,
            full,
        } = bricks.parts();
        out.extend_from_slice(&bricks.tolerance().to_le_bytes());
        out.extend_from_slice(&((slots.len() / 64) as u32).to_le_bytes());
        out.extend_from_slice(&(bricks.full_brick_count() as u32).to_le_bytes());
        out.extend_from_slice(&(nodes.len() as u32).to_le_bytes());
        for entry in regions.iter().chain(&slots).chain(&nodes) {
            out.extend_from_slice(&entry.to_le_bytes());
        }
        for peak in &peaks {
            out.extend_from_slice(&peak.to_le_bytes());
        }
        match &full {
            BrickCells::F32(cells) => push_values(out, cells, None),
            BrickCells::Codes { peaks, codes, .. } => {
                for peak in peaks {
                    out.extend_from_slice(&peak.to_le_bytes());
                }
                out.extend(codes.iter().flatten());
            }
        }
    }

    /// Reads the sparse-brick data section of `samples` light samples.
    /// `codes`: the full bricks hold 8-bit codes (`signed` ones for vectors).
    fn read_bricks(
        reader: &mut Reader,
        header: &VolumeHeader,
        samples: u64,
        codes: Option<bool>,
    ) -> Result<SparseBricks, VolumeError> {
        let LayoutDescription::Grid { resolution, .. } = header.layout else {
            return Err(VolumeError::Malformed("sparse bricks in a shell volume".into()));
        };
        if !(2..=MAX_BRICK_RESOLUTION).contains(&resolution) {
            return Err(VolumeError::Malformed(format!("bad grid {resolution} cells")));
        }
        let tolerance = f32::from_le_bytes(reader.take(4)?.try_into().unwrap_or_default());
        let blocks = u64::from(reader.u32()?);
        let full = u64::from(reader.u32()?);
        let node_codes = u64::from(reader.u32()?);
        let regions = samples.saturating_mul(SparseBricks::regions_per_sample(resolution) as u64);
        let slots = blocks.saturating_mul(64);
        let expected = regions
            .saturating_add(slots)
            .saturating_add(node_codes)
            .saturating_mul(4)
            .saturating_add(samples.saturating_mul(4))
            .saturating_add(full.saturating_mul(if codes.is_some() { 4 + 64 * 3 } else { 64 * 12 }));
        let left = (reader.bytes.len() - reader.at) as u64;
        if expected > MAX_DATA_BYTES || expected > left {
            return Err(VolumeError::Malformed(format!(
                "{regions} regions, {slots} slots and {full} bricks do not match the {left} data bytes"
            )));
        }
        let mut words = |count: u64| -> Result<Vec<u32>, VolumeError> {
            Ok(reader
                .take(count as usize * 4)?
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        };
        let (regions, slots) = (words(regions)?, words(slots)?);
        let nodes = words(node_codes)?;
        let peaks = reader
            .take(samples as usize * 4)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let full = match codes {
            None => BrickCells::F32(read_values(reader.take(full as usize * 64 * 12)?, 4, 1.0)),
            Some(signed) => BrickCells::Codes {
                peaks: reader
                    .take(full as usize * 4)?
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
                codes: reader
                    .take(full as usize * 64 * 3)?
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect(),
                signed,
            },
        };
        let parts = BrickParts {
            regions,
            slots,
            nodes,
            peaks,
            full,
        };
        SparseBricks::from_parts(resolution, tolerance, parts).map_err(VolumeError::Malformed)
    }

    /// Encodes the volume in the file format (multi-resolution volumes keep their
    /// bricks as they are in memory, whatever `encoding` says).
    pub fn encode(&self, encoding: ValueEncoding) -> Vec<u8> {
        // Signed vectors have no 8-bit form (the settings refuse it): keep them in f16.
        let encoding = match encoding {
            ValueEncoding::U8 if self.is_directional() || self.header.has_signed_tables() => ValueEncoding::F16,
            other => other,
        };
        let header = serde_json::to_vec(&self.header).unwrap_or_default();
        if let Some(grid) = &self.adaptive {
            let mut out = Vec::with_capacity(64 + header.len() + grid.memory_bytes());
            out.extend_from_slice(MAGIC);
            out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
            out.extend_from_slice(&(header.len() as u32).to_le_bytes());
            out.extend_from_slice(&header);
            out.extend_from_slice(&[11, 0, 0, 0]);
            out.extend_from_slice(&1.0f32.to_le_bytes());
            out.extend_from_slice(&(self.table_count() as u32).to_le_bytes());
            out.extend_from_slice(&(self.layout.cell_count() as u32).to_le_bytes());
            grid.push(&mut out);
            let checksum = blake3::hash(&out);
            out.extend_from_slice(checksum.as_bytes());
            return out;
        }
        if let CellTable::Wavelets(wavelets) = &self.values {
            let mut out = Vec::with_capacity(64 + header.len() + self.memory_bytes());
            out.extend_from_slice(MAGIC);
            out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
            out.extend_from_slice(&(header.len() as u32).to_le_bytes());
            out.extend_from_slice(&header);
            out.extend_from_slice(&[10, 0, 0, 0]);
            out.extend_from_slice(&1.0f32.to_le_bytes());
            out.extend_from_slice(&(self.table_count() as u32).to_le_bytes());
            out.extend_from_slice(&(self.layout.cell_count() as u32).to_le_bytes());
            wavelets.push(&mut out);
            if let CellTable::Wavelets(vectors) = &self.vectors {
                vectors.push(&mut out);
            }
            let checksum = blake3::hash(&out);
            out.extend_from_slice(checksum.as_bytes());
            return out;
        }
        if let CellTable::Bricks(bricks) = &self.values {
            let mut out = Vec::with_capacity(64 + header.len() + bricks.memory_bytes());
            out.extend_from_slice(MAGIC);
            out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
            out.extend_from_slice(&(header.len() as u32).to_le_bytes());
            out.extend_from_slice(&header);
            let code = if bricks.has_codes() { 6 } else { 5 };
            out.extend_from_slice(&[code, 0, 0, 0]);
            out.extend_from_slice(&1.0f32.to_le_bytes());
            out.extend_from_slice(&(self.table_count() as u32).to_le_bytes());
            out.extend_from_slice(&(self.layout.cell_count() as u32).to_le_bytes());
            Self::push_bricks(&mut out, bricks);
            if let CellTable::Bricks(vectors) = &self.vectors {
                Self::push_bricks(&mut out, vectors);
            }
            let checksum = blake3::hash(&out);
            out.extend_from_slice(checksum.as_bytes());
            return out;
        }
        let [values, vectors] = self.stored_tables();
        let max = values.iter().flatten().fold(0.0f32, |m, &v| m.max(v.abs()));
        // Keep f16 values below 60000 (its largest finite value is 65504).
        let scale = match encoding {
            ValueEncoding::F16 if max > 0.0 => max / 60_000.0,
            _ => 1.0,
        };
        let mut out = Vec::with_capacity(64 + header.len() + values.len() * 12);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        let code = match encoding {
            ValueEncoding::F32 => 0,
            ValueEncoding::F16 => 1,
            ValueEncoding::U8 => 2,
        };
        out.extend_from_slice(&[code, 0, 0, 0]);
        out.extend_from_slice(&scale.to_le_bytes());
        out.extend_from_slice(&(self.table_count() as u32).to_le_bytes());
        out.extend_from_slice(&(self.stored_cells() as u32).to_le_bytes());
        if encoding == ValueEncoding::U8 {
            push_companded(&mut out, &values, self.layout.cell_count());
        } else {
            push_values(&mut out, &values, (encoding == ValueEncoding::F16).then_some(scale));
        }
        if self.is_directional() {
            let max = vectors.iter().flatten().fold(0.0f32, |m, &v| m.max(v.abs()));
            let vector_scale = match encoding {
                ValueEncoding::F16 if max > 0.0 => max / 60_000.0,
                _ => 1.0,
            };
            out.extend_from_slice(&vector_scale.to_le_bytes());
            push_values(
                &mut out,
                &vectors,
                (encoding == ValueEncoding::F16).then_some(vector_scale),
            );
        }
        let checksum = blake3::hash(&out);
        out.extend_from_slice(checksum.as_bytes());
        out
    }

    /// Decodes and verifies a volume file.
    pub fn decode(bytes: &[u8]) -> Result<Self, VolumeError> {
        if bytes.len() < MAGIC.len() + 4 + 32 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(VolumeError::Malformed("missing the CAUSTVOL magic".into()));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != FORMAT_VERSION {
            return Err(VolumeError::StaleVersion { found: version });
        }
        let (body, checksum) = bytes.split_at(bytes.len() - 32);
        if blake3::hash(body).as_bytes() != checksum {
            return Err(VolumeError::Corrupt);
        }
        let mut reader = Reader { bytes: body, at: 12 };
        let header_length = reader.u32()? as usize;
        let header: VolumeHeader = serde_json::from_slice(reader.take(header_length)?)
            .map_err(|e| VolumeError::Malformed(format!("header: {e}")))?;
        let encoding = reader.take(4)?[0];
        let scale = f32::from_le_bytes(reader.take(4)?.try_into().unwrap_or_default());
        let samples = reader.u32()? as u64;
        let cells = reader.u32()? as u64;
        if encoding == 3 || encoding == 4 {
            return Err(VolumeError::Malformed(
                "multi-resolution bricks of an earlier layout (constant blocks, before nodes): re-bake".into(),
            ));
        }
        if (7..=9).contains(&encoding) {
            return Err(VolumeError::Malformed(
                "wavelets of an earlier layout (before the coarser lattices coded the light's local average): re-bake"
                    .into(),
            ));
        }
        if encoding == 11 {
            let Some(shape) = header.layout.adaptive_shape() else {
                return Err(VolumeError::Malformed(
                    "adaptive samples in a volume of another layout".into(),
                ));
            };
            if samples != header.light_samples.len() as u64 || cells != shape.coarse_cells() as u64 {
                return Err(VolumeError::Malformed(format!(
                    "{samples} samples of {cells} coarse cells do not match the header"
                )));
            }
            let grid =
                AdaptiveGrid::read(&body[reader.at..], shape, samples as usize).map_err(VolumeError::Malformed)?;
            return Self::from_adaptive(header, grid);
        }
        if header.layout.adaptive_shape().is_some() {
            return Err(VolumeError::Malformed(format!(
                "an adaptive layout with data of encoding {encoding}"
            )));
        }
        if encoding == 10 {
            let LayoutDescription::Grid { resolution, .. } = header.layout else {
                return Err(VolumeError::Malformed("wavelets in a shell volume".into()));
            };
            let mut section = || {
                let (wavelets, read) =
                    Wavelets::read(&body[reader.at..], resolution, samples as usize).map_err(VolumeError::Malformed)?;
                reader.at += read;
                Ok::<_, VolumeError>(wavelets)
            };
            let wavelets = section()?;
            let vectors = if header.quantity == DepositQuantity::Directional {
                Some(section()?)
            } else {
                None
            };
            if wavelets.cell_count() as u64 != samples.saturating_mul(cells) || reader.at != body.len() {
                return Err(VolumeError::Malformed(format!(
                    "{samples} samples of {cells} cells do not match the wavelets"
                )));
            }
            return Self::from_wavelets(header, wavelets, vectors);
        }
        if encoding == 5 || encoding == 6 {
            let codes = encoding == 6;
            let bricks = Self::read_bricks(&mut reader, &header, samples, codes.then_some(false))?;
            let vectors = if header.quantity == DepositQuantity::Directional {
                Some(Self::read_bricks(&mut reader, &header, samples, codes.then_some(true))?)
            } else {
                None
            };
            if bricks.cell_count() as u64 != samples.saturating_mul(cells) || reader.at != body.len() {
                return Err(VolumeError::Malformed(format!(
                    "{samples} samples of {cells} cells do not match the bricks"
                )));
            }
            return Self::from_sparse(header, bricks, vectors);
        }
        let width: u64 = match encoding {
            0 => 4,
            1 => 2,
            2 => 1,
            other => return Err(VolumeError::Malformed(format!("unknown encoding {other}"))),
        };
        let directional = header.quantity == DepositQuantity::Directional;
        if header.has_signed_tables() && width == 1 {
            return Err(VolumeError::Malformed(
                "8-bit codes cannot hold signed harmonics or components".into(),
            ));
        }
        if directional && width == 1 {
            return Err(VolumeError::Malformed(
                "8-bit codes cannot hold directional vectors".into(),
            ));
        }
        let data_bytes = samples.saturating_mul(cells).saturating_mul(3 * width);
        // 8-bit codes follow one peak per light sample; directional storage adds a
        // scale and a vector table of the same size.
        let peak_bytes = if width == 1 { samples.saturating_mul(4) } else { 0 };
        let expected = if directional {
            data_bytes.saturating_mul(2).saturating_add(4)
        } else {
            data_bytes.saturating_add(peak_bytes)
        };
        if expected > MAX_DATA_BYTES || expected != (body.len() - reader.at) as u64 || !scale.is_finite() {
            return Err(VolumeError::Malformed(format!(
                "{samples} samples of {cells} cells do not match the {} data bytes",
                body.len() - reader.at
            )));
        }
        let values = if width == 1 {
            let peaks = reader.take(peak_bytes as usize)?;
            read_companded(peaks, reader.take(data_bytes as usize)?, cells as usize)?
        } else {
            CellTable::F32(read_values(reader.take(data_bytes as usize)?, width, scale))
        };
        let vectors = if directional {
            let vector_scale = f32::from_le_bytes(reader.take(4)?.try_into().unwrap_or_default());
            if !vector_scale.is_finite() {
                return Err(VolumeError::Malformed("the vector scale is not finite".into()));
            }
            CellTable::F32(read_values(reader.take(data_bytes as usize)?, width, vector_scale))
        } else {
            CellTable::F32(Vec::new())
        };
        Self::from_table(header, values, vectors)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::caustics::geodesic::GeodesicSphere;

    /// `bytes` (a volume file) with its body changed by `edit` under a valid checksum,
    /// so that decoding gets past the checksum to the check under test.
    fn forged(bytes: &[u8], edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
        let mut body = bytes[..bytes.len() - 32].to_vec();
        edit(&mut body);
        let checksum = blake3::hash(&body);
        body.extend_from_slice(checksum.as_bytes());
        body
    }

    fn small_volume() -> CausticVolume {
        let header = VolumeHeader {
            centre: [0.0, 1.0, 0.0],
            bounding_radius: 1.0,
            layout: LayoutDescription::Grid {
                resolution: 4,
                half_extent: 3.0,
            },
            light_samples: LightSampleSet::Axial { count: 2, axis: None },
            quantity: DepositQuantity::FacingCentre,
            photons_per_sample: 1000,
            max_bounces: 4,
            harmonics: None,
            components: None,
            shell_harmonics: None,
        };
        let values = (0..2 * 64).map(|i| [i as f32 * 0.5, 1e-3 * i as f32, 7.0]).collect();
        CausticVolume::new(header, values).expect("consistent")
    }

    #[test]
    fn bases_round_trip_and_bad_coordinates_are_refused() {
        // Two axial samples: one component besides the mean.
        let volume = small_volume();
        let basis = volume.to_components(1).expect("1 of 2 samples");
        assert_eq!(basis.table_count(), 2);
        for encoding in [ValueEncoding::F32, ValueEncoding::F16, ValueEncoding::U8] {
            let back = CausticVolume::decode(&basis.encode(encoding)).expect("decodes");
            assert_eq!(
                back.components(),
                basis.components(),
                "{encoding:?} (8-bit is kept in f16)"
            );
        }
        assert!(volume.to_components(2).is_err(), "2 components of 2 samples");
        assert!(basis.to_components(1).is_err(), "components of components");
        assert!(volume.to_harmonics(1).is_err(), "harmonics need geodesic samples");
        let mut header = basis.header().clone();
        if let Some(components) = &mut header.components {
            components.coordinates.pop();
        }
        let error = CausticVolume::new(header, basis.sample_values(0).repeat(2)).expect_err("a coordinate short");
        assert!(error.to_string().contains("coordinates"), "{error}");
        let mut bytes = basis.encode(ValueEncoding::F32);
        bytes.truncate(bytes.len() - 40);
        assert!(CausticVolume::decode(&bytes).is_err(), "truncated");
    }

    #[test]
    fn round_trips_in_both_encodings() {
        let volume = small_volume();
        let exact = CausticVolume::decode(&volume.encode(ValueEncoding::F32)).expect("f32 decodes");
        assert_eq!(exact.values, volume.values);
        assert_eq!(exact.header, volume.header);
        let compact = CausticVolume::decode(&volume.encode(ValueEncoding::F16)).expect("f16 decodes");
        let (ours, theirs) = (compact.sample_values(0), volume.sample_values(0));
        for (a, b) in ours.iter().flatten().zip(theirs.iter().flatten()) {
            assert!((a - b).abs() <= 1e-3 * b.abs() + 1e-6, "f16 error: {a} vs {b}");
        }
    }

    #[test]
    fn eight_bit_codes_stay_within_their_stated_error() {
        let volume = small_volume();
        let bytes = volume.encode(ValueEncoding::U8);
        assert!(
            bytes.len() < volume.encode(ValueEncoding::F16).len(),
            "8-bit files are smaller"
        );
        let back = CausticVolume::decode(&bytes).expect("u8 decodes");
        let cells = volume.layout().cell_count();
        for s in 0..volume.sample_count() {
            let original = volume.sample_values(s);
            let peak = original.iter().flatten().fold(0.0f32, |m, &v| m.max(v));
            for (a, b) in back.sample_values(s).iter().flatten().zip(original.iter().flatten()) {
                let bound = peak * (2.0 * (b / peak).sqrt() + 1.0 / 510.0) / 510.0 + 1e-6;
                assert!((a - b).abs() <= bound, "{a} vs {b} (bound {bound})");
            }
            assert_eq!(back.sample_values(s).len(), cells);
        }
        let mut truncated = bytes.clone();
        truncated.truncate(bytes.len() - 40);
        assert!(CausticVolume::decode(&truncated).is_err());
        // The codes stay codes in memory: a quarter of the f32 table plus the peaks,
        // read back exactly as their decoded floats, and written back unchanged.
        let samples = volume.sample_count();
        assert_eq!(back.memory_bytes(), samples * cells * 3 + samples * 4);
        assert_eq!(volume.memory_bytes(), samples * cells * 12);
        let decoded = CausticVolume::new(
            back.header().clone(),
            (0..samples).flat_map(|s| back.sample_values(s).into_owned()).collect(),
        )
        .expect("consistent");
        for i in 0..50 {
            let point = Vec3A::new(0.1 * i as f32 - 2.4, 1.0 + 0.03 * i as f32, 0.7);
            for s in 0..samples {
                let (a, b) = (back.value_at(s, point), decoded.value_at(s, point));
                assert!(
                    a.zip(b)
                        .is_none_or(|(a, b)| (a - b).abs().max_element() <= 1e-6 * b.max_element().max(1.0)),
                    "{a:?} vs {b:?}"
                );
                assert_eq!(a.is_some(), b.is_some());
            }
        }
        assert_eq!(
            back.encode(ValueEncoding::U8),
            bytes,
            "8-bit volumes re-encode unchanged"
        );
    }

    #[test]
    fn multiresolution_bricks_round_trip_and_bad_bricks_are_refused() {
        let volume = small_volume();
        let bricks = volume
            .to_multiresolution(0.01, ValueEncoding::F32)
            .expect("a grid volume");
        assert!(bricks.is_multiresolution());
        let bytes = bricks.encode(ValueEncoding::F16);
        let back = CausticVolume::decode(&bytes).expect("bricks decode");
        assert_eq!(back.values, bricks.values);
        assert_eq!(back.header, bricks.header);
        for cut in [bytes.len() - 33, bytes.len() - 40, bytes.len() / 2] {
            assert!(CausticVolume::decode(&bytes[..cut]).is_err(), "truncated at {cut}");
        }
        let mut flipped = bytes.clone();
        flipped[bytes.len() - 50] ^= 1;
        assert_eq!(CausticVolume::decode(&flipped).err(), Some(VolumeError::Corrupt));
        // A slot naming a brick that is not stored, under a valid checksum.
        let CellTable::Bricks(table) = &bricks.values else {
            unreachable!("converted to bricks")
        };
        let parts = table.parts();
        let data = 16
            + (parts.regions.len() + parts.slots.len() + parts.nodes.len() + parts.peaks.len()) * 4
            + parts.full.len() * 12;
        let dangling = forged(&bytes, |body| {
            let first_region = body.len() - data + 16;
            body[first_region..first_region + 4].copy_from_slice(&7u32.to_le_bytes());
        });
        let error = CausticVolume::decode(&dangling).expect_err("a dangling region");
        assert!(error.to_string().contains("names no stored block"), "{error}");
        // Bricks are blocks of grid cells: shells have none.
        let shells = VolumeHeader {
            layout: LayoutDescription::Shells {
                radii: vec![1.0, 2.0],
                direction_level: 0,
            },
            ..volume.header().clone()
        };
        let shell_volume = CausticVolume::new(shells, vec![[1.0; 3]; 2 * 24]).expect("consistent");
        assert!(shell_volume.to_multiresolution(0.01, ValueEncoding::F32).is_err());
    }

    #[test]
    fn wavelets_round_trip_keep_the_tolerance_and_bad_lattices_are_refused() {
        let plain = small_volume();
        let header = VolumeHeader {
            quantity: DepositQuantity::Directional,
            ..plain.header().clone()
        };
        let values = plain.values.range(0, plain.values.cell_count()).into_owned();
        let vectors: Vec<[f32; 3]> = (0..values.len()).map(|i| [-(i as f32), 0.5, 1e-3 * i as f32]).collect();
        let directional = CausticVolume::with_vectors(header, values.clone(), vectors.clone()).expect("consistent");
        for volume in [&plain, &directional] {
            let wavelets = volume.to_wavelets(0.001).expect("a grid volume");
            assert!(wavelets.is_wavelets() && wavelets.is_multiresolution());
            assert_eq!(wavelets.multiresolution_tolerance(), Some(0.001));
            let bytes = wavelets.encode(ValueEncoding::F16);
            let back = CausticVolume::decode(&bytes).expect("wavelets decode");
            assert_eq!(back.values, wavelets.values);
            assert_eq!(back.vectors, wavelets.vectors);
            assert_eq!(back.encode(ValueEncoding::F32), bytes, "wavelets re-encode unchanged");
            for s in 0..volume.sample_count() {
                let original = volume.sample_values(s);
                let peak = original.iter().flatten().fold(0.0f32, |m, &v| m.max(v.abs()));
                // The wavelets keep the transforms within the tolerance of the peak's
                // (see wavelets.rs).
                let faint = super::super::wavelets::FAINT_FRACTION * peak;
                let range = (peak + faint).sqrt() - faint.sqrt();
                for (a, b) in back.sample_values(s).iter().flatten().zip(original.iter().flatten()) {
                    let bound =
                        2.0 * (b.abs() + faint).sqrt() * (0.001 + 1e-6) * range + (0.001 * range).powi(2) + 1e-5;
                    assert!((a - b).abs() <= bound, "{a} vs {b}");
                }
            }
            assert_eq!(back.is_directional(), volume.is_directional());
            for cut in [bytes.len() - 33, bytes.len() - 40, bytes.len() / 2] {
                assert!(CausticVolume::decode(&bytes[..cut]).is_err(), "truncated at {cut}");
            }
            assert!(wavelets.to_wavelets(0.001).is_err(), "wavelets of wavelets");
            assert!(wavelets.to_harmonics(1).is_err());
        }
        // A tolerance above 0.5 under a valid checksum.
        let bytes = plain.to_wavelets(0.001).expect("a grid").encode(ValueEncoding::F32);
        let header_length = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
        let tolerance_at = 16 + header_length + 4 + 4 + 8;
        let loose = forged(&bytes, |body| {
            body[tolerance_at..tolerance_at + 4].copy_from_slice(&0.75f32.to_le_bytes());
        });
        let error = CausticVolume::decode(&loose).expect_err("a bad tolerance");
        assert!(error.to_string().contains("tolerance"), "{error}");
        // The wavelets of the light itself (encoding 7), of its square root (8) and of
        // the transform's cells (9).
        for earlier in [7, 8, 9] {
            let stale = forged(&bytes, |body| body[16 + header_length] = earlier);
            let error = CausticVolume::decode(&stale).expect_err("stale wavelets");
            assert!(error.to_string().contains("earlier layout"), "{error}");
        }
        let shells = VolumeHeader {
            layout: LayoutDescription::Shells {
                radii: vec![1.0, 2.0],
                direction_level: 0,
            },
            ..plain.header().clone()
        };
        let shell_volume = CausticVolume::new(shells, vec![[1.0; 3]; 2 * 24]).expect("consistent");
        assert!(shell_volume.to_wavelets(0.01).is_err());
    }

    #[test]
    fn directional_volumes_round_trip_and_need_their_vectors() {
        let plain = small_volume();
        let header = VolumeHeader {
            quantity: DepositQuantity::Directional,
            ..plain.header().clone()
        };
        let values = plain.values.range(0, plain.values.cell_count()).into_owned();
        let vectors: Vec<[f32; 3]> = (0..values.len()).map(|i| [-(i as f32), 0.5, 1e-3 * i as f32]).collect();
        assert!(
            CausticVolume::new(header.clone(), values.clone()).is_err(),
            "vectors are required"
        );
        assert!(CausticVolume::with_vectors(plain.header().clone(), values.clone(), vectors.clone()).is_err());
        let volume = CausticVolume::with_vectors(header, values, vectors.clone()).expect("consistent");
        // As bricks, the vectors get bricks of their own; as 8-bit bricks, signed codes.
        let bricks = volume
            .to_multiresolution(0.0, ValueEncoding::F32)
            .expect("a grid volume");
        let back = CausticVolume::decode(&bricks.encode(ValueEncoding::F32)).expect("decodes");
        assert!(back.is_directional() && back.is_multiresolution());
        assert_eq!(back.sample_vectors(1), volume.sample_vectors(1));
        assert_eq!(back.sample_values(1), volume.sample_values(1));
        let coded = volume
            .to_multiresolution(0.0, ValueEncoding::U8)
            .expect("a grid volume");
        let bytes = coded.encode(ValueEncoding::F32);
        let back = CausticVolume::decode(&bytes).expect("decodes");
        assert_eq!(
            back.encode(ValueEncoding::F16),
            bytes,
            "8-bit bricks re-encode unchanged"
        );
        assert!(back.memory_bytes() < bricks.memory_bytes());
        let peak = vectors.iter().flatten().fold(0.0f32, |m, &v| m.max(v.abs()));
        for (a, b) in back
            .sample_vectors(1)
            .expect("directional")
            .iter()
            .flatten()
            .zip(volume.sample_vectors(1).expect("directional").iter().flatten())
        {
            let rounding = peak * ((b.abs() / peak).sqrt() / 127.0 + 0.5 / (127.0 * 127.0));
            assert!((a - b).abs() <= rounding, "{a} vs {b}");
            assert!(a * b >= 0.0, "{a} vs {b}");
        }
        assert!(CausticVolume::decode(&bytes[..bytes.len() - 40]).is_err(), "truncated");
        for encoding in [ValueEncoding::F32, ValueEncoding::F16] {
            let bytes = volume.encode(encoding);
            let back = CausticVolume::decode(&bytes).expect("decodes");
            assert!(back.is_directional());
            let back_vectors = back.sample_vectors(0).expect("directional").into_owned();
            assert_eq!(back_vectors.len(), back.layout().cell_count());
            for (a, b) in back_vectors.iter().flatten().zip(vectors.iter().flatten()) {
                assert!((a - b).abs() <= 1e-3 * b.abs() + 1e-6 * 127.0, "{a} vs {b}");
            }
            assert!(CausticVolume::decode(&bytes[..bytes.len() - 40]).is_err(), "truncated");
        }
    }

    #[test]
    fn shell_harmonics_round_trip_and_refuse_what_they_cannot_fit() {
        // Two directional light samples on 3 shells of 162 directions, values smooth
        // over the directions (order 2), so order 5 holds them.
        let layout = LayoutDescription::Shells {
            radii: vec![0.5, 1.0, 2.0],
            direction_level: 2,
        };
        let header = VolumeHeader {
            layout: layout.clone(),
            quantity: DepositQuantity::Directional,
            ..small_volume().header().clone()
        };
        let directions = GeodesicSphere::new(2).vertices().to_vec();
        let field = |scale: f32| -> Vec<[f32; 3]> {
            (0..2 * 3)
                .flat_map(|table_shell| {
                    let directions = &directions;
                    (0..directions.len()).map(move |v| {
                        let d = directions[v];
                        let x = scale * (1.0 + table_shell as f32) * (2.0 + d.x + 0.5 * d.y * d.z);
                        [x, 0.5 * x, x - d.y]
                    })
                })
                .collect()
        };
        let volume = CausticVolume::with_vectors(header, field(1.0), field(-0.1)).expect("consistent");
        let fitted = volume.to_shell_harmonics(5).expect("a shell volume");
        assert_eq!(fitted.shell_harmonics_order(), Some(5));
        assert_eq!(fitted.bytes_per_sample(ValueEncoding::F32), 3 * 36 * 12 * 2);
        let basis = 162 * 36 * 4;
        assert_eq!(fitted.memory_bytes(), 2 * 3 * 36 * 12 * 2 + basis);
        for sample in 0..2 {
            for (a, b) in fitted
                .sample_values(sample)
                .iter()
                .zip(volume.sample_values(sample).iter())
            {
                assert!(
                    (Vec3::from(*a) - Vec3::from(*b)).abs().max_element() < 1e-3,
                    "{a:?} vs {b:?}"
                );
            }
        }
        for encoding in [ValueEncoding::F32, ValueEncoding::F16, ValueEncoding::U8] {
            let bytes = fitted.encode(encoding);
            let back = CausticVolume::decode(&bytes).expect("decodes");
            assert_eq!(back.shell_harmonics_order(), Some(5), "{encoding:?}");
            let (a, b) = (
                back.sample_vectors(1).expect("directional"),
                fitted.sample_vectors(1).expect("directional"),
            );
            for (a, b) in a.iter().flatten().zip(b.iter().flatten()) {
                assert!((a - b).abs() <= 1e-3 * b.abs().max(1.0), "{encoding:?}: {a} vs {b}");
            }
            assert!(CausticVolume::decode(&bytes[..bytes.len() - 40]).is_err(), "truncated");
        }
        // Coefficients of another order than the header's are refused.
        let mut header = fitted.header().clone();
        header.shell_harmonics = Some(4);
        let [values, vectors] = fitted.stored_tables();
        let error =
            CausticVolume::with_vectors(header, values.into_owned(), vectors.into_owned()).expect_err("order 4");
        assert!(error.to_string().contains("whole tables"), "{error}");
        assert!(fitted.to_shell_harmonics(5).is_err(), "harmonics of harmonics");
        assert!(fitted.to_components(1).is_err(), "components of harmonics");
        assert!(
            volume.to_shell_harmonics(12).is_err(),
            "162 directions hold order 11 at most"
        );
        assert!(small_volume().to_shell_harmonics(2).is_err(), "a grid has no shells");
    }

    #[test]
    fn corruption_truncation_and_other_versions_are_refused() {
        let bytes = small_volume().encode(ValueEncoding::F16);
        for position in [20, bytes.len() / 2, bytes.len() - 40] {
            let mut flipped = bytes.clone();
            flipped[position] ^= 0x10;
            assert_eq!(
                CausticVolume::decode(&flipped).err(),
                Some(VolumeError::Corrupt),
                "flip at {position}"
            );
        }
        for cut in [0, 7, 11, 40, bytes.len() - 1] {
            assert!(CausticVolume::decode(&bytes[..cut]).is_err(), "truncated at {cut}");
        }
        let mut old = bytes.clone();
        old[8..12].copy_from_slice(&0u32.to_le_bytes());
        assert_eq!(
            CausticVolume::decode(&old).err(),
            Some(VolumeError::StaleVersion { found: 0 })
        );
    }
}
