//! The set of light directions a caustic volume is baked for (sec. 4.1), with the
//! symmetries the paper exploits: a sphere needs one sample (its caustic is the same
//! for every light direction up to a rotation), an object symmetric about an axis
//! needs samples over the polar angle only.
//!
//! Directions are in the object's frame; the axis of symmetry is the object's +Y
//! unless an axial set names another.

use glam::{Quat, Vec3, Vec3A};
use serde::{Deserialize, Serialize};

use super::geodesic::GeodesicSphere;

/// Where on the geodesic sphere the samples sit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SamplePlacement {
    /// At the vertices: 12, 42, 162, 642, 2562, ... nested across levels.
    Vertices,
    /// At the face centres: 20 * 4^n (not nested).
    FaceCentres,
}

/// Which light directions are baked.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LightSampleSet {
    /// A geodesic sphere of `level` subdivisions; no symmetry assumed.
    Geodesic {
        /// Subdivision level, 0 to 6.
        level: u32,
        /// Vertices or face centres.
        placement: SamplePlacement,
    },
    /// Full sphere symmetry: one sample, light from +Y; other directions are rotations.
    Sphere,
    /// Symmetry about an axis through the volume's centre: `count` polar angles from
    /// 0 to pi in the plane of the axis and the frame's X axis; other azimuths are
    /// rotations about the axis.
    Axial {
        /// Number of polar angles, at least 2.
        count: u32,
        /// The axis (object frame; any length above zero); absent, +Y.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        axis: Option<[f32; 3]>,
    },
}

impl LightSampleSet {
    /// The unit directions toward the light, in bake order.
    pub fn directions(&self) -> Vec<Vec3A> {
        match *self {
            LightSampleSet::Geodesic { level, placement } => {
                let sphere = GeodesicSphere::new(level);
                match placement {
                    SamplePlacement::Vertices => sphere.vertices().to_vec(),
                    SamplePlacement::FaceCentres => sphere.face_centres().to_vec(),
                }
            }
            LightSampleSet::Sphere => vec![Vec3A::Y],
            LightSampleSet::Axial { count, .. } => {
                let frame = self.axis_frame();
                (0..count.max(2))
                    .map(|i| {
                        let theta = std::f32::consts::PI * i as f32 / (count.max(2) - 1) as f32;
                        frame * Vec3A::new(theta.sin(), theta.cos(), 0.0)
                    })
                    .collect()
            }
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        match *self {
            LightSampleSet::Geodesic { level, placement } => match placement {
                SamplePlacement::Vertices => GeodesicSphere::vertex_count(level),
                SamplePlacement::FaceCentres => GeodesicSphere::face_count(level),
            },
            LightSampleSet::Sphere => 1,
            LightSampleSet::Axial { count, .. } => count.max(2) as usize,
        }
    }

    /// The rotation taking +Y to an axial set's axis (the shortest arc; the identity
    /// for every other set and for an axis of +Y). Axial samples are the directions
    /// `(sin theta, cos theta, 0)` of this frame.
    pub fn axis_frame(&self) -> Quat {
        match *self {
            LightSampleSet::Axial { axis: Some(axis), .. } => {
                let axis = Vec3::from_array(axis).normalize_or(Vec3::Y);
                Quat::from_rotation_arc(Vec3::Y, axis)
            }
            _ => Quat::IDENTITY,
        }
    }

    /// Never true: every set has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_match_directions() {
        for set in [
            LightSampleSet::Geodesic {
                level: 2,
                placement: SamplePlacement::Vertices,
            },
            LightSampleSet::Geodesic {
                level: 1,
                placement: SamplePlacement::FaceCentres,
            },
            LightSampleSet::Sphere,
            LightSampleSet::Axial { count: 9, axis: None },
            LightSampleSet::Axial {
                count: 5,
                axis: Some([1.0, 1.0, 0.0]),
            },
        ] {
            let directions = set.directions();
            assert_eq!(directions.len(), set.len(), "{set:?}");
            assert!(
                directions.iter().all(|d| (d.length() - 1.0).abs() < 1e-5),
                "{set:?}: not unit"
            );
        }
        let axial = LightSampleSet::Axial { count: 3, axis: None }.directions();
        assert!((axial[0] - Vec3A::Y).length() < 1e-6 && (axial[2] + Vec3A::Y).length() < 1e-6);
        let tilted = LightSampleSet::Axial {
            count: 3,
            axis: Some([0.0, 0.0, -2.0]),
        }
        .directions();
        assert!((tilted[0] + Vec3A::Z).length() < 1e-6 && (tilted[2] - Vec3A::Z).length() < 1e-6);
    }
}
