//! Bake settings: what a caustic volume samples and how hard the bake works. Read from
//! a TOML sidecar next to the model (`bunny.glb.bake.toml`), with defaults for every
//! field and a validation that names the valid range of anything out of it.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::adaptive::{MAX_FINEST_CELLS, MAX_LEVELS};
use super::geodesic::{GeodesicSphere, MAX_GEODESIC_LEVEL};
use super::light_samples::{LightSampleSet, SamplePlacement};
use super::sparse_bricks::MAX_BRICK_RESOLUTION;
use super::symmetry::{Symmetry, detect_symmetry};
use crate::geometry::Mesh;

/// How the volume's cells are laid out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LayoutSettings {
    /// `resolution^3` cells over `[-R, R]^3`.
    Grid {
        /// Cells per axis, 2 to 256.
        resolution: u32,
    },
    /// `count` shells of `10 * 4^direction_level + 2` directions each.
    Shells {
        /// Number of shells, 2 to 512.
        count: u32,
        /// Geodesic level of each shell's directions, 0 to 6.
        direction_level: u32,
        /// Explicit radii as fractions of R (increasing, last 1); when absent they are
        /// placed by a coarse pre-pass, denser where the caustic changes fastest.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radii: Option<Vec<f32>>,
    },
    /// A coarse grid over `[-R, R]^3` whose cells are split into bricks, level by level,
    /// where each light sample's pilot bake finds the caustic least smooth
    /// (`adaptive/`). Directional storage only; 16-bit floats at level 0, 8-bit codes
    /// in the bricks.
    Adaptive {
        /// Level-0 cells per axis, at least 2.
        coarse_resolution: u32,
        /// Cells per axis of a brick, at least 2.
        refinement: u32,
        /// Levels of bricks, 0 to 3, with at most 1024 cells per axis at the finest.
        levels: u32,
        /// Memory per light sample (kB): cells are split, sharpest first, while the
        /// sample fits.
        max_kilobytes_per_sample: f32,
        /// How far a cell's light (per unit light irradiance) must differ from the mean
        /// of its two neighbours along some axis to be split, above 0.
        refine_above: f32,
    },
}

/// What each cell stores.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepositQuantity {
    /// The paper's quantity: irradiance on a virtual surface at the sample point facing
    /// the object's centre, `Phi l max(0, -w . N_fixed) / V`.
    FacingCentre,
    /// Fluence (scalar irradiance), `Phi l / V`, whatever the direction.
    Fluence,
    /// Beyond the paper: fluence plus the vector irradiance `sum Phi_lum l (-w) / V`
    /// (where the light comes from, luminance-weighted), so the lookup gives a receiver
    /// of normal `N` the irradiance `F max(0, N . m) / |F|` instead of assuming the light
    /// comes from the object's centre. Exact for a collimated beam; twice the storage.
    Directional,
}

/// How stored values are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueEncoding {
    /// 32-bit float per channel.
    F32,
    /// 16-bit float per channel, with a per-volume scale that keeps values in range.
    F16,
    /// 8 bits per channel, square-root companded against each light sample's peak
    /// (instead of the paper's fixed [0, 3]): the code `c` whose square is nearest to
    /// `255^2 v / peak` (rounding the square root would favour the upper code), so a
    /// value `v` comes back within `peak (2 sqrt(v / peak) + 1/510) / 510` (0.4% at
    /// the peak, 4% at a hundredth of it). Non-negative values only: not for
    /// directional storage, except in multi-resolution bricks, whose codes are against
    /// each brick's own peak and signed for the vectors (see `sparse_bricks.rs`).
    U8,
}

/// Multi-resolution storage of a grid volume (`sparse_bricks.rs`): regions of 16^3
/// cells and bricks of 4^3 where the light is smooth keep only their corner nodes, the
/// other bricks their cells.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultiresolutionSettings {
    /// Largest error of any cell, as a fraction of its light sample's brightest cell,
    /// 0 to 0.5 (0 keeps every brick that is not exactly constant).
    pub tolerance: f32,
    /// A memory budget per light sample (kB, in memory): a sample whose bricks do not
    /// fit at `tolerance` gets the smallest larger tolerance that fits (up to 0.5),
    /// so the bricks refine wherever the caustic varies most within the budget; blocks
    /// next to a full brick keep `tolerance`. A budget below what the regions' entries
    /// and nodes take (556 kB for the sphere asset's 512^3 directional bricks) is not met:
    /// the bake warns and keeps tolerance 0.5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_kilobytes_per_sample: Option<f32>,
}

