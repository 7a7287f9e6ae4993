//! Procedural terrain: a heightfield mesh of fractal value noise with smooth normals,
//! the complex receiver of the paper's figure 9 (caustics on slopes and in valleys).
//! Deterministic: the noise lattice is hashed from integer coordinates and a seed.

use glam::{Vec2, Vec3};

use super::Mesh;

/// What a [`heightfield`] looks like.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TerrainSettings {
    /// Half the side of the square it covers, centred on the origin in XZ (m).
    pub half_size: f32,
    /// Quads per side: the mesh has `2 * cells^2` triangles.
    pub cells: u32,
    /// Height of the coarsest octave (m); the total stays within +-2 times it.
    pub amplitude: f32,
    /// Wavelength of the coarsest octave (m).
    pub wavelength: f32,
    /// Number of octaves, each of half the wavelength and half the amplitude.
    pub octaves: u32,
    /// Lattice seed.
    pub seed: u64,
}

impl Default for TerrainSettings {
    fn default() -> Self {
        Self {
            half_size: 8.0,
            cells: 240,
            amplitude: 0.8,
            wavelength: 4.0,
            octaves: 6,
            seed: 7,
        }
    }
}

/// A value in [0, 1) hashed from a lattice point (SplitMix64 finaliser).
fn lattice_value(x: i32, z: i32, seed: u64) -> f32 {
    let mut h = seed ^ (x as u32 as u64) << 32 ^ (z as u32 as u64);
    h = h.wrapping_add(0x9E37_79B9_7F4A_7C15);
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Value noise in [-1, 1] with a quintic fade (continuous slope, so smooth normals).
fn value_noise(p: Vec2, seed: u64) -> f32 {
    let cell = p.floor();
    let f = p - cell;
    let fade = f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
    let (x, z) = (cell.x as i32, cell.y as i32);
    let corner = |dx: i32, dz: i32| lattice_value(x + dx, z + dz, seed);
    let bottom = corner(0, 0) + (corner(1, 0) - corner(0, 0)) * fade.x;
    let top = corner(0, 1) + (corner(1, 1) - corner(0, 1)) * fade.x;
    2.0 * (bottom + (top - bottom) * fade.y) - 1.0
}

/// Terrain height (m) at horizontal position `(x, z)`.
pub fn terrain_height(settings: &TerrainSettings, x: f32, z: f32) -> f32 {
    let mut height = 0.0;
    let (mut amplitude, mut frequency) = (settings.amplitude, 1.0 / settings.wavelength);
    for octave in 0..settings.octaves {
        height += amplitude * value_noise(Vec2::new(x, z) * frequency, settings.seed + u64::from(octave));
        amplitude *= 0.5;
        frequency *= 2.0;
    }
    height
}

/// The heightfield as an indexed mesh facing +Y, with area-weighted smooth normals.
pub fn heightfield(name: &str, settings: &TerrainSettings) -> Mesh {
    let n = settings.cells.max(1);
    let step = 2.0 * settings.half_size / n as f32;
    let positions: Vec<Vec3> = (0..=n)
        .flat_map(|row| (0..=n).map(move |column| (row, column)))
        .map(|(row, column)| {
            let x = -settings.half_size + column as f32 * step;
            let z = -settings.half_size + row as f32 * step;
            Vec3::new(x, terrain_height(settings, x, z), z)
        })
        .collect();
    let index = |row: u32, column: u32| row * (n + 1) + column;
    let triangles = (0..n)
        .flat_map(|row| (0..n).map(move |column| (row, column)))
        .flat_map(|(row, column)| {
            let (a, b) = (index(row, column), index(row, column + 1));
            let (c, d) = (index(row + 1, column), index(row + 1, column + 1));
            // Counter-clockwise seen from above (+Y): z grows with the row.
            [[a, c, d], [a, d, b]]
        })
        .collect();
    Mesh::with_smooth_normals(name, positions, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heightfield_faces_up_and_is_deterministic() {
        let settings = TerrainSettings {
            cells: 32,
            ..TerrainSettings::default()
        };
        let mesh = heightfield("t", &settings);
        assert_eq!(mesh.triangles.len(), 2 * 32 * 32);
        assert_eq!(mesh, heightfield("t", &settings));
        assert!(mesh.normals.iter().all(|n| n.y > 0.2 && n.is_normalized()));
        let heights = mesh.positions.iter().map(|p| p.y.abs()).fold(0.0f32, f32::max);
        assert!(heights > 0.1 && heights < 2.0 * settings.amplitude, "{heights}");
    }
}
