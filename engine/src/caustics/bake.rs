//! Baking a caustic volume by shooting photons (Wyman, Hansen and Shirley 2004, sec. 4.2).
//!
//! For each light sample `L`: photons leave a disk perpendicular to `L` that covers the
//! object's bounding sphere, in stratified row-major order, each carrying
//! `E * area / N` for unit irradiance E. Sixteen consecutive photons are traced as one
//! packet, bounce by bounce (neighbouring photons cross the same boxes), through the
//! object with the shared optics: mirror reflection tinted by a metal's
//! reflectance; Fresnel-weighted reflection or refraction for dielectrics, chosen by a
//! deterministic Russian roulette, with total internal reflection and Beer absorption.
//! Once a photon has bounced, every segment it travels deposits into the cells it
//! crosses with the track-length estimator `Phi l max(0, -w . N_fixed) / V`, except
//! the parts inside the object's solid core that no lookup reads (`solid_core.rs`).
//!
//! Deposits are summed in 64-bit fixed point (`fixed_point.rs`): integer sums do not
//! depend on the order or the grouping, so the bytes are identical for any thread
//! count.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use arrayvec::ArrayVec;
use glam::{Vec3, Vec3A};
use rayon::prelude::*;

use super::adaptive::{
    AdaptiveGrid, AdaptiveLayout, AdaptiveSample, AdaptiveShape, BakedCells, Field, Refinement, brick_bytes,
    cells_to_split, coarse_bytes,
};
use super::fixed_point::{
    Channels, Deposits, PER_THREAD_LIMIT_BYTES, SharedTable, ThreadTable, rounded, sums_to_cells,
};
use super::layout::{GridLayout, ShellLayout, VolumeLayout};
use super::settings::{BakeSettings, DepositQuantity, LayoutSettings, SettingsError, ValueEncoding};
use super::solid_core::{outside_ball, solid_core_radius};
use super::sparse_bricks::{SparseBricks, SparseSample};
use super::volume::{CausticVolume, LayoutDescription, VolumeError, VolumeHeader};
use super::wavelets::{WaveletSample, Wavelets};
use crate::geometry::Mesh;
use crate::optics::{beer_transmittance, orient_normals, reflect, scatter_dielectric};
use crate::render::{LocalHit, MAX_PACKET_RAYS, MeshBvh, TraceRay, traversal_ray};
use crate::scene::Material;

/// Photons per parallel work item: large enough to amortise scheduling, small enough
/// to balance two cores.
const PHOTONS_PER_CHUNK: u64 = 4096;

/// Why a volume could not be baked.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    /// The settings are out of range.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The mesh is unusable.
    #[error("mesh '{name}': {source}")]
    Mesh {
        /// Mesh name.
        name: String,
        /// What is wrong.
        source: crate::geometry::MeshError,
    },
    /// Diffuse objects cast no caustics.
    #[error("mesh '{0}' has a diffuse material: nothing to bake")]
    NotSpecular(String),
    /// The volume could not be assembled.
    #[error(transparent)]
    Volume(#[from] VolumeError),
    /// [`BakeWatch::cancel`] was set; nothing was kept.
    #[error("the bake was cancelled")]
    Cancelled,
}

/// Progress of a bake, reported after each light sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BakeProgress {
    /// Light samples finished.
    pub samples_done: usize,
    /// Light samples in all.
    pub samples_total: usize,
    /// Photon paths traced so far.
    pub photons_done: u64,
}

/// The bounding sphere `(centre, radius)` used by the bake: the bounds' centre and the
/// farthest vertex from it.
pub fn bounding_sphere(mesh: &Mesh) -> (Vec3A, f32) {
    let (lo, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
    let centre = Vec3A::from((lo + hi) * 0.5);
    let radius = mesh
        .positions
        .iter()
        .map(|&p| (Vec3A::from(p) - centre).length())
        .fold(0.0, f32::max);
    (centre, radius.max(1e-6))
}

/// A 32-bit hash of three integers (PCG-style), for deterministic per-photon randomness.
pub(crate) fn hash(a: u32, b: u32, c: u32) -> u32 {
    let mut h = a.wrapping_mul(0x9E37_79B9) ^ b.wrapping_mul(0x85EB_CA6B) ^ c.wrapping_mul(0xC2B2_AE35);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7FEB_352D);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846C_A68B);
    h ^ (h >> 16)
}

