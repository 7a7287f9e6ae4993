//! Keyframed motion, as glTF animations store it: per-node translation, rotation and
//! scale tracks sampled with step, linear or cubic-spline interpolation, looping over
//! the animation's duration. The system sets the entity's [`Transform`] from the frame
//! clock's absolute time, so playback never drifts.

use bevy_ecs::prelude::*;
use glam::{Quat, Vec3};

use super::{FrameClock, Transform};

/// Keyframe count limit per track (refused above, before allocating more).
pub const MAX_KEYFRAMES: usize = 1 << 20;

/// How values between two keyframes are found (glTF `sampler.interpolation`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyframeInterpolation {
    /// Hold the earlier keyframe's value.
    Step,
    /// Linear (spherical-linear for rotations).
    Linear,
    /// Cubic Hermite spline; each keyframe stores in-tangent, value, out-tangent.
    CubicSpline,
}

/// Values a track can hold.
pub trait KeyframeValue: Copy + std::ops::Add<Output = Self> + std::ops::Mul<f32, Output = Self> {
    /// Interpolates linearly from `self` to `other`.
    fn blend(self, other: Self, t: f32) -> Self;
    /// Brings a spline result back to a valid value (unit length for rotations).
    fn tidy(self) -> Self;
}

impl KeyframeValue for Vec3 {
    fn blend(self, other: Self, t: f32) -> Self {
        self.lerp(other, t)
    }
    fn tidy(self) -> Self {
        self
    }
}

impl KeyframeValue for Quat {
    fn blend(self, other: Self, t: f32) -> Self {
        self.slerp(other, t)
    }
    fn tidy(self) -> Self {
        self.normalize()
    }
}

/// One animated property: increasing key times (s) and their values.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyframeTrack<T> {
    times: Vec<f32>,
    /// One value per key, or three (in-tangent, value, out-tangent) for splines.
    values: Vec<T>,
    interpolation: KeyframeInterpolation,
}

impl<T: KeyframeValue> KeyframeTrack<T> {
    /// A track, checked: at least one key, finite strictly increasing times, and as many
    /// values as the interpolation needs.
    pub fn new(times: Vec<f32>, values: Vec<T>, interpolation: KeyframeInterpolation) -> Result<Self, String> {
        if times.is_empty() {
            return Err("has no keyframes".into());
        }
        if times.len() > MAX_KEYFRAMES {
            return Err(format!(
                "has {} keyframes, above the limit of {MAX_KEYFRAMES}",
                times.len()
            ));
        }
        if let Some(i) = times.iter().position(|t| !t.is_finite() || *t < 0.0) {
            return Err(format!("key time {i} is {}, expected finite and >= 0", times[i]));
        }
        if let Some(i) = times.windows(2).position(|w| w[1] <= w[0]) {
            return Err(format!(
                "key times must increase, but key {} is not after key {i}",
                i + 1
            ));
        }
        let per_key = if interpolation == KeyframeInterpolation::CubicSpline {
            3
        } else {
            1
        };
        if values.len() != times.len() * per_key {
            return Err(format!(
                "has {} values for {} keys ({per_key} per key expected)",
                values.len(),
                times.len()
            ));
        }
        Ok(Self {
            times,
            values,
            interpolation,
        })
    }

    /// Key times (s).
    pub fn times(&self) -> &[f32] {
        &self.times
    }

    /// Values: one per key, or in-tangent, value, out-tangent per key for splines.
    pub fn values(&self) -> &[T] {
        &self.values
    }

    /// How values between keys are found.
    pub fn interpolation(&self) -> KeyframeInterpolation {
        self.interpolation
    }

    /// Time of the last key (s).
    pub fn end(&self) -> f32 {
        self.times[self.times.len() - 1]
    }

    fn value(&self, key: usize) -> T {
        match self.interpolation {
            KeyframeInterpolation::CubicSpline => self.values[3 * key + 1],
            _ => self.values[key],
        }
    }

    /// The value at time `t` (held constant before the first and after the last key).
    pub fn sample(&self, t: f32) -> T {
        let next = self.times.partition_point(|&key| key <= t);
        if next == 0 {
            return self.value(0);
        }
        if next == self.times.len() {
            return self.value(next - 1);
        }
        let key = next - 1;
        let span = self.times[next] - self.times[key];
        let s = (t - self.times[key]) / span;
        match self.interpolation {
            KeyframeInterpolation::Step => self.value(key),
            KeyframeInterpolation::Linear => self.value(key).blend(self.value(next), s),
            KeyframeInterpolation::CubicSpline => {
                let (s2, s3) = (s * s, s * s * s);
                let out_tangent = self.values[3 * key + 2] * span;
                let in_tangent = self.values[3 * next] * span;
                (self.value(key) * (2.0 * s3 - 3.0 * s2 + 1.0)
                    + out_tangent * (s3 - 2.0 * s2 + s)
                    + self.value(next) * (-2.0 * s3 + 3.0 * s2)
                    + in_tangent * (s3 - s2))
                    .tidy()
            }
        }
    }
}

