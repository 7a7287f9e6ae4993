//! Four triangles stored lane by lane, intersected with one ray at once: the
//! Möller-Trumbore test in the form with the geometric normal precomputed (as obvhs's
//! `RtTriangle` and madmann91's BVH tutorial write it), run on 4-wide SIMD lanes.
//!
//! A leaf of the mesh BVH is one packet; a leaf with fewer than four triangles repeats
//! its last one, which changes no closest hit.

use glam::{Vec2, Vec3A, Vec4};

use super::accel::LocalHit;
use super::wide_bvh::TraceRay;

/// Up to four triangles: per lane a vertex `v0`, the edges `e1 = v0 - v1` and
/// `e2 = v2 - v0`, the unnormalised normal `e1 x e2`, and the triangle's index in its
/// mesh.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct TrianglePacket {
    v0: [Vec4; 3],
    e1: [Vec4; 3],
    e2: [Vec4; 3],
    normal: [Vec4; 3],
    triangles: [u32; 4],
}

impl TrianglePacket {
    /// Packs one to four triangles, given as (mesh index, corner positions).
    pub fn new(triangles: &[(u32, [Vec3A; 3])]) -> Self {
        assert!((1..=4).contains(&triangles.len()), "a packet holds 1 to 4 triangles");
        let mut packet = Self {
            v0: [Vec4::ZERO; 3],
            e1: [Vec4::ZERO; 3],
            e2: [Vec4::ZERO; 3],
            normal: [Vec4::ZERO; 3],
            triangles: [0; 4],
        };
        for lane in 0..4 {
            let (index, [a, b, c]) = triangles[lane.min(triangles.len() - 1)];
            let (e1, e2) = (a - b, c - a);
            let normal = e1.cross(e2);
            for axis in 0..3 {
                packet.v0[axis][lane] = a[axis];
                packet.e1[axis][lane] = e1[axis];
                packet.e2[axis][lane] = e2[axis];
                packet.normal[axis][lane] = normal[axis];
            }
            packet.triangles[lane] = index;
        }
        packet
    }

    /// Closest hit with `t` in `[ray.t_min, t_max]`, both faces.
    #[inline(always)]
    pub fn intersect(&self, ray: &TraceRay, t_max: f32) -> Option<LocalHit> {
        let (t, u, v, valid) = self.lanes(ray, t_max);
        if valid == 0 {
            return None;
        }
        let t = t.to_array();
        let mut best = valid.trailing_zeros() as usize;
        let mut rest = valid & (valid - 1);
        while rest != 0 {
            let lane = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if t[lane] < t[best] {
                best = lane;
            }
        }
        Some(self.hit_of(best, t[best], (u, v)))
    }

    /// The hit of lane `lane`'s triangle with `t` in `[ray.t_min, ray.t_max]`, if the
    /// ray hits it: what [`Self::intersect`] reports when that triangle is the nearest.
    #[inline]
    pub fn intersect_lane(&self, ray: &TraceRay, lane: usize) -> Option<LocalHit> {
        let (t, u, v, valid) = self.lanes(ray, ray.t_max);
        (valid & (1 << lane) != 0).then(|| self.hit_of(lane, t[lane], (u, v)))
    }

    /// The triangles' indices in their mesh, lane by lane.
    pub fn triangles(&self) -> [u32; 4] {
        self.triangles
    }

    /// The hit of lane `lane` at distance `t`, given every lane's barycentrics.
    #[inline(always)]
    fn hit_of(&self, lane: usize, t: f32, (u, v): (Vec4, Vec4)) -> LocalHit {
        // The stored normal is (a - b) x (c - a); its negation is (b - a) x (c - a)
        // exactly (negating an operand of a product negates the rounded product), but
        // for the sign of a zero component.
        let [nx, ny, nz] = self.normal;
        LocalHit {
            t,
            triangle: self.triangles[lane],
            barycentric: Vec2::new(u[lane], v[lane]),
            geometric: -Vec3A::new(nx[lane], ny[lane], nz[lane]),
        }
    }

    /// True when any triangle is hit with `t` in `[ray.t_min, ray.t_max]`.
    #[inline(always)]
    pub fn occludes(&self, ray: &TraceRay) -> bool {
        self.lanes(ray, ray.t_max).3 != 0
    }

    /// Per lane: distance, the two barycentrics, and a bit mask of lanes hit.
    #[inline(always)]
    fn lanes(&self, ray: &TraceRay, t_max: f32) -> (Vec4, Vec4, Vec4, u32) {
        let [ox, oy, oz] = ray.origin.to_array().map(Vec4::splat);
        let [dx, dy, dz] = ray.direction.to_array().map(Vec4::splat);
        let [nx, ny, nz] = self.normal;
        let (cx, cy, cz) = (self.v0[0] - ox, self.v0[1] - oy, self.v0[2] - oz);
        // r = d x c
        let rx = dy * cz - dz * cy;
        let ry = dz * cx - dx * cz;
        let rz = dx * cy - dy * cx;
        let det = nx * dx + ny * dy + nz * dz;
        let inverse = Vec4::ONE / det;
        let u = (rx * self.e2[0] + ry * self.e2[1] + rz * self.e2[2]) * inverse;
        let v = (rx * self.e1[0] + ry * self.e1[1] + rz * self.e1[2]) * inverse;
        let w = Vec4::ONE - u - v;
        let t = (nx * cx + ny * cy + nz * cz) * inverse;
        let inside = u.cmpge(Vec4::ZERO) & v.cmpge(Vec4::ZERO) & w.cmpge(Vec4::ZERO);
        let in_range = t.cmpge(Vec4::splat(ray.t_min)) & t.cmple(Vec4::splat(t_max));
        let valid = inside & in_range & det.cmpne(Vec4::ZERO);
        (t, u, v, valid.bitmask())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_of_four_stacked_triangles_wins() {
        let triangle = |z: f32| {
            [
                Vec3A::new(0.0, 0.0, z),
                Vec3A::new(1.0, 0.0, z),
                Vec3A::new(0.0, 1.0, z),
            ]
        };
        let packet = TrianglePacket::new(&[(7, triangle(-3.0)), (8, triangle(-1.0)), (9, triangle(-2.0))]);
        let ray = TraceRay::new(Vec3A::new(0.2, 0.5, 1.0), Vec3A::NEG_Z, 0.0, f32::INFINITY);
        let hit = packet
            .intersect(&ray, f32::INFINITY)
            .expect("the ray crosses all three");
        assert_eq!(hit.triangle, 8);
        let [a, b, c] = triangle(-1.0);
        assert_eq!(
            hit.geometric,
            (b - a).cross(c - a),
            "the hit's normal is (b - a) x (c - a)"
        );
        assert!((hit.t - 2.0).abs() < 1e-6);
        assert!((hit.barycentric - Vec2::new(0.2, 0.5)).length() < 1e-6);
        assert!(packet.intersect(&ray, 1.5).is_none(), "t_max cuts every hit off");
        let beside = TraceRay::new(Vec3A::new(0.8, 0.8, 1.0), Vec3A::NEG_Z, 0.0, f32::INFINITY);
        assert!(!packet.occludes(&beside), "(0.8, 0.8) is outside u + v <= 1");
    }
}