pub(crate) fn unit_float(h: u32) -> f32 {
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Shirley-Chiu concentric map of the unit square onto the unit disk (area preserving).
pub(crate) fn concentric_disk(u: f32, v: f32) -> (f32, f32) {
    let (a, b) = (2.0 * u - 1.0, 2.0 * v - 1.0);
    if a == 0.0 && b == 0.0 {
        return (0.0, 0.0);
    }
    let (r, phi) = if a.abs() > b.abs() {
        (a, std::f32::consts::FRAC_PI_4 * (b / a))
    } else {
        (b, std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_4 * (a / b))
    };
    (r * phi.cos(), r * phi.sin())
}

/// Whether `material` keeps white photons white: every bounce scales a photon's power
/// by the same factor in each channel. Its deposits then need one colour sum per cell
/// instead of three.
fn keeps_photons_grey(material: Material) -> bool {
    let grey = |v: Vec3| v.x == v.y && v.y == v.z;
    match material {
        Material::Diffuse { .. } => true,
        Material::Metal { reflectance } => grey(reflectance),
        Material::Dielectric { absorption, .. } => grey(absorption),
    }
}

/// Unit vectors from the centre to each cell's sample point, which facing-centre
/// deposits weigh by; empty for the other quantities (at 512^3 they would be 2 GB).
/// (Computing them per deposit from the cell index instead was 10-15% slower.)
fn outward_directions(layout: &VolumeLayout, quantity: DepositQuantity) -> Vec<Vec3A> {
    if quantity != DepositQuantity::FacingCentre {
        return Vec::new();
    }
    (0..layout.cell_count())
        .map(|c| layout.sample_position(c).normalize_or(Vec3A::Y))
        .collect()
}

/// Each cell's fixed-point quantum and its reciprocal (why they differ per cell: see
/// `bake_light_sample`): one pair for a grid, whose cells all have one volume (two
/// tables of them were 1.1 GB at 512^3), one pair per level for the adaptive grid, a
/// table per cell for shells.
enum Quanta {
    Uniform {
        quantum: f32,
        inverse: f32,
    },
    PerLevel {
        /// Where each level's cells start, after the first level's.
        starts: ArrayVec<usize, 4>,
        /// Per level, its quantum and the reciprocal.
        pairs: ArrayVec<(f32, f32), 4>,
    },
    PerCell {
        quanta: Vec<f32>,
        inverses: Vec<f32>,
    },
}

/// The fixed-point quantum of a cell of volume `volume` (m^3) for photons of
/// `photon_power`: 2^-24 of a track of one cell size.
fn quantum_for(photon_power: f32, volume: f32) -> f32 {
    photon_power / volume.powf(2.0 / 3.0) * 2f32.powi(-24)
}

impl Quanta {
    #[inline(always)]
    fn quantum(&self, cell: usize) -> f32 {
        match self {
            Quanta::Uniform { quantum, .. } => *quantum,
            Quanta::PerLevel { starts, pairs } => pairs[starts.iter().filter(|&&start| cell >= start).count()].0,
            Quanta::PerCell { quanta, .. } => quanta[cell],
        }
    }

    #[inline(always)]
    fn inverse(&self, cell: usize) -> f32 {
        match self {
            Quanta::Uniform { inverse, .. } => *inverse,
            Quanta::PerLevel { starts, pairs } => pairs[starts.iter().filter(|&&start| cell >= start).count()].1,
            Quanta::PerCell { inverses, .. } => inverses[cell],
        }
    }
}

/// The cells a light sample's photons deposit into: a volume layout, or one light
/// sample's adaptive grid.
trait DepositCells: Sync {
    /// Number of cells.
    fn cell_count(&self) -> usize;
    /// Radius of the sampled region (m).
    fn radius(&self) -> f32;
    /// See [`VolumeLayout::deposit_segment`].
    fn deposit_segment(&self, start: Vec3A, end: Vec3A, deposit: impl FnMut(usize, f32));
    /// See [`VolumeLayout::unread_radius`].
    fn unread_radius(&self, solid_radius: f32) -> f32;
    /// Each cell's quantum for photons of `photon_power`.
    fn quanta(&self, photon_power: f32) -> Quanta;
    /// The layout as a uniform grid, if it is one.
    fn grid(&self) -> Option<&GridLayout> {
        None
    }
}

impl DepositCells for VolumeLayout {
    fn cell_count(&self) -> usize {
        VolumeLayout::cell_count(self)
    }

    fn radius(&self) -> f32 {
        VolumeLayout::radius(self)
    }

    #[inline(always)]
    fn deposit_segment(&self, start: Vec3A, end: Vec3A, deposit: impl FnMut(usize, f32)) {
        VolumeLayout::deposit_segment(self, start, end, deposit);
    }

    fn unread_radius(&self, solid_radius: f32) -> f32 {
        VolumeLayout::unread_radius(self, solid_radius)
    }

    fn quanta(&self, photon_power: f32) -> Quanta {
        let quantum = |cell| quantum_for(photon_power, self.cell_volume(cell));
        match self {
            VolumeLayout::Grid(_) => {
                let quantum = quantum(0);
                Quanta::Uniform {
                    quantum,
                    inverse: quantum.recip(),
                }
            }
            VolumeLayout::Shells(_) => {
                let quanta: Vec<f32> = (0..self.cell_count()).map(quantum).collect();
                let inverses = quanta.iter().map(|q| q.recip()).collect();
                Quanta::PerCell { quanta, inverses }
            }
        }
    }

    fn grid(&self) -> Option<&GridLayout> {
        match self {
            VolumeLayout::Grid(grid) => Some(grid),
            VolumeLayout::Shells(_) => None,
        }
    }
}

impl DepositCells for AdaptiveLayout {
    fn cell_count(&self) -> usize {
        AdaptiveLayout::cell_count(self)
    }

    fn radius(&self) -> f32 {
        self.shape.half_extent
    }

    #[inline(always)]
    fn deposit_segment(&self, start: Vec3A, end: Vec3A, deposit: impl FnMut(usize, f32)) {
        AdaptiveLayout::deposit_segment(self, start, end, deposit);
    }

    /// A point reads the cells within one level-0 cell of it, as a grid's do.
    fn unread_radius(&self, solid_radius: f32) -> f32 {
        (solid_radius - 1.5 * 3f32.sqrt() * self.shape.cell_size(0)).max(0.0)
    }

    fn quanta(&self, photon_power: f32) -> Quanta {
        let levels = self.refinement.depth() as usize + 1;
        let pairs = (0..levels)
            .map(|level| {
                let size = self.shape.cell_size(level as u32);
                let quantum = quantum_for(photon_power, size * size * size);
                (quantum, quantum.recip())
            })
            .collect();
        Quanta::PerLevel {
            starts: self.starts()[1..levels].iter().copied().collect(),
            pairs,
        }
    }
}

/// Everything one light sample's photons share.
struct PhotonSource<'a, L: DepositCells> {
    bvh: &'a MeshBvh,
    material: Material,
    layout: &'a L,
    quantity: DepositQuantity,
    centre: Vec3A,
    radius: f32,
    max_bounces: u32,
    /// Each cell's fixed-point quantum.
    quanta: &'a Quanta,
    /// Unit vectors from the centre to each cell's sample point (facing-centre
    /// deposits only).
    outward: &'a [Vec3A],
    /// The sums each cell keeps.
    channels: Channels,
    /// Radius of the ball around the centre, inside the object's material, whose
    /// tracks no lookup reads ([`super::solid_core`]): they are not deposited.
    unread_core: f32,
    /// Shown every packet's rays as they are traced, if set (see [`photon_ray_packets`]).
    ray_recorder: Option<&'a RayRecorder<'a>>,
}

/// What [`photon_ray_packets`] is shown of each traced packet: the index of the
/// packet's first photon, the bounce, and the rays.
type RayRecorder<'a> = dyn Fn(u32, u32, &[TraceRay]) + Sync + 'a;

