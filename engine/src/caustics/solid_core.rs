//! The solid core of a specular object: the largest ball around its caustic volume's
//! centre that lies inside the object's material, and the part of each photon track
//! outside it.
//!
//! The renderer reads a volume only at diffuse hits (Wyman, Hansen and Shirley 2004,
//! sec. 5), and a diffuse surface cannot lie inside solid glass or metal. So the cells
//! that only points inside the core read are never read, and the tracks of photons
//! through the core need not be deposited (sec. 4.2). The bake skips them; what every
//! point outside the core reads does not change. This is where shells cost the most:
//! their cells are smallest near the centre, and a track through the centre crosses
//! the most faces.
//!
//! A diffuse surface that cuts into an object's core (a floor through a glass ball)
//! would read there only the light of the tracks outside it. The paper bakes each object
//! alone and reads its volume outside it, which this keeps.
//!
//! Whether the centre is in the material is decided by the mesh's generalised winding
//! number there (Jacobson, Kavan and Sorkine-Hornung 2013, "Robust Inside-Outside
//! Segmentation using Generalized Winding Numbers"): about 1 inside a closed mesh,
//! 0 outside it or in a cavity, and in between for an open mesh, which has no core.

use arrayvec::ArrayVec;
use glam::Vec3A;

use crate::geometry::Mesh;

/// How far from 1 (in magnitude) the winding number may be for the centre to count as
/// inside: a closed mesh gives 1 to rounding, an open one misses by far more.
const WINDING_TOLERANCE: f64 = 1e-3;

/// Share of the distance to the surface kept as the core's radius, for rounding.
const RADIUS_MARGIN: f32 = 1.0 - 1e-4;

/// The radius of the largest ball around `centre` inside `mesh`'s material (the
/// distance to its nearest triangle), or 0 when `centre` is not inside it: outside
/// the mesh, in a cavity, or where the mesh is not closed.
pub(crate) fn solid_core_radius(mesh: &Mesh, centre: Vec3A) -> f32 {
    let corners = |triangle: &[u32; 3]| triangle.map(|i| Vec3A::from(mesh.positions[i as usize]) - centre);
    let winding: f64 = mesh
        .triangles
        .iter()
        .map(|triangle| solid_angle(corners(triangle)))
        .sum::<f64>()
        / (4.0 * std::f64::consts::PI);
    let inside = (winding.abs() - 1.0).abs() < WINDING_TOLERANCE;
    if !inside {
        return 0.0;
    }
    let nearest = mesh
        .triangles
        .iter()
        .map(|triangle| distance_to_triangle(corners(triangle)))
        .fold(f32::INFINITY, f32::min);
    if nearest.is_finite() {
        nearest * RADIUS_MARGIN
    } else {
        0.0
    }
}

/// The signed solid angle a triangle with corners `[a, b, c]` (relative to the eye)
/// subtends (Van Oosterom and Strackee 1983): positive when the triangle faces away
/// from the eye (its corners run counter-clockwise seen from beyond it), as a closed
/// mesh's outward triangles do seen from inside.
fn solid_angle([a, b, c]: [Vec3A; 3]) -> f64 {
    let [a, b, c] = [a, b, c].map(|v| v.as_dvec3());
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let numerator = a.dot(b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * numerator.atan2(denominator)
}

/// Distance from the origin to the triangle `[a, b, c]` (Ericson, "Real-Time Collision
/// Detection", 5.1.5: the closest point by the Voronoi region it falls in).
fn distance_to_triangle([a, b, c]: [Vec3A; 3]) -> f32 {
    let p = Vec3A::ZERO;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a.length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3))).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6))).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))).length();
    }
    let denominator = va + vb + vc;
    if denominator.abs() <= f32::MIN_POSITIVE {
        // A degenerate triangle: its nearest corner.
        return a.length().min(b.length()).min(c.length());
    }
    let (v, w) = (vb / denominator, vc / denominator);
    (a + ab * v + ac * w).length()
}

