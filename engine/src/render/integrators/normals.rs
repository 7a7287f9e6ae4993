//! Debug view: shading normals as colours (`0.5 + 0.5 n`), background black.

use glam::{Vec3, Vec3A};

use super::Integrator;
use crate::render::{RenderScene, SurfaceHit};

/// Shows the world-space shading normal of the first hit.
#[derive(Clone, Copy, Debug, Default)]
pub struct NormalsIntegrator;

impl Integrator for NormalsIntegrator {
    fn radiance_from_hit(&self, _: &RenderScene, _: Vec3A, hit: Option<SurfaceHit>) -> Vec3 {
        hit.map_or(Vec3::ZERO, |hit| Vec3::from(hit.shading_normal) * 0.5 + 0.5)
    }
}
