//! The bake cache: volumes are stored under `blake3(baker version, settings, mesh,
//! material)`, so a model is re-baked only when its geometry, its material, its
//! settings or the baker change. Files are written atomically (unique temporary name,
//! fsync, rename) and verified by checksum when read; a corrupt or stale file is
//! reported and re-baked, never used.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::bake::{BakeError, BakeProgress, BakeWatch, bake_caustic_volume_watched};
use super::settings::{BakeSettings, LayoutSettings, ValueEncoding};
use super::volume::{CausticVolume, VolumeError};
use crate::geometry::Mesh;
use crate::scene::Material;

/// Identifies the baker's algorithm in cache keys: change it whenever a change to the
/// bake changes its results, so old caches are not reused.
pub const BAKER_VERSION: &str =
    "caustic-baker 3 (track-length, fixed-point sums, 4-wide BVH triangle tests, no tracks in the solid core)";

/// Identifies the multi-resolution layout in the keys of multi-resolution bakes only
/// (changing it leaves full-table caches valid).
const BRICK_LAYOUT: &str =
    "bricks 3 (smooth regions and bricks as trilinear nodes; next to full bricks, the strict tolerance)";

/// Identifies the wavelets' lattices and codes in the keys of wavelet bakes only.
const WAVELET_LAYOUT: &str = "wavelets 4 (of the generalised Anscombe transform, c = 1e-4 peak; root every 64 cells, lattices of \
     the light smoothed by full weighting, 4^3 blocks of corrections at every node, 8/16-bit codes)";

/// Identifies the rounding of square-root codes in the keys of bakes that store them
/// (8-bit tables and multi-resolution bricks, whose nodes are codes).
const SQUARE_ROOT_CODES: &str = "square-root codes 2 (the code whose square is nearest)";

/// Identifies how photon paths are spread over shells, in the keys of shell bakes only
/// (grid caches stay valid).
const SHELL_DEPOSITS: &str = "shell deposits 3 (one deposit per cell and run of consecutive pieces of a segment that \
     blend it: the Gauss nodes' and pieces' weights summed; reciprocal spacings; edge planes and radii linear and \
     quadratic along the segment)";

/// Where a volume came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Loaded from a valid cache file.
    Hit,
    /// Baked: there was no cache file (or a forced re-bake).
    Baked,
    /// Baked because the cache file was unusable; the reason says why.
    Rebaked {
        /// What was wrong with the file.
        reason: String,
    },
}