/// Interpolating wavelets of a grid volume (`wavelets.rs`): per light sample, of the
/// light's generalised Anscombe transform (a square root in bright light, linear in
/// faint light), a root lattice of nodes every 64 cells and, on the
/// lattices every 32 to 1 cells, blocks of 4^3 surpluses over the coarser lattices'
/// interpolation where they exceed the tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveletSettings {
    /// Largest error of any cell's transform, as a fraction of the transform R of its
    /// light sample's brightest cell, 0 to 0.5 (light `v` is then within
    /// `2 sqrt(|v| + c) tolerance R + (tolerance R)^2`, `c = 1e-4 peak`).
    pub tolerance: f32,
    /// A memory budget per light sample (kB, in memory): a sample whose lattices do
    /// not fit at `tolerance` gets the smallest larger tolerance that fits (up to 0.5;
    /// the bake warns when even that does not fit); blocks next to a kept block keep
    /// `tolerance`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_kilobytes_per_sample: Option<f32>,
}

/// Everything that determines a baked volume (and so its cache key).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BakeSettings {
    /// Which light directions are baked; absent, chosen per mesh from its symmetry
    /// ([`BakeSettings::for_mesh`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light_samples: Option<LightSampleSet>,
    /// Cell layout.
    pub layout: LayoutSettings,
    /// R as a multiple of the object's bounding radius, above 1 and at most 20.
    pub radius_factor: f32,
    /// Photons shot per light sample, 1,000 to 1,000,000,000.
    pub photons_per_sample: u64,
    /// Longest specular chain followed per photon, 1 to 64.
    pub max_bounces: u32,
    /// What each cell stores.
    pub quantity: DepositQuantity,
    /// Value encoding.
    pub encoding: ValueEncoding,
    /// Radius of the photon disk as a fraction of the bounding radius, in (0, 1]:
    /// 1 lights the whole object; smaller values light only the rays near the centre
    /// line (paraxial rays), as optical checks do.
    pub aperture: f32,
    /// Keep a grid volume as multi-resolution bricks (absent: the full table).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub multiresolution: Option<MultiresolutionSettings>,
    /// Keep a grid volume as interpolating wavelets (absent: the full table).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wavelets: Option<WaveletSettings>,
    /// Keep the spherical harmonics fitted to the light samples instead of the samples
    /// (absent: the samples).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub harmonics: Option<HarmonicsSettings>,
    /// Keep the mean and principal components of the light samples instead of the
    /// samples (absent: the samples).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub components: Option<ComponentSettings>,
    /// Keep, per light sample and shell, the spherical harmonics fitted to the shell's
    /// values over its directions (the paper's SH per shell; shell layouts only; absent:
    /// the values).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shell_harmonics: Option<HarmonicsSettings>,
}

/// Principal components across light samples (`components.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComponentSettings {
    /// Components kept besides the mean, 1 to one less than the light samples.
    pub count: u32,
}

/// A spherical harmonic fit: over light directions (`harmonics.rs`: each cell keeps the
/// `(order + 1)^2` coefficients of the least-squares fit to its light samples), or over
/// each shell's directions (`shell_harmonics.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HarmonicsSettings {
    /// Highest band, 1 to 15 (5: 36 coefficients; 15: 256).
    pub order: u32,
}

/// The light samples of a mesh without a symmetry the bake can use.
pub const UNSYMMETRIC_SAMPLES: LightSampleSet = LightSampleSet::Geodesic {
    level: 2,
    placement: SamplePlacement::Vertices,
};

/// The memory one object's default adaptive volume may take (kB), its stored light
/// samples and the decoded ones of a frame together.
pub const OBJECT_KILOBYTES: f32 = 256_000.0;

/// Light samples a frame decodes per object under a sun without a cone: the three of
/// a geodesic blend.
const DECODED_SAMPLES_PER_FRAME: f32 = 3.0;

/// Bytes of a decoded adaptive light sample per stored byte (measured: 18.2 MB for a
/// sample stored in 1.5 MB; the decoded form keeps f32 cells with their borders).
const DECODED_PER_STORED_BYTE: f32 = 12.2;