impl<L: DepositCells> PhotonSource<'_, L> {
    fn deposit(&self, start: Vec3A, end: Vec3A, direction: Vec3A, power: Vec3, table: &mut impl Deposits) {
        let channels = self.channels;
        let mut add = |cell: usize, weight: f32| {
            let cosine = match self.quantity {
                DepositQuantity::FacingCentre => direction.dot(self.outward[cell]).max(0.0),
                DepositQuantity::Fluence | DepositQuantity::Directional => 1.0,
            };
            if cosine <= 0.0 {
                return;
            }
            let scale = weight * cosine * self.quanta.inverse(cell);
            // Through i64, which x86-64 converts in one instruction (to u64 it
            // branches); the same integer below 2^63, far above any sum here.
            let fixed = |v: f32| (v + 0.5) as i64 as u64;
            if channels.grey {
                table.add(cell, 0, [fixed(power.x * scale)]);
            } else {
                table.add(cell, 0, (power * scale).to_array().map(fixed));
            }
            if channels.vector {
                // Signed components in two's complement: wrapping sums stay exact.
                let towards_light = -direction * (power.element_sum() / 3.0 * scale);
                table.add(
                    cell,
                    channels.colours(),
                    towards_light.to_array().map(|v| rounded(v) as u64),
                );
            }
        };
        for (start, end) in outside_ball(start - self.centre, end - self.centre, self.unread_core) {
            self.layout.deposit_segment(start, end, &mut add);
        }
    }

    /// Traces up to [`MAX_PACKET_RAYS`] photons together and deposits each one's path
    /// after its first bounce. Every bounce's segments go through the BVH as one
    /// packet: photons from neighbouring disk points cross the same boxes, as camera
    /// rays of neighbouring pixels do. A photon's path is the one it would take alone
    /// (a packet finds each ray's own closest hit; its roulette is seeded by its
    /// index), and integer deposits do not depend on their order.
    fn trace_packet(&self, photons: &mut ArrayVec<PhotonPath, MAX_PACKET_RAYS>, table: &mut impl Deposits) {
        // Filled in place each bounce (collected into a new one, it was copied).
        let mut rays = ArrayVec::<TraceRay, MAX_PACKET_RAYS>::new();
        let first_photon = photons.first().map_or(0, |photon| photon.seed.1);
        for bounce in 0..=self.max_bounces {
            if photons.is_empty() {
                return;
            }
            rays.clear();
            rays.extend(
                photons
                    .iter()
                    .map(|photon| traversal_ray(photon.origin, photon.direction, 0.0, f32::INFINITY)),
            );
            if let Some(record) = self.ray_recorder {
                record(first_photon, bounce, &rays);
            }
            let mut t_max = [f32::INFINITY; MAX_PACKET_RAYS];
            let mut hits = [None; MAX_PACKET_RAYS];
            let every_ray = (1u32 << rays.len()) - 1;
            self.bvh
                .intersect_packet(&rays, every_ray, &mut t_max[..rays.len()], |ray, hit| {
                    hits[ray] = Some(hit)
                });
            // Photons that stop leave the packet: the next bounce traces only the rest.
            let mut index = 0;
            photons.retain(|photon| {
                let goes_on = self.advance(photon, hits[index], bounce, table);
                index += 1;
                goes_on
            });
        }
    }

    /// Moves `photon` along its segment of bounce `bounce`, which ends at `hit` (or
    /// leaves the object): deposits the segment once the photon has bounced, then
    /// scatters it at the hit. Returns whether the photon goes on.
    fn advance(&self, photon: &mut PhotonPath, hit: Option<LocalHit>, bounce: u32, table: &mut impl Deposits) -> bool {
        let PhotonPath {
            origin,
            direction,
            power,
            ..
        } = *photon;
        let Some(hit) = hit else {
            if photon.bounced {
                self.deposit(origin, origin + direction * photon.far, direction, power, table);
            }
            return false;
        };
        let position = origin + direction * hit.t;
        if photon.bounced {
            self.deposit(origin, position, direction, power, table);
        }
        if bounce == self.max_bounces {
            return false;
        }
        let eps = 1e-4 * self.radius;
        let (geometric, shading) = self.bvh.normals(&hit);
        let (front, geometric, normal) = orient_normals(direction, geometric, shading);
        match self.material {
            Material::Diffuse { .. } => return false,
            Material::Metal { reflectance } => {
                photon.direction = reflect(direction, normal);
                photon.power *= reflectance;
                photon.origin = position + geometric * eps;
            }
            Material::Dielectric { ior, absorption } => {
                if !front {
                    photon.power *= beer_transmittance(absorption, hit.t);
                }
                let eta = if front { 1.0 / ior } else { ior };
                let roulette = unit_float(hash(photon.seed.0, photon.seed.1, bounce));
                let (scattered, reflected) = scatter_dielectric(direction, normal, eta, roulette);
                photon.direction = scattered;
                photon.origin = if reflected {
                    position + geometric * eps
                } else {
                    position - geometric * eps
                };
            }
        }
        photon.bounced = true;
        true
    }

    /// A photon leaving `origin` along `direction` with `power`, seeded by `seed`.
    fn photon(&self, origin: Vec3A, direction: Vec3A, power: Vec3, seed: (u32, u32)) -> PhotonPath {
        PhotonPath {
            origin,
            direction,
            power,
            seed,
            bounced: false,
            far: 4.0 * self.layout.radius() + (origin - self.centre).length(),
        }
    }

    /// Traces the photons `photons` of a light sample in packets of consecutive ones.
    fn trace_photons(
        &self,
        photons: std::ops::Range<u64>,
        start: impl Fn(u64) -> PhotonPath,
        table: &mut impl Deposits,
    ) {
        let mut packet = ArrayVec::<PhotonPath, MAX_PACKET_RAYS>::new();
        for photon in photons {
            packet.push(start(photon));
            if packet.is_full() {
                self.trace_packet(&mut packet, table);
                packet.clear();
            }
        }
        if !packet.is_empty() {
            self.trace_packet(&mut packet, table);
        }
    }
}

/// A photon on its way: where its next segment starts and where it goes, the power
/// it carries, its roulette seed, whether it has bounced yet (only then does it
/// deposit), and how far it travels once it leaves the object.
#[derive(Clone, Copy, Debug)]
struct PhotonPath {
    origin: Vec3A,
    direction: Vec3A,
    power: Vec3,
    seed: (u32, u32),
    bounced: bool,
    far: f32,
}

/// What every light sample of one object's bake shares.
struct Baker<'a> {
    bvh: &'a MeshBvh,
    material: Material,
    settings: &'a BakeSettings,
    /// Bounding sphere (centre, radius) in the object's frame.
    sphere: (Vec3A, f32),
    /// Radius of the ball around the centre inside the object's material (0 if none).
    solid_core: f32,
    /// Largest total size of per-thread deposit tables; beyond it the threads share one.
    per_thread_limit_bytes: usize,
    /// Shown the rays of every traced packet, if set.
    ray_recorder: Option<&'a RayRecorder<'a>>,
}

