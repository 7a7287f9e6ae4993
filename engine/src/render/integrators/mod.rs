//! Light transport behind one interface, separate from the pixel loop (as in pbrt-v4):
//! the pixel loop finds the first hits of its camera rays (in packets) and asks an
//! [`Integrator`] for the radiance along each.

mod normals;
mod whitted;

pub use normals::NormalsIntegrator;
pub use whitted::WhittedIntegrator;

use glam::{Vec3, Vec3A};

use super::{RenderScene, SurfaceHit};

/// Computes the radiance arriving along a ray.
pub trait Integrator: Sync {
    /// Radiance (W/m^2/sr, linear RGB) arriving at the ray's origin from `direction`
    /// (unit), given the ray's first hit (`None`: it leaves the scene).
    fn radiance_from_hit(&self, scene: &RenderScene, direction: Vec3A, hit: Option<SurfaceHit>) -> Vec3;

    /// Radiance (W/m^2/sr, linear RGB) arriving at `origin` from `direction` (unit).
    fn radiance(&self, scene: &RenderScene, origin: Vec3A, direction: Vec3A) -> Vec3 {
        self.radiance_from_hit(scene, direction, scene.intersect(origin, direction, f32::INFINITY))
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
