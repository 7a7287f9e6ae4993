//! Light transport behind one interface, separate from the pixel loop (as in pbrt-v4):
//! the pixel loop asks an [`Integrator`] for the radiance along a camera ray.

mod normals;
mod whitted;

pub use normals::NormalsIntegrator;
pub use whitted::WhittedIntegrator;

use glam::{Vec3, Vec3A};

use super::RenderScene;

/// Computes the radiance arriving along a ray.
pub trait Integrator: Sync {
    /// Radiance (W/m^2/sr, linear RGB) arriving at `origin` from `direction` (unit).
    fn radiance(&self, scene: &RenderScene, origin: Vec3A, direction: Vec3A) -> Vec3;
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