/// Polar angles baked for a body of revolution when the sidecar gives no light samples.
pub const AXIAL_SAMPLES: u32 = 32;

impl Default for BakeSettings {
    fn default() -> Self {
        Self {
            light_samples: None,
            layout: LayoutSettings::Adaptive {
                coarse_resolution: 32,
                refinement: 4,
                levels: 2,
                max_kilobytes_per_sample: 1500.0,
                refine_above: 0.01,
            },
            radius_factor: 4.0,
            photons_per_sample: 250_000,
            max_bounces: 8,
            quantity: DepositQuantity::Directional,
            encoding: ValueEncoding::F16,
            aperture: 1.0,
            multiresolution: None,
            wavelets: None,
            harmonics: None,
            components: None,
            shell_harmonics: None,
        }
    }
}

/// A setting outside its valid range, or an unreadable sidecar.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// A value is out of range.
    #[error("bake setting {name} = {value} is out of range: {valid}")]
    OutOfRange {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: String,
        /// The valid range.
        valid: &'static str,
    },
    /// The sidecar could not be read or parsed.
    #[error("{path}: {message}")]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

fn check(
    ok: bool,
    name: &'static str,
    value: impl std::fmt::Display,
    valid: &'static str,
) -> Result<(), SettingsError> {
    if ok {
        Ok(())
    } else {
        Err(SettingsError::OutOfRange {
            name,
            value: value.to_string(),
            valid,
        })
    }
}

