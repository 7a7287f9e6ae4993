//! Light transport behind one interface, separate from the pixel loop (as in pbrt-v4):
//! the pixel loop asks an [`Integrator`] for the radiance along a packet of camera
//! rays, which it traces together.

mod normals;
mod whitted;

pub use normals::NormalsIntegrator;
pub use whitted::{SegmentRecorder, WhittedIntegrator};

use glam::{Vec3, Vec3A};

use super::{RenderScene, SurfaceHit};

/// Computes the radiance arriving along rays.
pub trait Integrator: Sync {
    /// Radiance (W/m^2/sr, linear RGB) arriving along each ray `(origin, direction)`
    /// (unit directions) of a packet of at most
    /// [`MAX_PACKET_RAYS`](crate::render::MAX_PACKET_RAYS), as the pixel loop's
    /// neighbouring camera rays; written to `radiance`, one entry per ray.
    fn radiance_packet(&self, scene: &RenderScene, rays: &[(Vec3A, Vec3A)], radiance: &mut [Vec3]);

    /// [`Self::radiance_packet`] for camera rays whose first hits are known, as the
    /// pixel loop's rasterizer finds them: `hits[i]` is what
    /// [`RenderScene::intersect_packet`] gives ray `i`.
    fn radiance_packet_from_hits(
        &self,
        scene: &RenderScene,
        rays: &[(Vec3A, Vec3A)],
        hits: &[Option<SurfaceHit>],
        radiance: &mut [Vec3],
    );

    /// Radiance (W/m^2/sr, linear RGB) arriving at `origin` from `direction` (unit).
    fn radiance(&self, scene: &RenderScene, origin: Vec3A, direction: Vec3A) -> Vec3 {
        let mut radiance = [Vec3::ZERO];
        self.radiance_packet(scene, &[(origin, direction)], &mut radiance);
        radiance[0]
    }
}

/// The integrators a frame can be traced with (run-time switch in
/// [`RenderSettings`](crate::scene::RenderSettings)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum IntegratorKind {
    /// Direct light with shadow rays, mirror reflection and Fresnel refraction, plus
    /// the baked caustics.
    #[default]
    Whitted,
    /// The same, with caustics from a photon map built for the frame (the reference).
    PhotonMap(crate::render::PhotonMapSettings),
    /// Debug view: the shading normal mapped to colour.
    Normals,
}