/// The cache key of a bake, as 64 hex digits.
pub fn bake_key(mesh: &Mesh, material: &Material, settings: &BakeSettings) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(BAKER_VERSION.as_bytes());
    hasher.update(&settings.canonical_bytes());
    if matches!(settings.layout, LayoutSettings::Shells { .. }) {
        hasher.update(SHELL_DEPOSITS.as_bytes());
    }
    if settings.multiresolution.is_some() {
        hasher.update(BRICK_LAYOUT.as_bytes());
    }
    if settings.wavelets.is_some() {
        hasher.update(WAVELET_LAYOUT.as_bytes());
    }
    if settings.multiresolution.is_some() || settings.encoding == ValueEncoding::U8 {
        hasher.update(SQUARE_ROOT_CODES.as_bytes());
    }
    for p in mesh.positions.iter().chain(&mesh.normals) {
        for c in p.to_array() {
            hasher.update(&c.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        for i in t {
            hasher.update(&i.to_le_bytes());
        }
    }
    let (tag, values) = match *material {
        Material::Diffuse { albedo } => (0u8, [albedo.x, albedo.y, albedo.z, 0.0]),
        Material::Metal { reflectance } => (1, [reflectance.x, reflectance.y, reflectance.z, 0.0]),
        Material::Dielectric { ior, absorption } => (2, [absorption.x, absorption.y, absorption.z, ior]),
    };
    hasher.update(&[tag]);
    for v in values {
        hasher.update(&v.to_le_bytes());
    }
    hasher.finalize().to_hex().to_string()
}

/// A folder of baked volumes.
#[derive(Clone, Debug)]
pub struct BakeCache {
    dir: PathBuf,
}

/// Distinguishes temporary files of one process.
static TEMPORARY_COUNTER: AtomicU64 = AtomicU64::new(0);

impl BakeCache {
    /// A cache in `dir` (created when first written).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// The cache of a model file: `.baked/` next to it.
    pub fn for_model(model: &Path) -> Self {
        Self::new(model.parent().unwrap_or(Path::new(".")).join(".baked"))
    }

    /// The file a key is stored in.
    pub fn path(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.cvol"))
    }

    /// The volume stored under `key`: `Ok(None)` if there is none, an error if the file
    /// is unreadable, corrupt or of another format version.
    pub fn load(&self, key: &str) -> Result<Option<CausticVolume>, VolumeError> {
        match std::fs::read(self.path(key)) {
            Ok(bytes) => CausticVolume::decode(&bytes).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(VolumeError::Malformed(format!("cannot read: {e}"))),
        }
    }

    /// Writes `bytes` under `key` atomically: a reader sees the old file or the new
    /// one, never a part, even if this process is killed or another writes at once.
    pub fn store(&self, key: &str, bytes: &[u8]) -> std::io::Result<PathBuf> {
        std::fs::create_dir_all(&self.dir)?;
        let temporary = self.dir.join(format!(
            ".{key}.{}.{}.tmp",
            std::process::id(),
            TEMPORARY_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let result = (|| {
            let mut file = std::fs::File::create(&temporary)?;
            file.write_all(bytes)?;
            file.sync_all()?;
            let path = self.path(key);
            std::fs::rename(&temporary, &path)?;
            // Make the rename itself durable.
            std::fs::File::open(&self.dir)?.sync_all()?;
            Ok(path)
        })();
        if result.is_err() {
            std::fs::remove_file(&temporary).ok();
        }
        result
    }

    /// The volume for this mesh, material and settings: from the cache when a valid
    /// file exists (and `force` is false), else baked and stored. What is returned is
    /// what the stored file decodes to, so a later hit gives the same values.
    pub fn get_or_bake(
        &self,
        mesh: &Mesh,
        material: Material,
        settings: &BakeSettings,
        force: bool,
        progress: &(dyn Fn(BakeProgress) + Sync),
    ) -> Result<(CausticVolume, CacheOutcome), CacheError> {
        let watch = BakeWatch {
            progress,
            first_toward: None,
            partial: None,
            cancel: None,
        };
        self.get_or_bake_watched(mesh, material, settings, force, &watch)
    }

    /// [`Self::get_or_bake`], following a bake (when one is needed) with `watch`.
    pub fn get_or_bake_watched(
        &self,
        mesh: &Mesh,
        material: Material,
        settings: &BakeSettings,
        force: bool,
        watch: &BakeWatch,
    ) -> Result<(CausticVolume, CacheOutcome), CacheError> {
        let key = bake_key(mesh, &material, settings);
        let outcome = if force {
            CacheOutcome::Baked
        } else {
            match self.load(&key) {
                Ok(Some(volume)) => return Ok((volume, CacheOutcome::Hit)),
                Ok(None) => CacheOutcome::Baked,
                Err(error) => {
                    tracing::warn!("{}: {error}; re-baking", self.path(&key).display());
                    CacheOutcome::Rebaked {
                        reason: error.to_string(),
                    }
                }
            }
        };
        let volume = bake_caustic_volume_watched(mesh, material, settings, watch)?;
        let bytes = volume.encode(settings.encoding);
        self.store(&key, &bytes).map_err(|source| CacheError::Write {
            path: self.path(&key),
            source,
        })?;
        let stored = CausticVolume::decode(&bytes).map_err(BakeError::from)?;
        Ok((stored, outcome))
    }
}

/// Why a cached bake failed.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// The bake itself failed.
    #[error(transparent)]
    Bake(#[from] BakeError),
    /// The volume could not be written.
    #[error("{path}: cannot write the baked volume: {source}")]
    Write {
        /// The cache file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}
