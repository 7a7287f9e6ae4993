//! What an entity is: its mesh, its material, a camera or a light, and where in the
//! source file it came from.

use bevy_ecs::prelude::*;
use glam::Vec3;

use super::{MeshId, Transform};

/// The mesh an entity renders, by its id in the [`MeshStore`](super::MeshStore).
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
#[require(Transform)]
pub struct MeshRef(pub MeshId);

/// How a surface scatters light.
///
/// The mapping from glTF is in [`crate::import`]: transmission > 0 gives a dielectric,
/// metallic 1 with low roughness a mirror metal, everything else Lambertian diffuse.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub enum Material {
    /// Lambertian: outgoing radiance `albedo / pi * E * cos(theta)`.
    Diffuse {
        /// Reflectance per channel, in [0, 1].
        albedo: Vec3,
    },
    /// Perfect mirror whose reflection is tinted by `reflectance`.
    Metal {
        /// Reflectance per channel, in [0, 1].
        reflectance: Vec3,
    },
    /// Smooth glass-like interface: Fresnel reflection and Snell refraction, with
    /// Beer-Lambert absorption inside.
    Dielectric {
        /// Index of refraction relative to the surrounding air.
        ior: f32,
        /// Absorption coefficient inside the medium, 1/m per channel.
        absorption: Vec3,
    },
}

impl Material {
    /// True for the materials that bend or bounce light into caustics
    /// (mirror metals and dielectrics).
    pub fn is_specular(&self) -> bool {
        !matches!(self, Material::Diffuse { .. })
    }
}

/// Radiance (W/m^2/sr, linear RGB) a surface gives off on both sides, on top of what
/// it reflects: glTF's `emissiveFactor` times `KHR_materials_emissive_strength`. It is
/// seen by the camera and in mirrors and glass; it lights nothing else.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Emission(pub Vec3);

/// A pinhole camera looking down its local -Z axis with +Y up (the glTF convention).
/// The aspect ratio comes from the output image.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
#[require(Transform)]
pub struct Camera {
    /// Vertical field of view in radians.
    pub vertical_fov: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            vertical_fov: 45f32.to_radians(),
        }
    }
}

/// Marks the camera the frame is traced from.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct MainCamera;

/// A light infinitely far away whose light travels along the entity's local -Z axis
/// (the glTF `KHR_lights_punctual` convention); the direction toward the light, `L`
/// in the paper, is therefore the entity's +Z axis.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
#[require(Transform)]
pub struct DirectionalLight {
    /// Irradiance in W/m^2 on a surface facing the light (the glTF `intensity`).
    pub irradiance: f32,
    /// Linear RGB colour multiplying the irradiance.
    pub color: Vec3,
}

/// Gives a [`DirectionalLight`] a size: light arrives uniformly from a cone of this
/// angular radius about its direction (the sun's is 0.0047 rad). Caustics blur with it
/// (sampled over the cone by the light-sample selection and by the photon map); direct
/// light and shadows stay those of the cone's axis.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct SunDisk {
    /// Half-angle of the cone (radians, 0 to 0.5).
    pub angular_radius: f32,
}

/// Where an entity came from: the file and the element in it (e.g. "node 3 'Ball'").
#[derive(Component, Clone, Debug, PartialEq, Eq)]
pub struct SourceElement(pub String);
