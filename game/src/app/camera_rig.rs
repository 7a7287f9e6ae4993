//! The demo's camera: orbit around a target (drag to turn, scroll to zoom) or fly
//! (WASD moves the eye and the target together, mouse look turns the view about the
//! eye). Pure math on yaw, pitch and distance; the game state writes the result to
//! the main camera's transform each tick.

use engine::scene::Transform;
use glam::Vec3;

/// Pitch limit (radians), short of straight up or down.
const MAX_PITCH: f32 = 1.5;

/// An orbit/fly camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraRig {
    /// The point the camera looks at and orbits.
    pub target: Vec3,
    /// Angle about +Y of the eye around the target (radians).
    pub yaw: f32,
    /// Elevation of the eye above the target's horizontal plane (radians).
    pub pitch: f32,
    /// Eye-to-target distance (m).
    pub distance: f32,
}

impl CameraRig {
    /// The rig that reproduces a camera at `eye` looking along `forward`, orbiting
    /// the point `distance` ahead.
    pub fn from_view(eye: Vec3, forward: Vec3, distance: f32) -> Self {
        let forward = forward.normalize_or(Vec3::NEG_Z);
        let back = -forward;
        Self {
            target: eye + forward * distance,
            yaw: back.x.atan2(back.z),
            pitch: back.y.clamp(-1.0, 1.0).asin().clamp(-MAX_PITCH, MAX_PITCH),
            distance: distance.max(0.1),
        }
    }

    /// Eye position.
    pub fn eye(&self) -> Vec3 {
        let (sin_yaw, cos_yaw) = self.yaw.sin_cos();
        let (sin_pitch, cos_pitch) = self.pitch.sin_cos();
        self.target + Vec3::new(sin_yaw * cos_pitch, sin_pitch, cos_yaw * cos_pitch) * self.distance
    }

    /// The camera transform (looking from the eye at the target).
    pub fn transform(&self) -> Transform {
        Transform::looking_at(self.eye(), self.target, Vec3::Y)
    }

    /// Turns the eye about the target by `yaw` and `pitch` radians.
    pub fn orbit(&mut self, yaw: f32, pitch: f32) {
        self.yaw += yaw;
        self.pitch = (self.pitch + pitch).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Multiplies the distance by `factor` (kept within 0.2 m to 200 m).
    pub fn zoom(&mut self, factor: f32) {
        self.distance = (self.distance * factor).clamp(0.2, 200.0);
    }

    /// Turns the view about the eye (mouse look): the target moves, the eye stays.
    pub fn look(&mut self, yaw: f32, pitch: f32) {
        let eye = self.eye();
        self.orbit(yaw, -pitch);
        // Keep the eye where it was: move the target to the other side.
        let offset = self.eye() - self.target;
        self.target = eye - offset;
    }

    /// Unit ground directions: along the view (flattened) and to its right.
    pub fn ground_axes(&self) -> (Vec3, Vec3) {
        let view = (self.target - self.eye()).normalize_or(Vec3::NEG_Z);
        let ahead = Vec3::new(view.x, 0.0, view.z).normalize_or(Vec3::NEG_Z);
        (ahead, ahead.cross(Vec3::Y))
    }

    /// Moves eye and target together: `forward` along the view (flattened to the
    /// ground), `right` across it, `up` vertically (metres).
    pub fn fly(&mut self, forward: f32, right: f32, up: f32) {
        let (ahead, side) = self.ground_axes();
        self.target += ahead * forward + side * right + Vec3::Y * up;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_view_round_trips_and_moves_as_asked() {
        let eye = Vec3::new(0.0, 3.0, 6.0);
        let forward = (Vec3::new(0.0, 0.7, 0.0) - eye).normalize();
        let mut rig = CameraRig::from_view(eye, forward, 6.0);
        assert!((rig.eye() - eye).length() < 1e-4, "{}", rig.eye());
        let target = rig.target;
        rig.orbit(0.5, 0.1);
        assert!(
            (rig.eye().distance(target) - 6.0).abs() < 1e-4,
            "orbit keeps the distance"
        );
        let before = rig.eye();
        rig.look(0.3, 0.2);
        assert!((rig.eye() - before).length() < 1e-4, "mouse look keeps the eye");
        rig.fly(1.0, 0.0, 0.0);
        assert!((rig.eye() - before).length() > 0.99, "flying moves the eye");
        rig.zoom(1e-6);
        assert_eq!(rig.distance, 0.2);
    }
}