impl Baker<'_> {
    /// Bakes one light sample into fixed-point accumulators; returns the values per
    /// cell, and the vector irradiance per cell for directional storage (else empty).
    fn bake_light_sample(
        &self,
        layout: &impl DepositCells,
        outward: &[Vec3A],
        sample_index: u32,
        to_light: Vec3A,
        photons_per_axis: u32,
    ) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let Baker {
            bvh,
            material,
            settings,
            sphere: (centre, radius),
            solid_core,
            per_thread_limit_bytes,
            ray_recorder,
        } = *self;
        let photons = u64::from(photons_per_axis).pow(2);
        let disk_radius = radius * settings.aperture;
        let disk_area = std::f32::consts::PI * disk_radius * disk_radius;
        let photon_power = disk_area / photons as f32;
        // Each cell has its own quantum, 2^-24 of a typical deposit there, Phi / V^(2/3)
        // (a track of one cell size): a quantum shared by all cells would round the thin
        // slivers that shells cut at triangle edges to zero in large outer cells and lose
        // energy (11% measured). 10^9 photons of 64 bounces each stay far below 2^64.
        let quanta = layout.quanta(photon_power);
        let channels = Channels {
            grey: keeps_photons_grey(material),
            vector: settings.quantity == DepositQuantity::Directional,
        };
        let source = PhotonSource {
            bvh,
            material,
            layout,
            quantity: settings.quantity,
            centre,
            radius,
            max_bounces: settings.max_bounces,
            quanta: &quanta,
            outward,
            channels,
            unread_core: layout.unread_radius(solid_core),
            ray_recorder,
        };
        let (tangent, bitangent) = to_light.any_orthonormal_pair();
        let disk_centre = centre + to_light * (2.0 * radius);
        let chunks = photons.div_ceil(PHOTONS_PER_CHUNK);
        let width = channels.width();
        let cells = layout.cell_count();
        let photon_origin = |photon: u64| {
            let (row, column) = (
                (photon / u64::from(photons_per_axis)) as u32,
                (photon % u64::from(photons_per_axis)) as u32,
            );
            let jitter = hash(sample_index, photon as u32, 0xFFFF_FFFF);
            let u = (column as f32 + unit_float(jitter)) / photons_per_axis as f32;
            let v = (row as f32 + unit_float(hash(jitter, 1, 2))) / photons_per_axis as f32;
            let (x, y) = concentric_disk(u, v);
            disk_centre + (tangent * x + bitangent * y) * disk_radius
        };
        let chunk_photons = |chunk: u64| chunk * PHOTONS_PER_CHUNK..((chunk + 1) * PHOTONS_PER_CHUNK).min(photons);
        let power = Vec3::splat(photon_power);
        let start = |photon: u64| source.photon(photon_origin(photon), -to_light, power, (sample_index, photon as u32));
        let threads = (rayon::current_num_threads() as u64).clamp(1, chunks.max(1));
        let shared = (threads as usize).saturating_mul(cells * width * 8) > per_thread_limit_bytes;
        let sums: Box<dyn Iterator<Item = u64>> = if !shared {
            // One table per thread, each taking every `threads`-th chunk (neighbouring
            // chunks cost about the same): a fold per rayon split would allocate, zero
            // and add a table per split, which dominated 256^3 bakes.
            let table = (0..threads)
                .into_par_iter()
                .map(|thread| {
                    let mut table = ThreadTable::new(cells, width);
                    for chunk in (thread..chunks).step_by(threads as usize) {
                        source.trace_photons(chunk_photons(chunk), start, &mut table);
                    }
                    table
                })
                .reduce_with(ThreadTable::absorb)
                .unwrap_or_else(|| ThreadTable::new(cells, width));
            Box::new(table.into_sums())
        } else {
            let table = SharedTable::new(cells, width);
            (0..chunks).into_par_iter().for_each(|chunk| {
                source.trace_photons(chunk_photons(chunk), start, &mut &table);
            });
            Box::new(table.into_sums())
        };
        let (values, vectors) = sums_to_cells(sums, channels, cells, |cell| quanta.quantum(cell));
        if let (true, Some(grid)) = (shared, layout.grid()) {
            let (reached_cells, reached_bricks) = reached_fractions(grid, &values, &vectors);
            tracing::info!(
                "light sample {sample_index}: {:.1} GB of deposit sums; photons reached {:.1}% of the \
                 cells and {:.1}% of the 4^3 bricks",
                (cells * width * 8) as f64 / 1e9,
                100.0 * reached_cells,
                100.0 * reached_bricks
            );
        }
        (values, vectors)
    }
}

/// The fractions of a grid's cells, and of its 4^3 bricks, that a photon deposited
/// into. A deposit table allocated per brick on the first deposit would save only the
/// bricks never reached: for the sphere's 1M photons in a 512^3 grid, 7.9% of them.
fn reached_fractions(grid: &GridLayout, values: &[[f32; 3]], vectors: &[[f32; 3]]) -> (f64, f64) {
    let n = grid.resolution as usize;
    let bricks_per_axis = n.div_ceil(4);
    let mut brick_reached = vec![false; bricks_per_axis.pow(3)];
    let mut cells_reached = 0usize;
    for (cell, value) in values.iter().enumerate() {
        if *value == [0.0; 3] && vectors.get(cell).is_none_or(|v| *v == [0.0; 3]) {
            continue;
        }
        cells_reached += 1;
        let [x, y, z] = [cell % n, (cell / n) % n, cell / (n * n)].map(|c| c / 4);
        brick_reached[x + bricks_per_axis * (y + bricks_per_axis * z)] = true;
    }
    let bricks_reached = brick_reached.iter().filter(|reached| **reached).count();
    (
        cells_reached as f64 / values.len().max(1) as f64,
        bricks_reached as f64 / brick_reached.len().max(1) as f64,
    )
}

/// Places `count` shell radii in (0, R], denser where the caustic of the first light
/// sample changes fastest along the radius, from a quick pass on 64 uniform shells.
fn place_shell_radii(baker: &Baker, outer: f32, count: usize, first_light: Vec3A) -> Vec<f32> {
    const PROBE_SHELLS: usize = 64;
    let probe_radii: Vec<f32> = (1..=PROBE_SHELLS)
        .map(|i| outer * i as f32 / PROBE_SHELLS as f32)
        .collect();
    let Ok(probe) = ShellLayout::new(probe_radii.clone(), 2) else {
        return probe_radii;
    };
    let probe = VolumeLayout::Shells(probe);
    let outward = outward_directions(&probe, baker.settings.quantity);
    let photons_per_axis = ((baker.settings.photons_per_sample / 8).max(10_000) as f64)
        .sqrt()
        .ceil() as u32;
    // The probe deposits all of the light, the solid core's too: the radii go where
    // they went before the bake skipped the core, so what it gives outside the
    // material does not change.
    let probe_baker = Baker {
        solid_core: 0.0,
        ..*baker
    };
    let (values, _) = probe_baker.bake_light_sample(&probe, &outward, 0, first_light, photons_per_axis);
    let m = probe.cell_count() / PROBE_SHELLS;
    let brightness = |k: usize, j: usize| values[k * m + j].iter().sum::<f32>();
    // Radial change at each probe shell: the largest difference of its neighbours.
    let change: Vec<f32> = (0..PROBE_SHELLS)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(PROBE_SHELLS - 1));
            (0..m)
                .map(|j| (brightness(b, j) - brightness(a, j)).abs())
                .fold(0.0, f32::max)
        })
        .collect();
    let peak = change.iter().copied().fold(0.0, f32::max);
    // Density: uniform floor plus up to 8x where the caustic changes fastest.
    let density: Vec<f32> = change
        .iter()
        .map(|&c| 1.0 + if peak > 0.0 { 8.0 * c / peak } else { 0.0 })
        .collect();
    let total: f32 = density.iter().sum();
    let mut radii = Vec::with_capacity(count);
    let mut cumulative = 0.0;
    let mut k = 0;
    for i in 1..=count {
        let target = total * i as f32 / count as f32;
        while k < PROBE_SHELLS && cumulative + density[k] < target {
            cumulative += density[k];
            k += 1;
        }
        let fraction = if k < PROBE_SHELLS {
            (target - cumulative) / density[k]
        } else {
            1.0
        };
        radii.push(outer * ((k as f32 + fraction) / PROBE_SHELLS as f32).min(1.0));
    }
    // Strictly increasing, the last exactly R.
    for i in 1..radii.len() {
        radii[i] = radii[i].max(radii[i - 1] + outer * 1e-4);
    }
    let last = radii.len() - 1;
    radii[last] = outer;
    radii
}

