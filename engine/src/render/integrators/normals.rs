//! Debug view: shading normals as colours (`0.5 + 0.5 n`), background black.

use glam::{Vec3, Vec3A};

use super::Integrator;
use crate::render::{MAX_PACKET_RAYS, RenderScene, SurfaceHit};

/// Shows the world-space shading normal of the first hit.
#[derive(Clone, Copy, Debug, Default)]
pub struct NormalsIntegrator;

impl Integrator for NormalsIntegrator {
    fn radiance_packet(&self, scene: &RenderScene, rays: &[(Vec3A, Vec3A)], radiance: &mut [Vec3]) {
        let mut hits = [None; MAX_PACKET_RAYS];
        let hits = &mut hits[..rays.len()];
        scene.intersect_packet(rays, hits);
        self.radiance_packet_from_hits(scene, rays, hits, radiance);
    }

    fn radiance_packet_from_hits(
        &self,
        _scene: &RenderScene,
        _rays: &[(Vec3A, Vec3A)],
        hits: &[Option<SurfaceHit>],
        radiance: &mut [Vec3],
    ) {
        for (value, hit) in radiance.iter_mut().zip(hits) {
            *value = hit.map_or(Vec3::ZERO, |hit| Vec3::from(hit.shading_normal) * 0.5 + 0.5);
        }
    }
}