impl BakeSettings {
    /// Checks every value against its range.
    pub fn validate(&self) -> Result<(), SettingsError> {
        check(
            !(self.encoding == ValueEncoding::U8
                && self.quantity == DepositQuantity::Directional
                && self.multiresolution.is_none()),
            "encoding",
            "u8",
            "f32 or f16 for a full table with quantity = \"directional\" (its vectors are signed; \
             multi-resolution bricks have signed 8-bit codes)",
        )?;
        if let Some(multiresolution) = self.multiresolution {
            check(
                multiresolution.tolerance.is_finite() && (0.0..=0.5).contains(&multiresolution.tolerance),
                "multiresolution.tolerance",
                multiresolution.tolerance,
                "0 to 0.5 (a fraction of the light sample's peak)",
            )?;
            check(
                multiresolution
                    .max_kilobytes_per_sample
                    .is_none_or(|kb| kb.is_finite() && kb > 0.0),
                "multiresolution.max_kilobytes_per_sample",
                format!("{:?}", multiresolution.max_kilobytes_per_sample),
                "above 0",
            )?;
            check(
                matches!(self.layout, LayoutSettings::Grid { .. }),
                "multiresolution",
                "with shells",
                "only with layout kind = \"grid\" (bricks are blocks of grid cells)",
            )?;
        }
        if let Some(wavelets) = self.wavelets {
            check(
                wavelets.tolerance.is_finite() && (0.0..=0.5).contains(&wavelets.tolerance),
                "wavelets.tolerance",
                wavelets.tolerance,
                "0 to 0.5 (a fraction of the light sample's peak)",
            )?;
            check(
                wavelets
                    .max_kilobytes_per_sample
                    .is_none_or(|kb| kb.is_finite() && kb > 0.0),
                "wavelets.max_kilobytes_per_sample",
                format!("{:?}", wavelets.max_kilobytes_per_sample),
                "above 0",
            )?;
            check(
                matches!(self.layout, LayoutSettings::Grid { .. }),
                "wavelets",
                "with shells",
                "only with layout kind = \"grid\" (the lattices are of grid cells)",
            )?;
            check(
                self.multiresolution.is_none()
                    && self.harmonics.is_none()
                    && self.components.is_none()
                    && self.encoding != ValueEncoding::U8,
                "wavelets",
                "with [multiresolution], [harmonics], [components] or encoding = \"u8\"",
                "a grid of light samples (the wavelets hold their own 8- and 16-bit codes)",
            )?;
        }
        if let Some(harmonics) = self.harmonics {
            let order = harmonics.order;
            check(
                (1..=super::harmonics::MAX_ORDER).contains(&order),
                "harmonics.order",
                order,
                "1 to 15",
            )?;
            let needed = super::harmonics::coefficient_count(order);
            check(
                matches!(self.samples_without_symmetry(), LightSampleSet::Geodesic { .. })
                    && self.samples_without_symmetry().len() >= needed,
                "light_samples",
                format!("{:?}", self.samples_without_symmetry()),
                "geodesic, with at least (order + 1)^2 samples (level 2 has 162, level 3 has 642)",
            )?;
            check(
                self.multiresolution.is_none() && self.encoding != ValueEncoding::U8,
                "harmonics",
                "with [multiresolution] or encoding = \"u8\"",
                "a full f32 or f16 table (the coefficients are signed)",
            )?;
        }
        if let Some(components) = self.components {
            check(
                components.count >= 1 && (components.count as usize) < self.samples_without_symmetry().len(),
                "components.count",
                components.count,
                "1 to one less than the number of light samples",
            )?;
            check(
                self.samples_without_symmetry().len() <= super::components::MAX_SAMPLES,
                "components",
                self.samples_without_symmetry().len(),
                "at most 2562 light samples",
            )?;
            check(
                self.multiresolution.is_none() && self.harmonics.is_none() && self.encoding != ValueEncoding::U8,
                "components",
                "with [multiresolution], [harmonics] or encoding = \"u8\"",
                "a full f32 or f16 table of light samples (the components are signed)",
            )?;
        }
        if let Some(shell_harmonics) = self.shell_harmonics {
            let order = shell_harmonics.order;
            check(
                (1..=super::harmonics::MAX_ORDER).contains(&order),
                "shell_harmonics.order",
                order,
                "1 to 15",
            )?;
            let needed = super::harmonics::coefficient_count(order);
            let directions = match self.layout {
                LayoutSettings::Shells { direction_level, .. } => {
                    Some(GeodesicSphere::vertex_count(direction_level.min(MAX_GEODESIC_LEVEL)))
                }
                LayoutSettings::Grid { .. } | LayoutSettings::Adaptive { .. } => None,
            };
            check(
                directions.is_some_and(|d| d >= needed),
                "layout",
                format!("{:?}", self.layout),
                "shells with at least (order + 1)^2 directions each (direction level 2 has 162, 3 has 642)",
            )?;
            check(
                self.harmonics.is_none() && self.components.is_none() && self.encoding != ValueEncoding::U8,
                "shell_harmonics",
                "with [harmonics], [components] or encoding = \"u8\"",
                "a full f32 or f16 table of light samples (the coefficients are signed)",
            )?;
        }
        match self.samples_without_symmetry() {
            LightSampleSet::Geodesic { level, .. } => check(
                level <= MAX_GEODESIC_LEVEL,
                "light_samples.level",
                level,
                "0 to 6 (12 to 40962 vertices)",
            )?,
            LightSampleSet::Axial { count, axis } => {
                check((2..=4096).contains(&count), "light_samples.count", count, "2 to 4096")?;
                if let Some(axis) = axis {
                    let axis = glam::Vec3::from_array(axis);
                    check(
                        axis.is_finite() && axis.length() > 1e-6,
                        "light_samples.axis",
                        format!("{axis:?}"),
                        "a finite direction of non-zero length",
                    )?;
                }
            }
            LightSampleSet::Sphere => {}
        }
        if let LayoutSettings::Adaptive {
            coarse_resolution,
            refinement,
            levels,
            max_kilobytes_per_sample,
            refine_above,
        } = self.layout
        {
            check(
                coarse_resolution >= 2,
                "layout.coarse_resolution",
                coarse_resolution,
                "at least 2",
            )?;
            check(refinement >= 2, "layout.refinement", refinement, "at least 2")?;
            check(levels <= MAX_LEVELS, "layout.levels", levels, "0 to 3")?;
            let finest = u64::from(coarse_resolution) * u64::from(refinement).pow(levels);
            check(
                finest <= u64::from(MAX_FINEST_CELLS),
                "layout",
                format!("{coarse_resolution} cells split in {refinement}^3 down {levels} levels"),
                "at most 1024 cells per axis at the finest level (coarse_resolution * refinement^levels)",
            )?;
            check(
                max_kilobytes_per_sample.is_finite() && max_kilobytes_per_sample > 0.0,
                "layout.max_kilobytes_per_sample",
                max_kilobytes_per_sample,
                "above 0",
            )?;
            check(
                refine_above.is_finite() && refine_above > 0.0,
                "layout.refine_above",
                refine_above,
                "above 0",
            )?;
            check(
                self.quantity == DepositQuantity::Directional,
                "quantity",
                format!("{:?}", self.quantity),
                "\"directional\" with layout kind = \"adaptive\" (its cells keep fluence and vector)",
            )?;
            check(
                self.encoding == ValueEncoding::F16,
                "encoding",
                format!("{:?}", self.encoding),
                "\"f16\" with layout kind = \"adaptive\" (its cells are 16-bit floats)",
            )?;
            check(
                self.multiresolution.is_none()
                    && self.wavelets.is_none()
                    && self.harmonics.is_none()
                    && self.components.is_none()
                    && self.shell_harmonics.is_none(),
                "layout",
                "adaptive",
                "a grid or shells for [multiresolution], [wavelets], [harmonics], [components] or \
                 [shell_harmonics] (the adaptive grid is already multi-resolution)",
            )?;
        }
        match &self.layout {
            LayoutSettings::Adaptive { .. } => {}
            LayoutSettings::Grid { resolution } => check(
                (2..=256).contains(resolution)
                    || ((self.multiresolution.is_some() || self.wavelets.is_some())
                        && (2..=MAX_BRICK_RESOLUTION).contains(resolution)),
                "layout.resolution",
                resolution,
                "2 to 256 (to 512 with [multiresolution] or [wavelets]: the bake still holds one dense sample per thread)",
            )?,
            LayoutSettings::Shells {
                count,
                direction_level,
                radii,
            } => {
                check((2..=512).contains(count), "layout.count", count, "2 to 512")?;
                check(
                    *direction_level <= MAX_GEODESIC_LEVEL,
                    "layout.direction_level",
                    direction_level,
                    "0 to 6",
                )?;
                if let Some(radii) = radii {
                    let increasing = radii.windows(2).all(|w| w[1] > w[0]);
                    let ok = radii.len() == *count as usize
                        && increasing
                        && radii.first().is_some_and(|&r| r > 0.0)
                        && radii.last().is_some_and(|&r| (r - 1.0).abs() < 1e-6);
                    check(
                        ok,
                        "layout.radii",
                        format!("{radii:?}"),
                        "`count` increasing fractions of R in (0, 1], the last one 1",
                    )?;
                }
            }
        }
        check(
            self.radius_factor > 1.0 && self.radius_factor <= 20.0,
            "radius_factor",
            self.radius_factor,
            "above 1 and at most 20",
        )?;
        check(
            (1_000..=1_000_000_000).contains(&self.photons_per_sample),
            "photons_per_sample",
            self.photons_per_sample,
            "1000 to 1000000000",
        )?;
        check(
            (1..=64).contains(&self.max_bounces),
            "max_bounces",
            self.max_bounces,
            "1 to 64",
        )?;
        check(
            self.aperture > 0.0 && self.aperture <= 1.0,
            "aperture",
            self.aperture,
            "above 0 and at most 1",
        )
    }

