//! Follows one deterministic specular path through the scene: refraction at
//! dielectrics (reflection on total internal reflection), reflection at metals, until
//! the path reaches a diffuse surface, leaves the scene or reaches the bounce limit.
//!
//! This is the geometric core of photon shooting (Wyman, Hansen and Shirley 2004,
//! sec. 4.2 step 2) without the Fresnel choice, and what the optics checks use to see
//! where a ray goes.

use glam::Vec3A;

use super::RenderScene;
use crate::optics::{orient_normals, reflect, scatter_dielectric};
use crate::scene::Material;

/// One event of a specular path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathVertex {
    /// Where the event happened (m).
    pub position: Vec3A,
    /// Unit direction of the path after the event.
    pub outgoing: Vec3A,
    /// True if the path reflected here (mirror, or total internal reflection).
    pub reflected: bool,
    /// The material of the surface.
    pub material: Material,
}

/// The specular events of the path from `origin` along `direction`, at most
/// `max_events`; the last vertex is the first non-specular hit, if any.
pub fn follow_specular_path(
    scene: &RenderScene,
    origin: Vec3A,
    direction: Vec3A,
    max_events: usize,
) -> Vec<PathVertex> {
    let mut path = Vec::new();
    let (mut origin, mut direction) = (origin, direction.normalize());
    while path.len() < max_events {
        let Some(hit) = scene.intersect(origin, direction, f32::INFINITY) else {
            break;
        };
        let material = scene.material(&hit, 0.0);
        let (front, geometric, normal) = orient_normals(direction, hit.geometric_normal, hit.shading_normal);
        let (outgoing, reflected) = match material {
            Material::Diffuse { .. } => {
                path.push(PathVertex {
                    position: hit.position,
                    outgoing: direction,
                    reflected: false,
                    material,
                });
                break;
            }
            Material::Metal { .. } => (reflect(direction, normal), true),
            Material::Dielectric { ior, .. } => {
                // u = 1: refract wherever refraction exists, reflect only on TIR.
                scatter_dielectric(direction, normal, if front { 1.0 / ior } else { ior }, 1.0)
            }
        };
        path.push(PathVertex {
            position: hit.position,
            outgoing,
            reflected,
            material,
        });
        let side = if reflected { geometric } else { -geometric };
        origin = hit.position + side * scene.ray_epsilon;
        direction = outgoing;
    }
    path
}