/// Whether `mesh` with `material` can be baked with `settings`.
fn check_bake_inputs(mesh: &Mesh, material: Material, settings: &BakeSettings) -> Result<(), BakeError> {
    settings.validate()?;
    mesh.validate().map_err(|source| BakeError::Mesh {
        name: mesh.name.clone(),
        source,
    })?;
    if !material.is_specular() {
        return Err(BakeError::NotSpecular(mesh.name.clone()));
    }
    Ok(())
}

/// The rays that the photons of one light sample of the bake of `bvh`'s mesh trace
/// (mesh frame, light arriving along `-to_light`), as `(origin, direction)` packets in
/// the bake's order: [`MAX_PACKET_RAYS`] consecutive photons, bounce by bounce, each
/// packet holding the photons still going. These are the incoherent rays `game bench
/// rays` times through the same BVH and hands to Embree. The deposits go to a throwaway
/// 8^3 grid.
pub fn photon_ray_packets(
    bvh: &MeshBvh,
    material: Material,
    settings: &BakeSettings,
    to_light: Vec3A,
) -> Result<Vec<Vec<(Vec3A, Vec3A)>>, BakeError> {
    let mesh = bvh.mesh();
    check_bake_inputs(mesh, material, settings)?;
    let (centre, radius) = bounding_sphere(mesh);
    let packets = std::sync::Mutex::new(Vec::new());
    {
        let record = |first_photon: u32, bounce: u32, rays: &[TraceRay]| {
            let rays = rays.iter().map(|ray| (ray.origin, ray.direction)).collect();
            if let Ok(mut packets) = packets.lock() {
                packets.push(((first_photon, bounce), rays));
            }
        };
        let baker = Baker {
            bvh,
            material,
            settings,
            sphere: (centre, radius),
            solid_core: 0.0,
            per_thread_limit_bytes: PER_THREAD_LIMIT_BYTES,
            ray_recorder: Some(&record),
        };
        let layout = VolumeLayout::Grid(GridLayout {
            resolution: 8,
            half_extent: settings.radius_factor * radius,
        });
        let photons_per_axis = (settings.photons_per_sample as f64).sqrt().ceil() as u32;
        let to_light = to_light.normalize_or(Vec3A::Y);
        baker.bake_light_sample(
            &layout,
            &outward_directions(&layout, settings.quantity),
            0,
            to_light,
            photons_per_axis,
        );
    }
    // The threads record in any order; the bake's order is by first photon, then bounce.
    let mut packets = packets.into_inner().unwrap_or_default();
    packets.sort_by_key(|(key, _)| *key);
    Ok(packets.into_iter().map(|(_, rays)| rays).collect())
}

/// Bakes the caustic volume of a specular mesh (in its local frame) for every light
/// sample of `settings`, calling `progress` after each one.
pub fn bake_caustic_volume(
    mesh: &Mesh,
    material: Material,
    settings: &BakeSettings,
    progress: &(dyn Fn(BakeProgress) + Sync),
) -> Result<CausticVolume, BakeError> {
    bake_caustic_volume_watched(
        mesh,
        material,
        settings,
        &BakeWatch {
            progress,
            first_toward: None,
            partial: None,
            cancel: None,
        },
    )
}

/// How a caller follows a bake: progress after each light sample, the direction
/// whose nearest samples bake first, and partial volumes as samples finish.
pub struct BakeWatch<'a> {
    /// Called after each light sample.
    pub progress: &'a (dyn Fn(BakeProgress) + Sync),
    /// Bake the samples nearest this light direction (object frame) first.
    pub first_toward: Option<Vec3A>,
    /// Receives the volume with the samples baked so far, after 1, 2, 4, 8, ...
    /// samples (not after the last: that is the result).
    pub partial: Option<&'a (dyn Fn(CausticVolume) + Sync)>,
    /// Checked before each light sample: once true, the bake stops with
    /// [`BakeError::Cancelled`] (the demo sets it when another scene opens).
    pub cancel: Option<&'a AtomicBool>,
}

