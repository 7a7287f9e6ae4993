//! glTF animations to [`KeyframeAnimation`] components: the first animation of the file
//! plays, looping; its translation, rotation and scale channels become per-node tracks.
//! Morph-target weights, non-float rotation keys and further animations are skipped
//! with a warning; a channel whose data is unreadable is an error naming it.

use std::collections::HashMap;

use glam::{Quat, Vec3};
use gltf::json::animation::{Interpolation, Property};
use gltf::json::validation::Checked;

use super::ImportError;
use super::accessor::{read_scalars, read_vec3, read_vec4};
use crate::scene::{KeyframeAnimation, KeyframeInterpolation, KeyframeTrack};

/// The first animation's motion per glTF node index, and warnings about what was skipped.
pub(super) fn read_animations(
    document: &gltf::Document,
    buffers: &[Vec<u8>],
    file: &str,
) -> Result<(HashMap<usize, KeyframeAnimation>, Vec<String>), ImportError> {
    let mut per_node: HashMap<usize, KeyframeAnimation> = HashMap::new();
    let mut warnings = Vec::new();
    let count = document.animations().len();
    if count > 1 {
        warnings.push(format!("{} animation(s) after the first are not played", count - 1));
    }
    let Some(animation) = document.animations().next() else {
        return Ok((per_node, warnings));
    };
    let (mut skipped_weights, mut end) = (0usize, 0.0f32);
    // Read through the JSON: the gltf crate's accessors unwrap an unknown path or
    // interpolation (which its validation lets through) and panic; found by fuzzing.
    let json = &document.as_json().animations[animation.index()];
    for (channel_index, channel) in json.channels.iter().enumerate() {
        let error = |message: String| ImportError::Animation {
            file: file.to_owned(),
            animation: animation.index(),
            channel: channel_index,
            message,
        };
        let sampler = json
            .samplers
            .get(channel.sampler.value())
            .ok_or_else(|| error(format!("refers to a missing sampler {}", channel.sampler.value())))?;
        let interpolation = match sampler.interpolation {
            Checked::Valid(Interpolation::Step) => KeyframeInterpolation::Step,
            Checked::Valid(Interpolation::Linear) => KeyframeInterpolation::Linear,
            Checked::Valid(Interpolation::CubicSpline) => KeyframeInterpolation::CubicSpline,
            Checked::Invalid => return Err(error("unknown interpolation".into())),
        };
        let accessor = |index: usize, role: &str| {
            document
                .accessors()
                .nth(index)
                .ok_or_else(|| error(format!("{role} refers to a missing accessor {index}")))
        };
        let input = accessor(sampler.input.value(), "input")?;
        let output = accessor(sampler.output.value(), "output")?;
        let times = read_scalars(&input, buffers).map_err(|m| error(format!("key times: {m}")))?;
        let node = channel.target.node.value();
        if node >= document.nodes().len() {
            return Err(error(format!("targets a missing node {node}")));
        }
        let property = match channel.target.path {
            Checked::Valid(property) => property,
            Checked::Invalid => return Err(error("unknown target path".into())),
        };
        let entry = per_node.entry(node).or_default();
        match property {
            Property::Translation | Property::Scale => {
                let values = read_vec3(&output, buffers).map_err(|m| error(format!("values: {m}")))?;
                if values.iter().any(|v| !v.is_finite()) {
                    return Err(error("a value is not finite".into()));
                }
                let track = KeyframeTrack::<Vec3>::new(times, values, interpolation).map_err(error)?;
                end = end.max(track.end());
                if property == Property::Translation {
                    entry.translation = Some(track);
                } else {
                    entry.scale = Some(track);
                }
            }
            Property::Rotation => {
                let values = read_vec4(&output, buffers).map_err(|m| error(format!("values: {m}")))?;
                // Spline tangents (the first and last of each key's three) stay as they
                // are; key rotations must be usable unit quaternions.
                let is_key = |i: usize| interpolation != KeyframeInterpolation::CubicSpline || i % 3 == 1;
                let rotations: Vec<Quat> = values
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        let q = Quat::from_vec4(*v);
                        match (q.is_finite(), is_key(i)) {
                            (false, _) => None,
                            (true, true) => (q.length() > 1e-6).then(|| q.normalize()),
                            (true, false) => Some(q),
                        }
                    })
                    .collect::<Option<_>>()
                    .ok_or_else(|| error("a rotation is not finite or has zero length".into()))?;
                let track = KeyframeTrack::new(times, rotations, interpolation).map_err(error)?;
                end = end.max(track.end());
                entry.rotation = Some(track);
            }
            Property::MorphTargetWeights => skipped_weights += 1,
        }
    }
    per_node.retain(|_, a| a.translation.is_some() || a.rotation.is_some() || a.scale.is_some());
    for animation in per_node.values_mut() {
        animation.duration = end;
    }
    if skipped_weights > 0 {
        warnings.push(format!(
            "{skipped_weights} morph-target weight channel(s) skipped: morph targets are not supported"
        ));
    }
    Ok((per_node, warnings))
}