/// Keyframed motion of one entity, looping every `duration` seconds; properties without
/// a track keep the entity's current value.
#[derive(Component, Clone, Debug, PartialEq, Default)]
#[require(Transform)]
pub struct KeyframeAnimation {
    /// Translation track.
    pub translation: Option<KeyframeTrack<Vec3>>,
    /// Rotation track.
    pub rotation: Option<KeyframeTrack<Quat>>,
    /// Scale track.
    pub scale: Option<KeyframeTrack<Vec3>>,
    /// Loop length (s): the end of the animation the tracks belong to.
    pub duration: f32,
}

impl KeyframeAnimation {
    /// Writes the pose at time `seconds` into `transform`.
    pub fn pose(&self, seconds: f64, transform: &mut Transform) {
        let t = if self.duration > 0.0 {
            seconds.rem_euclid(f64::from(self.duration)) as f32
        } else {
            0.0
        };
        if let Some(track) = &self.translation {
            transform.translation = track.sample(t);
        }
        if let Some(track) = &self.rotation {
            transform.rotation = track.sample(t);
        }
        if let Some(track) = &self.scale {
            transform.scale = track.sample(t);
        }
    }
}

/// Poses every keyframed entity for the current clock time.
pub fn apply_keyframes(clock: Res<FrameClock>, mut animated: Query<(&KeyframeAnimation, &mut Transform)>) {
    for (animation, mut transform) in &mut animated {
        animation.pose(clock.time_seconds, &mut transform);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_interpolate_hold_and_loop() {
        let linear = KeyframeTrack::new(
            vec![0.0, 1.0, 3.0],
            vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 2.0, 0.0)],
            KeyframeInterpolation::Linear,
        )
        .expect("valid");
        assert_eq!(linear.sample(0.5), Vec3::new(0.5, 0.0, 0.0));
        assert_eq!(linear.sample(2.0), Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(linear.sample(10.0), Vec3::new(1.0, 2.0, 0.0));
        let step =
            KeyframeTrack::new(vec![0.0, 1.0], vec![Vec3::ZERO, Vec3::X], KeyframeInterpolation::Step).expect("valid");
        assert_eq!(step.sample(0.99), Vec3::ZERO);
        let quarter_turn = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let rotation = KeyframeTrack::new(
            vec![0.0, 2.0],
            vec![Quat::IDENTITY, quarter_turn],
            KeyframeInterpolation::Linear,
        )
        .expect("valid");
        let animation = KeyframeAnimation {
            rotation: Some(rotation),
            translation: Some(linear),
            duration: 3.0,
            ..KeyframeAnimation::default()
        };
        let mut transform = Transform::IDENTITY;
        animation.pose(4.0, &mut transform); // 4 s loops to 1 s
        let eighth_turn = Quat::from_rotation_y(std::f32::consts::FRAC_PI_4);
        assert!(
            transform.rotation.dot(eighth_turn).abs() > 1.0 - 1e-6,
            "{}",
            transform.rotation
        );
        assert_eq!(transform.translation, Vec3::X);
    }

    #[test]
    fn cubic_spline_passes_through_its_keys_and_follows_tangents() {
        // Tangent 1 everywhere on values 0 and 1 over one second: the line v = t.
        let v = |x: f32| Vec3::splat(x);
        let track = KeyframeTrack::new(
            vec![0.0, 1.0],
            vec![v(1.0), v(0.0), v(1.0), v(1.0), v(1.0), v(1.0)],
            KeyframeInterpolation::CubicSpline,
        )
        .expect("valid");
        for t in [0.0, 0.25, 0.5, 1.0] {
            assert!((track.sample(t) - v(t)).length() < 1e-6, "{t}");
        }
    }

    #[test]
    fn bad_tracks_are_refused_with_the_reason() {
        let new =
            |times: Vec<f32>, n: usize| KeyframeTrack::new(times, vec![Vec3::ZERO; n], KeyframeInterpolation::Linear);
        assert!(new(vec![], 0).expect_err("refused").contains("no keyframes"));
        assert!(new(vec![0.0, 0.0], 2).expect_err("refused").contains("increase"));
        assert!(new(vec![0.0, f32::NAN], 2).expect_err("refused").contains("finite"));
        assert!(new(vec![0.0, 1.0], 3).expect_err("refused").contains("values"));
    }
}