/// The parts of the segment from `start` to `end` (relative to the core's centre)
/// outside the ball of radius `radius`: the whole segment, or the one or two pieces
/// left when the ball is cut out.
pub(crate) fn outside_ball(start: Vec3A, end: Vec3A, radius: f32) -> ArrayVec<(Vec3A, Vec3A), 2> {
    let mut parts = ArrayVec::new();
    if radius <= 0.0 {
        parts.push((start, end));
        return parts;
    }
    let delta = end - start;
    let (a, b, c) = (
        delta.length_squared(),
        start.dot(delta),
        start.length_squared() - radius * radius,
    );
    let discriminant = b * b - a * c;
    if a <= 0.0 || discriminant <= 0.0 {
        parts.push((start, end));
        return parts;
    }
    let root = discriminant.sqrt();
    let (enter, leave) = ((-b - root) / a, (-b + root) / a);
    if leave <= 0.0 || enter >= 1.0 {
        parts.push((start, end));
        return parts;
    }
    if enter > 0.0 {
        parts.push((start, start + delta * enter));
    }
    if leave < 1.0 {
        parts.push((start + delta * leave, end));
    }
    parts
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::geometry::shapes::{cuboid, icosphere};

    #[test]
    fn a_closed_ball_has_a_core_out_to_its_nearest_face() {
        let ball = icosphere("ball", 1.0, 3);
        let radius = solid_core_radius(&ball, Vec3A::ZERO);
        // The nearest point of a level-3 icosphere is a face centre, just inside 1.
        assert!(radius > 0.98 && radius < 1.0, "core radius {radius}");
        // Off centre, the core reaches the nearer side.
        let shifted = solid_core_radius(&ball, Vec3A::new(0.5, 0.0, 0.0));
        assert!(shifted > 0.48 && shifted < 0.5, "core radius {shifted}");
    }

    #[test]
    fn no_core_outside_in_a_cavity_or_in_an_open_mesh() {
        let ball = icosphere("ball", 1.0, 2);
        assert_eq!(solid_core_radius(&ball, Vec3A::new(2.0, 0.0, 0.0)), 0.0);
        // A hollow ball: an outer surface and an inner one facing the cavity.
        let mut hollow = icosphere("hollow", 1.0, 2);
        let inner = icosphere("inner", 0.5, 2);
        let offset = hollow.positions.len() as u32;
        hollow.positions.extend(&inner.positions);
        hollow.triangles.extend(
            inner
                .triangles
                .iter()
                .map(|&[a, b, c]| [a + offset, c + offset, b + offset]),
        );
        assert_eq!(solid_core_radius(&hollow, Vec3A::ZERO), 0.0);
        // Inside the shell's material, between the two surfaces, there is a core.
        let between = solid_core_radius(&hollow, Vec3A::new(0.75, 0.0, 0.0));
        assert!(between > 0.2 && between < 0.25, "core radius {between}");
        // A box without its top.
        let mut open = cuboid("open", Vec3::ONE);
        open.triangles.truncate(10);
        assert_eq!(solid_core_radius(&open, Vec3A::ZERO), 0.0);
    }

    #[test]
    fn segments_lose_exactly_their_part_in_the_ball() {
        let through = outside_ball(Vec3A::new(-2.0, 0.0, 0.0), Vec3A::new(2.0, 0.0, 0.0), 1.0);
        assert_eq!(through.len(), 2);
        assert!((through[0].1 - Vec3A::new(-1.0, 0.0, 0.0)).length() < 1e-6);
        assert!((through[1].0 - Vec3A::new(1.0, 0.0, 0.0)).length() < 1e-6);
        // Starting inside: only the part after leaving.
        let leaving = outside_ball(Vec3A::ZERO, Vec3A::new(0.0, 3.0, 0.0), 1.0);
        assert_eq!(leaving.len(), 1);
        assert!((leaving[0].0 - Vec3A::new(0.0, 1.0, 0.0)).length() < 1e-6);
        // Wholly inside: nothing; missing or without a core: everything.
        assert!(outside_ball(Vec3A::splat(0.1), Vec3A::splat(-0.1), 1.0).is_empty());
        let (a, b) = (Vec3A::new(-2.0, 1.5, 0.0), Vec3A::new(2.0, 1.5, 0.0));
        assert_eq!(outside_ball(a, b, 1.0).as_slice(), &[(a, b)]);
        assert_eq!(outside_ball(a, b, 0.0).as_slice(), &[(a, b)]);
    }
}
