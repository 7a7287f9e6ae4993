//! Motion: the fixed-step frame clock and simple procedural animation components
//! (spinning about an axis, orbiting a centre) with the system that applies them.

use bevy_ecs::prelude::*;
use glam::{Quat, Vec3};

use super::{FrameClock, Transform};

/// Spins an entity about an axis through its own origin.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
#[require(Transform)]
pub struct Spin {
    /// Unit rotation axis in the parent's frame.
    pub axis: Vec3,
    /// Angular speed in radians per second.
    pub radians_per_second: f32,
    /// Orientation at time 0.
    pub base_rotation: Quat,
}

/// Moves an entity on a circle about `center`, in the plane normal to `axis`.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
#[require(Transform)]
pub struct Orbit {
    /// Centre of the circle, in the parent's frame (metres).
    pub center: Vec3,
    /// Unit axis of the circle.
    pub axis: Vec3,
    /// Offset from the centre at time 0 (metres); its length is the radius.
    pub start_offset: Vec3,
    /// Angular speed in radians per second.
    pub radians_per_second: f32,
}

/// Advances the frame clock by one fixed step.
pub fn advance_clock(mut clock: ResMut<FrameClock>) {
    clock.frame += 1;
    clock.time_seconds += f64::from(clock.step_seconds);
}

/// Applies [`Spin`] and [`Orbit`] for the current clock time. Both are functions of
/// the absolute time, not integrated per step, so a pose never drifts.
pub fn apply_motion(
    clock: Res<FrameClock>,
    mut moving: Query<(Option<&Spin>, Option<&Orbit>, &mut Transform), Or<(With<Spin>, With<Orbit>)>>,
) {
    let time = clock.time_seconds as f32;
    for (spin, orbit, mut transform) in &mut moving {
        if let Some(spin) = spin {
            transform.rotation = Quat::from_axis_angle(spin.axis, spin.radians_per_second * time) * spin.base_rotation;
        }
        if let Some(orbit) = orbit {
            let turn = Quat::from_axis_angle(orbit.axis, orbit.radians_per_second * time);
            transform.translation = orbit.center + turn * orbit.start_offset;
        }
    }
}