/// [`bake_caustic_volume`] in the order and with the reports `watch` asks for. Each
/// sample's photons are seeded from its index, so the result does not depend on the
/// order.
pub fn bake_caustic_volume_watched(
    mesh: &Mesh,
    material: Material,
    settings: &BakeSettings,
    watch: &BakeWatch,
) -> Result<CausticVolume, BakeError> {
    let (settings, _) = &settings.for_mesh(mesh);
    check_bake_inputs(mesh, material, settings)?;
    let bvh = MeshBvh::build(Arc::new(mesh.clone()));
    let (centre, radius) = bounding_sphere(mesh);
    let solid_core = solid_core_radius(mesh, centre);
    let baker = Baker {
        bvh: &bvh,
        material,
        settings,
        sphere: (centre, radius),
        solid_core,
        per_thread_limit_bytes: PER_THREAD_LIMIT_BYTES,
        ray_recorder: None,
    };
    let outer = settings.radius_factor * radius;
    let light_samples = settings.samples_without_symmetry();
    let lights = light_samples.directions();
    let layout_description = match &settings.layout {
        LayoutSettings::Grid { resolution } => LayoutDescription::Grid {
            resolution: *resolution,
            half_extent: outer,
        },
        LayoutSettings::Shells {
            count,
            direction_level,
            radii,
        } => LayoutDescription::Shells {
            radii: match radii {
                Some(fractions) => fractions.iter().map(|f| f * outer).collect(),
                None => place_shell_radii(&baker, outer, *count as usize, lights[0]),
            },
            direction_level: *direction_level,
        },
        LayoutSettings::Adaptive {
            coarse_resolution,
            refinement,
            levels,
            ..
        } => LayoutDescription::Adaptive {
            coarse: *coarse_resolution,
            refinement: *refinement,
            levels: *levels,
            half_extent: outer,
        },
    };
    let layout = layout_description.build().map_err(VolumeError::Malformed)?;
    let unread = layout.unread_radius(solid_core);
    if unread > 0.0 {
        tracing::info!(
            "mesh '{}': its material fills the ball of {solid_core:.4} m around the volume's centre; photon tracks \
             within {unread:.4} m of the centre, which only points inside the material read, are not deposited",
            mesh.name
        );
    }
    let outward = outward_directions(&layout, settings.quantity);
    let photons_per_axis = (settings.photons_per_sample as f64).sqrt().ceil() as u32;
    let photons = u64::from(photons_per_axis).pow(2);
    let header = VolumeHeader {
        centre: centre.to_array(),
        bounding_radius: radius,
        layout: layout_description,
        light_samples,
        quantity: settings.quantity,
        photons_per_sample: photons,
        max_bounces: settings.max_bounces,
        harmonics: None,
        components: None,
        shell_harmonics: None,
    };
    let mut order: Vec<usize> = (0..lights.len()).collect();
    if let Some(toward) = watch.first_toward.map(|d| d.normalize_or(Vec3A::Y)) {
        order.sort_by(|&a, &b| lights[b].dot(toward).total_cmp(&lights[a].dot(toward)));
    }
    if let LayoutSettings::Adaptive {
        max_kilobytes_per_sample,
        refine_above,
        ..
    } = settings.layout
        && let Some(shape) = header.layout.adaptive_shape()
    {
        let adaptive = AdaptiveBake {
            shape,
            max_bytes_per_sample: (f64::from(max_kilobytes_per_sample) * 1e3) as usize,
            refine_above,
        };
        return bake_adaptive(&baker, &adaptive, header, &order, photons_per_axis, watch);
    }
    let cells = layout.cell_count();
    // Multi-resolution bakes turn each sample into bricks as it finishes and keep no
    // full table.
    let bricked = match (&layout, settings.multiresolution) {
        (VolumeLayout::Grid(grid), Some(multiresolution)) => Some((grid.resolution, multiresolution)),
        _ => None,
    };
    // Wavelet bakes, likewise, turn each sample into its lattices.
    let waveleted = match (&layout, settings.wavelets) {
        (VolumeLayout::Grid(grid), Some(wavelets)) if bricked.is_none() => Some((grid.resolution, wavelets)),
        _ => None,
    };
    let eight_bit = settings.encoding == ValueEncoding::U8;
    // The largest tolerance a sample needed to fit the budget: the volume's guarantee.
    let mut kept_tolerance = match (bricked, waveleted) {
        (Some((_, m)), _) => m.tolerance,
        (None, Some((_, w))) => w.tolerance,
        (None, None) => 0.0,
    };
    // 8-bit bricks hold codes against each brick's peak (signed for the vectors).
    let assemble = |samples: Vec<SparseSample>, signed: bool, tolerance: f32| {
        let bricks = SparseBricks::from_samples(bricked.map_or(2, |(r, _)| r), tolerance, samples);
        if eight_bit { bricks.with_codes(signed) } else { bricks }
    };
    let directional = settings.quantity == DepositQuantity::Directional;
    let sparse_count = if bricked.is_some() { lights.len() } else { 0 };
    let mut sparse = vec![SparseSample::default(); sparse_count];
    let mut sparse_vectors = vec![SparseSample::default(); if directional { sparse_count } else { 0 }];
    let lattice_count = if waveleted.is_some() { lights.len() } else { 0 };
    let mut lattices = vec![WaveletSample::default(); lattice_count];
    let mut lattice_vectors = vec![WaveletSample::default(); if directional { lattice_count } else { 0 }];
    let assemble_lattices = |samples: Vec<WaveletSample>, tolerance: f32| {
        Wavelets::from_samples(waveleted.map_or(2, |(r, _)| r), tolerance, samples)
    };
    let dense_cells = if bricked.is_some() || waveleted.is_some() {
        0
    } else {
        lights.len() * cells
    };
    let mut values = vec![[0.0f32; 3]; dense_cells];
    let mut vectors = vec![[0.0f32; 3]; if directional { dense_cells } else { 0 }];
    let mut baked = vec![false; lights.len()];
    for (done, &index) in order.iter().enumerate() {
        if watch.cancel.is_some_and(|cancel| cancel.load(Ordering::Relaxed)) {
            return Err(BakeError::Cancelled);
        }
        let (sample, sample_vectors) =
            baker.bake_light_sample(&layout, &outward, index as u32, lights[index], photons_per_axis);
        match bricked {
            None if let Some((resolution, wavelets)) = waveleted => {
                let budget = wavelets
                    .max_kilobytes_per_sample
                    .map(|kb| (f64::from(kb) * 1e3) as usize);
                let (values, vectors, tolerance) = WaveletSample::within_budget(
                    resolution,
                    &sample,
                    directional.then_some(&sample_vectors[..]),
                    wavelets.tolerance,
                    budget,
                );
                lattices[index] = values;
                if let Some(vectors) = vectors {
                    lattice_vectors[index] = vectors;
                }
                kept_tolerance = kept_tolerance.max(tolerance);
            }
            Some((resolution, multiresolution)) => {
                let budget = multiresolution
                    .max_kilobytes_per_sample
                    .map(|kb| (f64::from(kb) * 1e3) as usize);
                let (values, vectors, tolerance) = SparseSample::within_budget(
                    resolution,
                    &sample,
                    directional.then_some(&sample_vectors[..]),
                    multiresolution.tolerance,
                    budget,
                    eight_bit,
                );
                sparse[index] = values;
                if let Some(vectors) = vectors {
                    sparse_vectors[index] = vectors;
                }
                kept_tolerance = kept_tolerance.max(tolerance);
            }
            None => {
                values[index * cells..(index + 1) * cells].copy_from_slice(&sample);
                if directional {
                    vectors[index * cells..(index + 1) * cells].copy_from_slice(&sample_vectors);
                }
            }
        }
        baked[index] = true;
        (watch.progress)(BakeProgress {
            samples_done: done + 1,
            samples_total: lights.len(),
            photons_done: photons * (done as u64 + 1),
        });
        if let Some(partial) = watch.partial
            && (done + 1).is_power_of_two()
            && done + 1 < lights.len()
        {
            let snapshot = match bricked {
                None if waveleted.is_some() => CausticVolume::from_wavelets(
                    header.clone(),
                    assemble_lattices(lattices.clone(), kept_tolerance),
                    directional.then(|| assemble_lattices(lattice_vectors.clone(), kept_tolerance)),
                )?,
                Some(_) => CausticVolume::from_sparse(
                    header.clone(),
                    assemble(sparse.clone(), false, kept_tolerance),
                    directional.then(|| assemble(sparse_vectors.clone(), true, kept_tolerance)),
                )?,
                None => CausticVolume::with_vectors(header.clone(), values.clone(), vectors.clone())?,
            };
            partial(snapshot.with_baked(baked.clone()));
        }
    }
    Ok(match bricked {
        None if waveleted.is_some() => CausticVolume::from_wavelets(
            header,
            assemble_lattices(lattices, kept_tolerance),
            directional.then(|| assemble_lattices(lattice_vectors, kept_tolerance)),
        )?,
        Some(_) => CausticVolume::from_sparse(
            header,
            assemble(sparse, false, kept_tolerance),
            directional.then(|| assemble(sparse_vectors, true, kept_tolerance)),
        )?,
        None => {
            let samples = CausticVolume::with_vectors(header, values, vectors)?;
            match (settings.harmonics, settings.components, settings.shell_harmonics) {
                (Some(harmonics), _, _) => samples.to_harmonics(harmonics.order)?,
                (None, Some(components), _) => samples.to_components(components.count)?,
                (None, None, Some(shell_harmonics)) => samples.to_shell_harmonics(shell_harmonics.order)?,
                (None, None, None) => samples,
            }
        }
    })
}