    /// The light samples given, else those of a mesh without symmetry: the geodesic
    /// set of level 2 (162 directions).
    pub fn samples_without_symmetry(&self) -> LightSampleSet {
        self.light_samples.unwrap_or(UNSYMMETRIC_SAMPLES)
    }

    /// Whether a representation spans the light samples (harmonics over light
    /// directions, principal components), which needs the geodesic set.
    fn spans_samples(&self) -> bool {
        self.harmonics.is_some() || self.components.is_some()
    }

    /// The settings for `mesh`, with the light samples chosen from its symmetry when
    /// none are given (a sphere: one sample; a body of revolution: [`AXIAL_SAMPLES`]
    /// polar angles about its axis; anything else, or a representation that spans the
    /// samples: the geodesic set), and the symmetry found.
    pub fn for_mesh(&self, mesh: &Mesh) -> (Self, Symmetry) {
        let symmetry = detect_symmetry(mesh);
        let light_samples = self.light_samples.unwrap_or(match symmetry {
            _ if self.spans_samples() => UNSYMMETRIC_SAMPLES,
            Symmetry::Sphere => LightSampleSet::Sphere,
            Symmetry::Axial { axis } => LightSampleSet::Axial {
                count: AXIAL_SAMPLES,
                axis: (!symmetry.about_y()).then(|| axis.to_array()),
            },
            Symmetry::None => UNSYMMETRIC_SAMPLES,
        });
        let mut layout = self.layout.clone();
        if layout == Self::default().layout
            && let LayoutSettings::Adaptive {
                max_kilobytes_per_sample,
                ..
            } = &mut layout
        {
            // The default layout keeps the object within its memory budget, with the
            // samples a frame selects decoded.
            let shares = light_samples.len() as f32 + DECODED_SAMPLES_PER_FRAME * DECODED_PER_STORED_BYTE;
            *max_kilobytes_per_sample = max_kilobytes_per_sample.min(OBJECT_KILOBYTES / shares);
        }
        (
            Self {
                light_samples: Some(light_samples),
                layout,
                ..self.clone()
            },
            symmetry,
        )
    }

