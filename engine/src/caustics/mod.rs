//! Precomputed local caustics (Wyman, Hansen and Shirley 2004): light-direction
//! sampling (sec. 4.1), volume layouts and photon shooting (sec. 4.2), the baked
//! volume asset (sec. 4.3) and its content-hash cache; the emitter component, the
//! once-per-frame light-sample selection and the per-hit lookup (sec. 5).

pub mod adaptive;
mod bake;
mod budget;
pub(crate) use bake::{concentric_disk, hash, unit_float};
mod cache;
mod cell_table;
pub mod components;
mod emitter;
mod fixed_point;
pub mod geodesic;
pub mod harmonics;
pub mod layout;
mod light_samples;
mod lookup;
mod pre_blend;
mod region_index;
mod scene_bake;
mod settings;
mod shell_harmonics;
mod solid_core;
mod sparse_bricks;
pub mod symmetry;
mod volume;
mod wavelets;

pub use bake::{
    BakeError, BakeProgress, BakeWatch, bake_caustic_volume, bake_caustic_volume_watched, bounding_sphere,
    photon_ray_packets,
};
pub use cache::{BAKER_VERSION, BakeCache, CacheError, CacheOutcome, bake_key};
pub use emitter::{
    CausticEmitter, LightInterpolation, LightSampleSelection, OutsidePolicy, SelectedSamples, WeightedSample,
    select_light_samples,
};
pub use light_samples::{LightSampleSet, SamplePlacement};
pub use lookup::PreparedEmitter;
pub use region_index::EmitterRegions;
pub use scene_bake::{BakedEmitter, PartialVolume, attach_emitters, bake_scene, bake_scene_watched};
pub use settings::{
    AXIAL_SAMPLES, BakeSettings, ComponentSettings, DepositQuantity, HarmonicsSettings, LayoutSettings,
    MultiresolutionSettings, SettingsError, UNSYMMETRIC_SAMPLES, ValueEncoding, WaveletSettings,
};
pub use volume::{CausticVolume, ComponentCoordinates, FORMAT_VERSION, LayoutDescription, VolumeError, VolumeHeader};
pub use wavelets::FAINT_FRACTION as WAVELET_FAINT_FRACTION;