/// How an adaptive bake splits each light sample's cells.
struct AdaptiveBake {
    shape: AdaptiveShape,
    /// The memory a light sample may take (bytes).
    max_bytes_per_sample: usize,
    /// See [`LayoutSettings::Adaptive`].
    refine_above: f32,
}

/// Each pilot's photons as a fraction of the sample's along each axis of the disk:
/// a ninth of them for the pilot into level 0, a quarter for each deeper one.
const PILOT_PHOTONS_PER_AXIS: [f32; 3] = [1.0 / 3.0, 0.5, 0.5];

/// Of the bricks a light sample may still add, the share a level other than the
/// deepest may take: the rest is kept for the levels below it.
const LEVEL_SHARE: f32 = 0.5;

/// Bakes every light sample of `header` (in `order`) into an adaptive grid: per
/// sample, a pilot per level into the cells split so far finds which to split next,
/// then every photon deposits into every level's cells.
fn bake_adaptive(
    baker: &Baker,
    adaptive: &AdaptiveBake,
    header: VolumeHeader,
    order: &[usize],
    photons_per_axis: u32,
    watch: &BakeWatch,
) -> Result<CausticVolume, BakeError> {
    let shape = adaptive.shape;
    let lights = header.light_samples.directions();
    let grey = keeps_photons_grey(baker.material);
    let max_bricks =
        adaptive.max_bytes_per_sample.saturating_sub(coarse_bytes(&shape, grey)) / brick_bytes(&shape, grey);
    if max_bricks == 0 && shape.levels > 0 {
        tracing::warn!(
            "{} kB per light sample hold only the {} level-0 cells of the adaptive grid: no cell is split",
            adaptive.max_bytes_per_sample / 1000,
            shape.coarse_cells()
        );
    }
    let unread = DepositCells::unread_radius(&AdaptiveLayout::new(shape, Refinement::default()), baker.solid_core);
    let pilots: Vec<u32> = (0..shape.levels as usize)
        .map(|level| ((photons_per_axis as f32 * PILOT_PHOTONS_PER_AXIS[level]) as u32).max(64))
        .collect();
    let mut samples = vec![AdaptiveSample::default(); lights.len()];
    let mut baked = vec![false; lights.len()];
    let mut photons_done = 0u64;
    for (done, &index) in order.iter().enumerate() {
        if watch.cancel.is_some_and(|cancel| cancel.load(Ordering::Relaxed)) {
            return Err(BakeError::Cancelled);
        }
        let light = lights[index];
        let mut split: Vec<Vec<u32>> = Vec::new();
        let mut bricks_left = max_bricks;
        for (level, &pilot_per_axis) in pilots.iter().enumerate() {
            let layout = AdaptiveLayout::new(shape, Refinement::new(&shape, &split));
            if layout.refinement.depth() < level as u32 || bricks_left == 0 {
                break;
            }
            let (values, vectors) = baker.bake_light_sample(&layout, &[], index as u32, light, pilot_per_axis);
            photons_done += u64::from(pilot_per_axis).pow(2);
            let cells = BakedCells {
                layout: &layout,
                values: &values,
                vectors: &vectors,
            };
            let field = Field {
                shape: &shape,
                refinement: &layout.refinement,
                cells: &cells,
            };
            let deepest = level + 1 == pilots.len();
            let allowance = if deepest {
                bricks_left
            } else {
                (bricks_left as f32 * LEVEL_SHARE) as usize
            };
            let chosen = cells_to_split(&field, level as u32, adaptive.refine_above, unread, allowance);
            bricks_left -= chosen.len();
            split.push(chosen);
        }
        let layout = AdaptiveLayout::new(shape, Refinement::new(&shape, &split));
        tracing::debug!(
            "light sample {index}: bricks per level {:?}",
            (1..=layout.refinement.depth())
                .map(|level| layout.refinement.parents(level).len())
                .collect::<Vec<_>>()
        );
        let (values, vectors) = baker.bake_light_sample(&layout, &[], index as u32, light, photons_per_axis);
        photons_done += u64::from(photons_per_axis).pow(2);
        let cells = BakedCells {
            layout: &layout,
            values: &values,
            vectors: &vectors,
        };
        samples[index] = AdaptiveSample::from_baked(&cells, grey);
        baked[index] = true;
        (watch.progress)(BakeProgress {
            samples_done: done + 1,
            samples_total: lights.len(),
            photons_done,
        });
        if let Some(partial) = watch.partial
            && (done + 1).is_power_of_two()
            && done + 1 < lights.len()
        {
            let grid = AdaptiveGrid::new(shape, grey, samples.clone());
            partial(CausticVolume::from_adaptive(header.clone(), grid)?.with_baked(baked.clone()));
        }
    }
    Ok(CausticVolume::from_adaptive(
        header,
        AdaptiveGrid::new(shape, grey, samples),
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::icosphere;

    /// A unit glass ball, its BVH, and directional bake settings.
    fn glass_ball() -> (Mesh, MeshBvh, BakeSettings, Material) {
        let mesh = icosphere("ball", 1.0, 2);
        let bvh = MeshBvh::build(Arc::new(mesh.clone()));
        let settings = BakeSettings {
            quantity: DepositQuantity::Directional,
            ..BakeSettings::default()
        };
        let material = Material::Dielectric {
            ior: 1.5,
            absorption: Vec3::ZERO,
        };
        (mesh, bvh, settings, material)
    }

    /// Per-thread tables and the shared table give the same light, on a grid and on
    /// shells (whose cells near the centre are the contended ones).
    #[test]
    fn shared_and_per_thread_tables_bake_the_same_sample() {
        let (mesh, bvh, settings, material) = glass_ball();
        let layouts = [
            LayoutDescription::Grid {
                resolution: 20,
                half_extent: 2.0,
            },
            LayoutDescription::Shells {
                radii: vec![0.5, 1.0, 1.5, 2.0],
                direction_level: 2,
            },
        ];
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
        for description in layouts {
            let layout = description.build().expect("layout");
            let outward = outward_directions(&layout, settings.quantity);
            let bake = |per_thread_limit_bytes| {
                let baker = Baker {
                    bvh: &bvh,
                    material,
                    settings: &settings,
                    sphere: (Vec3A::ZERO, 1.0),
                    solid_core: solid_core_radius(&mesh, Vec3A::ZERO),
                    per_thread_limit_bytes,
                    ray_recorder: None,
                };
                pool.install(|| baker.bake_light_sample(&layout, &outward, 0, Vec3A::Y, 100))
            };
            let (per_thread, shared) = (bake(usize::MAX), bake(0));
            assert_eq!(per_thread, shared, "{description:?}");
            assert!(per_thread.0.iter().any(|v| v[0] > 0.0), "the sample holds light");
        }
    }

    /// The recorded photon rays are the bake's: every photon's first ray leaves the
    /// disk along the light, in packets of 16 consecutive photons; the later ones start
    /// on the ball; and the record does not depend on the thread count.
    #[test]
    fn photon_ray_packets_record_the_bakes_rays() {
        let (_, bvh, settings, material) = glass_ball();
        let settings = BakeSettings {
            photons_per_sample: 1024,
            ..settings
        };
        let record = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            pool.install(|| photon_ray_packets(&bvh, material, &settings, Vec3A::Y))
                .expect("rays")
        };
        let packets = record(2);
        assert_eq!(packets, record(1), "the same rays on one thread and two");
        let along_light = |ray: &(Vec3A, Vec3A)| ray.1.abs_diff_eq(-Vec3A::Y, 1e-6);
        let first: Vec<_> = packets.iter().flatten().filter(|ray| along_light(ray)).collect();
        assert_eq!(first.len(), 1024, "one first ray per photon");
        assert!(
            packets
                .iter()
                .all(|packet| !packet.is_empty() && packet.len() <= MAX_PACKET_RAYS)
        );
        assert!(
            packets
                .iter()
                .filter(|packet| packet.iter().all(along_light))
                .all(|p| p.len() == 16)
        );
        for (origin, direction) in packets.iter().flatten().filter(|ray| !along_light(ray)) {
            assert!(
                (origin.length() - 1.0).abs() < 0.05,
                "a bounce starts on the ball: {origin}"
            );
            assert!(direction.is_normalized(), "{direction}");
        }
        assert!(
            packets.iter().flatten().count() > 2 * 1024,
            "photons refract in and out"
        );
    }

    /// Cutting the solid core out of the tracks changes no value a point outside the
    /// object reads, on a grid and on shells, and empties the cells at the centre.
    #[test]
    fn the_solid_core_changes_nothing_read_outside_the_object() {
        let (mesh, bvh, settings, material) = glass_ball();
        let solid_core = solid_core_radius(&mesh, Vec3A::ZERO);
        assert!(solid_core > 0.9, "core radius {solid_core}");
        let layouts = [
            LayoutDescription::Grid {
                resolution: 20,
                half_extent: 2.0,
            },
            LayoutDescription::Shells {
                radii: vec![0.25, 0.5, 0.75, 1.0, 1.5, 2.0],
                direction_level: 2,
            },
        ];
        for description in layouts {
            let layout = description.build().expect("layout");
            assert!(layout.unread_radius(solid_core) > 0.4, "{description:?}");
            let outward = outward_directions(&layout, settings.quantity);
            let bake = |solid_core| {
                let baker = Baker {
                    bvh: &bvh,
                    material,
                    settings: &settings,
                    sphere: (Vec3A::ZERO, 1.0),
                    solid_core,
                    per_thread_limit_bytes: usize::MAX,
                    ray_recorder: None,
                };
                baker.bake_light_sample(&layout, &outward, 0, Vec3A::new(0.3, 1.0, 0.2).normalize(), 200)
            };
            let (all, cut) = (bake(0.0), bake(solid_core));
            // Points on and outside the ball's surface (its vertices lie at radius 1,
            // its faces a little inside), in many directions.
            let mut compared = 0;
            for i in 0..2000u32 {
                let direction = Vec3A::new(
                    unit_float(hash(i, 1, 0)) - 0.5,
                    unit_float(hash(i, 2, 0)) - 0.5,
                    unit_float(hash(i, 3, 0)) - 0.5,
                )
                .normalize_or(Vec3A::Y);
                let point = direction * (solid_core + 0.9 * unit_float(hash(i, 4, 0)));
                let Some(weights) = layout.interpolation(point) else {
                    continue;
                };
                let read = |(values, vectors): &(Vec<[f32; 3]>, Vec<[f32; 3]>)| {
                    let value: Vec3 = weights.iter().map(|(c, w)| Vec3::from(values[c as usize]) * w).sum();
                    let vector: Vec3 = weights.iter().map(|(c, w)| Vec3::from(vectors[c as usize]) * w).sum();
                    (value, vector)
                };
                let ((value, vector), (cut_value, cut_vector)) = (read(&all), read(&cut));
                let scale = value.length().max(1e-3);
                assert!(
                    (value - cut_value).length() <= 1e-4 * scale && (vector - cut_vector).length() <= 1e-4 * scale,
                    "{description:?} at {point}: {value} / {vector} from every track, {cut_value} / {cut_vector} without the core's"
                );
                compared += 1;
            }
            assert!(compared > 1000, "{compared} points compared");
            // The cells at the centre held light, and now hold none.
            let centre = layout.interpolation(Vec3A::splat(0.01)).expect("centre");
            let centre_light = |values: &[[f32; 3]]| centre.iter().map(|(c, w)| values[c as usize][0] * w).sum::<f32>();
            assert!(
                centre_light(&all.0) > 0.0 && centre_light(&cut.0) == 0.0,
                "{description:?}"
            );
        }
    }

    /// One lit cell reaches one brick of eight; a vector alone counts as reached.
    #[test]
    fn reached_fractions_count_cells_and_bricks() {
        let grid = GridLayout {
            resolution: 8,
            half_extent: 1.0,
        };
        let mut values = vec![[0.0; 3]; 512];
        let mut vectors = vec![[0.0; 3]; 512];
        values[0] = [1.0, 0.0, 0.0];
        assert_eq!(reached_fractions(&grid, &values, &[]), (1.0 / 512.0, 1.0 / 8.0));
        vectors[511] = [0.0, 0.0, -1.0];
        assert_eq!(reached_fractions(&grid, &values, &vectors), (2.0 / 512.0, 2.0 / 8.0));
    }
}