    /// The sidecar path of a model: `MODEL.bake.toml` next to it.
    pub fn sidecar_path(model: &Path) -> PathBuf {
        let mut name = model.file_name().map(|n| n.to_os_string()).unwrap_or_default();
        name.push(".bake.toml");
        model.with_file_name(name)
    }

    /// The settings for `model`: its sidecar if there is one (missing fields default),
    /// else the defaults. Validated.
    pub fn for_model(model: &Path) -> Result<Self, SettingsError> {
        let path = Self::sidecar_path(model);
        let settings = match std::fs::read_to_string(&path) {
            Ok(text) => Self::from_toml(&text).map_err(|e| SettingsError::Sidecar {
                path: path.clone(),
                message: e.to_string(),
            })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Self::default(),
            Err(e) => {
                return Err(SettingsError::Sidecar {
                    path,
                    message: e.to_string(),
                });
            }
        };
        settings.validate()?;
        Ok(settings)
    }

    /// Settings from a sidecar's text, not yet validated. A missing key takes its
    /// default, except that a sidecar asking for a form made from shells or from the
    /// whole light-sample set (`[harmonics]`, `[components]`, `[shell_harmonics]`)
    /// without a `[layout]` gets [`Self::PAPER_SHELLS`]: the adaptive grid, the
    /// default layout, is a form of its own.
    pub fn from_toml(text: &str) -> Result<Self, toml::de::Error> {
        let mut settings: Self = toml::from_str(text)?;
        let table: toml::Table = toml::from_str(text)?;
        let needs_table =
            settings.harmonics.is_some() || settings.components.is_some() || settings.shell_harmonics.is_some();
        if needs_table && !table.contains_key("layout") {
            settings.layout = Self::PAPER_SHELLS;
        }
        Ok(settings)
    }

    /// The paper's layout at the size its figures use: 32 shells of 642 directions.
    pub const PAPER_SHELLS: LayoutSettings = LayoutSettings::Shells {
        count: 32,
        direction_level: 3,
        radii: None,
    };

