//! Specular optics shared by every light-transport code path: mirror reflection,
//! Snell refraction with total internal reflection, unpolarised Fresnel reflectance
//! and Beer-Lambert absorption.
//!
//! One copy, used by the Whitted tracer now and by the caustic bake and photon map
//! (Wyman, Hansen and Shirley 2004, sec. 4.2: "trace each photon through O with
//! specular physics") later, so the table and the reference agree on the physics.

use glam::{Vec3, Vec3A};

/// Mirror reflection of `incident` (pointing toward the surface) about `normal`.
#[inline]
pub fn reflect(incident: Vec3A, normal: Vec3A) -> Vec3A {
    incident - 2.0 * incident.dot(normal) * normal
}

/// Refraction of `incident` (unit, pointing toward the surface) through a surface whose
/// unit `normal` faces the incident side, with `eta` = n_incident / n_transmitted.
///
/// Returns `None` on total internal reflection.
#[inline]
pub fn refract(incident: Vec3A, normal: Vec3A, eta: f32) -> Option<Vec3A> {
    let cos_i = -incident.dot(normal);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t > 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some(eta * incident + (eta * cos_i - cos_t) * normal)
}

/// Unpolarised Fresnel reflectance of a dielectric interface (the average of the s and
/// p reflectances), for the cosine `cos_i` of the incidence angle (>= 0) and
/// `eta` = n_incident / n_transmitted. Returns 1 on total internal reflection.
#[inline]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    // With eta = n1/n2: r_s = (n1 cos_i - n2 cos_t)/(n1 cos_i + n2 cos_t), divided through by n2.
    let r_s = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_p = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_s * r_s + r_p * r_p)
}

/// Whether a ray travelling along `direction` hits the front (outward) side of a surface,
/// and its geometric and shading normals turned toward the side the ray comes from.
#[inline]
pub fn orient_normals(direction: Vec3A, geometric: Vec3A, shading: Vec3A) -> (bool, Vec3A, Vec3A) {
    let front = direction.dot(geometric) < 0.0;
    if front {
        (true, geometric, shading)
    } else {
        (false, -geometric, -shading)
    }
}

/// One stochastic scattering event at a dielectric interface: refraction with
/// probability `1 - F`, chosen when `u >= F` for `u` in [0, 1), else mirror reflection
/// (always on total internal reflection). `normal` faces the incident side and `eta` is
/// n_incident / n_transmitted. Returns the new unit direction and whether it reflected.
/// `u = 1` always refracts where refraction exists.
#[inline]
pub fn scatter_dielectric(direction: Vec3A, normal: Vec3A, eta: f32, u: f32) -> (Vec3A, bool) {
    let fresnel = fresnel_dielectric((-direction).dot(normal), eta);
    match refract(direction, normal, eta).filter(|_| u >= fresnel) {
        Some(refracted) => (refracted.normalize(), false),
        None => (reflect(direction, normal), true),
    }
}

/// Beer-Lambert transmittance over `distance` (m) through a medium with absorption
/// coefficient `absorption` (1/m per channel). Clear glass (no absorption, as glTF's
/// default) transmits everything without the three exponentials, which every ray
/// inside glass paid.
#[inline]
pub fn beer_transmittance(absorption: Vec3, distance: f32) -> Vec3 {
    if absorption == Vec3::ZERO {
        return Vec3::ONE;
    }
    (-absorption * distance).exp()
}

/// Absorption coefficient (1/m) from glTF `KHR_materials_volume`: light that travels
/// `attenuation_distance` metres keeps `attenuation_color` of its energy.
/// An infinite distance means no absorption.
pub fn absorption_from_attenuation(attenuation_color: Vec3, attenuation_distance: f32) -> Vec3 {
    if !attenuation_distance.is_finite() || attenuation_distance <= 0.0 {
        return Vec3::ZERO;
    }
    let clamped = attenuation_color.clamp(Vec3::splat(1e-6), Vec3::ONE);
    -Vec3::new(clamped.x.ln(), clamped.y.ln(), clamped.z.ln()) / attenuation_distance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_reflectance_matches_closed_form() {
        // ((n1 - n2) / (n1 + n2))^2 = 0.04 for glass in air.
        let f = fresnel_dielectric(1.0, 1.0 / 1.5);
        assert!((f - 0.04).abs() < 1e-6, "F(0) = {f}, expected 0.04");
        // Same from the inside.
        let f_inside = fresnel_dielectric(1.0, 1.5);
        assert!((f_inside - 0.04).abs() < 1e-6, "F_inside(0) = {f_inside}");
    }

    #[test]
    fn refraction_obeys_snell() {
        let theta_i = 40f32.to_radians();
        let incident = Vec3A::new(theta_i.sin(), -theta_i.cos(), 0.0);
        let refracted = refract(incident, Vec3A::Y, 1.0 / 1.5).expect("no TIR entering glass");
        let sin_t = refracted.x / refracted.length();
        assert!((sin_t - theta_i.sin() / 1.5).abs() < 1e-6, "sin_t = {sin_t}");
        assert!((refracted.length() - 1.0).abs() < 1e-6, "refracted not unit");
    }

    #[test]
    fn total_internal_reflection_above_critical_angle() {
        let critical = (1.0f32 / 1.5).asin();
        let above = critical + 0.01;
        let below = critical - 0.01;
        let dir = |a: f32| Vec3A::new(a.sin(), -a.cos(), 0.0);
        assert!(
            refract(dir(above), Vec3A::Y, 1.5).is_none(),
            "expected TIR above critical"
        );
        assert!(refract(dir(below), Vec3A::Y, 1.5).is_some(), "no TIR below critical");
        assert_eq!(fresnel_dielectric(above.cos(), 1.5), 1.0);
    }

    #[test]
    fn beer_absorption_round_trips_gltf_attenuation() {
        let sigma = absorption_from_attenuation(Vec3::new(0.5, 0.25, 1.0), 2.0);
        let t = beer_transmittance(sigma, 2.0);
        assert!((t - Vec3::new(0.5, 0.25, 1.0)).abs().max_element() < 1e-5, "{t}");
        assert_eq!(absorption_from_attenuation(Vec3::ONE, f32::INFINITY), Vec3::ZERO);
    }
}