    /// Canonical bytes of the settings, for the cache key.
    pub fn canonical_bytes(&self) -> Vec<u8> {
        // serde_json writes fields in declaration order: stable for a given baker version.
        serde_json::to_vec(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_samples_and_the_budget_follow_the_mesh_unless_given() {
        use crate::geometry::shapes;
        let budget = |settings: &BakeSettings| match settings.layout {
            LayoutSettings::Adaptive {
                max_kilobytes_per_sample,
                ..
            } => max_kilobytes_per_sample,
            _ => f32::NAN,
        };
        let defaults = BakeSettings::default();
        let (ball, symmetry) = defaults.for_mesh(&shapes::icosphere("ball", 1.0, 3));
        assert_eq!(
            (ball.light_samples, symmetry),
            (Some(LightSampleSet::Sphere), Symmetry::Sphere)
        );
        assert_eq!(budget(&ball), 1500.0, "one sample fits the full budget");
        let (cube, symmetry) = defaults.for_mesh(&shapes::cuboid("cube", glam::Vec3::ONE));
        assert_eq!(
            (cube.light_samples, symmetry),
            (Some(UNSYMMETRIC_SAMPLES), Symmetry::None)
        );
        let per_object = 162.0 * budget(&cube) * (1.0 + 3.0 * DECODED_PER_STORED_BYTE / 162.0);
        assert!(
            (per_object - OBJECT_KILOBYTES).abs() < 1.0,
            "162 samples and three decoded ones fill the object's budget: {per_object} kB"
        );
        let (ring, _) = defaults.for_mesh(&shapes::open_cylinder("ring", 1.0, 0.3, 64));
        assert_eq!(
            ring.light_samples,
            Some(LightSampleSet::Axial {
                count: AXIAL_SAMPLES,
                axis: None
            })
        );
        let given = BakeSettings {
            light_samples: Some(LightSampleSet::Sphere),
            ..BakeSettings::default()
        };
        let (kept, _) = given.for_mesh(&shapes::cuboid("cube", glam::Vec3::ONE));
        assert_eq!(kept.light_samples, Some(LightSampleSet::Sphere), "a given set is kept");
    }

    #[test]
    fn sidecar_overrides_defaults_and_bad_values_name_their_range() {
        let settings: BakeSettings = toml::from_str(
            "photons_per_sample = 5000\n[light_samples]\nkind = \"sphere\"\n[layout]\nkind = \"grid\"\nresolution = 48\n",
        )
        .expect("valid toml");
        assert_eq!(settings.photons_per_sample, 5000);
        assert_eq!(settings.light_samples, Some(LightSampleSet::Sphere));
        assert_eq!(settings.layout, LayoutSettings::Grid { resolution: 48 });
        assert_eq!(settings.max_bounces, BakeSettings::default().max_bounces);
        settings.validate().expect("in range");

        let zero = BakeSettings {
            photons_per_sample: 0,
            ..BakeSettings::default()
        };
        let message = zero.validate().expect_err("zero photons").to_string();
        assert!(
            message.contains("photons_per_sample") && message.contains("1000 to"),
            "{message}"
        );
        let deep = BakeSettings {
            light_samples: Some(LightSampleSet::Geodesic {
                level: 20,
                placement: SamplePlacement::Vertices,
            }),
            ..BakeSettings::default()
        };
        assert!(deep.validate().expect_err("level 20").to_string().contains("0 to 6"));
        let negative = BakeSettings {
            radius_factor: -1.0,
            ..BakeSettings::default()
        };
        assert!(negative.validate().is_err());
        assert!(
            toml::from_str::<BakeSettings>("photon_count = 3\n").is_err(),
            "unknown fields are refused"
        );
        // Harmonics: from the sidecar, and refused without enough geodesic samples, with
        // bricks or in 8 bits.
        let components = BakeSettings::from_toml("[components]\ncount = 16\n").expect("valid toml");
        assert_eq!(
            components.layout,
            BakeSettings::PAPER_SHELLS,
            "harmonics and components take shells"
        );
        assert_eq!(components.components, Some(ComponentSettings { count: 16 }));
        components.validate().expect("16 of 162");
        let too_many = BakeSettings {
            components: Some(ComponentSettings { count: 162 }),
            ..components.clone()
        };
        assert!(
            too_many
                .validate()
                .expect_err("162 of 162")
                .to_string()
                .contains("one less")
        );
        let per_shell = BakeSettings::from_toml("[shell_harmonics]\norder = 11\n").expect("valid toml");
        per_shell
            .validate()
            .expect("642 directions per shell determine order 11");
        for (bad, needle) in [
            (
                BakeSettings {
                    layout: LayoutSettings::Shells {
                        count: 8,
                        direction_level: 1,
                        radii: None,
                    },
                    ..per_shell.clone()
                },
                "at least (order + 1)^2 directions",
            ),
            (
                BakeSettings {
                    layout: LayoutSettings::Grid { resolution: 32 },
                    ..per_shell.clone()
                },
                "shells with",
            ),
            (
                BakeSettings {
                    encoding: ValueEncoding::U8,
                    ..per_shell.clone()
                },
                "signed",
            ),
        ] {
            let error = bad.validate().expect_err(needle).to_string();
            assert!(error.contains(needle), "{error}");
        }
        let fitted = BakeSettings::from_toml("[harmonics]\norder = 5\n").expect("valid toml");
        assert_eq!(fitted.harmonics, Some(HarmonicsSettings { order: 5 }));
        fitted.validate().expect("162 samples determine order 5");
        for (bad, needle) in [
            (
                BakeSettings {
                    harmonics: Some(HarmonicsSettings { order: 15 }),
                    ..fitted.clone()
                },
                "at least",
            ),
            (
                BakeSettings {
                    harmonics: Some(HarmonicsSettings { order: 0 }),
                    ..fitted.clone()
                },
                "1 to 15",
            ),
            (
                BakeSettings {
                    light_samples: Some(LightSampleSet::Sphere),
                    ..fitted.clone()
                },
                "geodesic",
            ),
            (
                BakeSettings {
                    encoding: ValueEncoding::U8,
                    ..fitted.clone()
                },
                "signed",
            ),
        ] {
            let message = bad.validate().expect_err("refused").to_string();
            assert!(message.contains(needle), "{message}");
        }
        let bricked: BakeSettings =
            toml::from_str("[layout]\nkind = \"grid\"\nresolution = 64\n[multiresolution]\ntolerance = 0.002\n")
                .expect("valid toml");
        assert_eq!(
            bricked.multiresolution,
            Some(MultiresolutionSettings {
                tolerance: 0.002,
                max_kilobytes_per_sample: None
            })
        );
        bricked.validate().expect("in range");
        let shells = BakeSettings {
            multiresolution: Some(MultiresolutionSettings {
                tolerance: 0.002,
                max_kilobytes_per_sample: None,
            }),
            ..BakeSettings::default()
        };
        let message = shells.validate().expect_err("bricks need a grid").to_string();
        assert!(message.contains("grid"), "{message}");
        // Grids finer than 256^3 only as bricks (their full tables would not fit).
        let fine = BakeSettings {
            layout: LayoutSettings::Grid { resolution: 512 },
            ..bricked.clone()
        };
        fine.validate().expect("512^3 bricks");
        let message = BakeSettings {
            multiresolution: None,
            ..fine.clone()
        }
        .validate()
        .expect_err("a 512^3 full table")
        .to_string();
        assert!(message.contains("2 to 256"), "{message}");
        assert!(
            BakeSettings {
                layout: LayoutSettings::Grid { resolution: 513 },
                ..fine
            }
            .validate()
            .is_err()
        );
        let loose = BakeSettings {
            multiresolution: Some(MultiresolutionSettings {
                tolerance: 0.9,
                max_kilobytes_per_sample: None,
            }),
            ..bricked.clone()
        };
        assert!(loose.validate().is_err());
        assert_ne!(
            bricked.canonical_bytes(),
            BakeSettings {
                multiresolution: None,
                ..bricked.clone()
            }
            .canonical_bytes(),
            "the tolerance is part of the cache key"
        );
    }

    #[test]
    fn wavelets_are_for_grids_of_light_samples() {
        let waveleted: BakeSettings = toml::from_str(
            "[layout]\nkind = \"grid\"\nresolution = 512\n[wavelets]\ntolerance = 0.0001\nmax_kilobytes_per_sample = 1500\n",
        )
        .expect("valid toml");
        assert_eq!(
            waveleted.wavelets,
            Some(WaveletSettings {
                tolerance: 0.0001,
                max_kilobytes_per_sample: Some(1500.0)
            })
        );
        waveleted.validate().expect("512^3 wavelets");
        let refused = |settings: BakeSettings, expected: &str| {
            let message = settings.validate().expect_err(expected).to_string();
            assert!(message.contains(expected), "{message}");
        };
        refused(
            BakeSettings {
                wavelets: waveleted.wavelets,
                ..BakeSettings::default()
            },
            "grid",
        );
        refused(
            BakeSettings {
                encoding: ValueEncoding::U8,
                quantity: DepositQuantity::FacingCentre,
                ..waveleted.clone()
            },
            "wavelets",
        );
        refused(
            BakeSettings {
                multiresolution: Some(MultiresolutionSettings {
                    tolerance: 0.001,
                    max_kilobytes_per_sample: None,
                }),
                ..waveleted.clone()
            },
            "wavelets",
        );
        refused(
            BakeSettings {
                wavelets: Some(WaveletSettings {
                    tolerance: f32::NAN,
                    max_kilobytes_per_sample: None,
                }),
                ..waveleted.clone()
            },
            "wavelets.tolerance",
        );
        refused(
            BakeSettings {
                wavelets: Some(WaveletSettings {
                    tolerance: 0.001,
                    max_kilobytes_per_sample: Some(0.0),
                }),
                ..waveleted.clone()
            },
            "wavelets.max_kilobytes_per_sample",
        );
        assert_ne!(
            waveleted.canonical_bytes(),
            BakeSettings {
                wavelets: None,
                ..waveleted.clone()
            }
            .canonical_bytes(),
            "the wavelets are part of the cache key"
        );
    }
}
