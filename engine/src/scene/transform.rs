//! Local and global transforms, and the system that propagates them down the
//! `ChildOf` hierarchy once per frame.

use bevy_ecs::prelude::*;
use glam::{Affine3A, Mat4, Quat, Vec3};

/// Placement of an entity relative to its parent (or the world, for a root).
/// Lengths are in metres.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
#[require(GlobalTransform)]
pub struct Transform {
    /// Position in metres.
    pub translation: Vec3,
    /// Orientation.
    pub rotation: Quat,
    /// Per-axis scale factor.
    pub scale: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// No translation, rotation or scale.
    pub const IDENTITY: Self = Self {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
        scale: Vec3::ONE,
    };

    /// A pure translation.
    pub fn from_translation(translation: Vec3) -> Self {
        Self {
            translation,
            ..Self::IDENTITY
        }
    }

    /// Decomposes an affine matrix into translation, rotation and scale.
    pub fn from_matrix(matrix: Mat4) -> Self {
        let (scale, rotation, translation) = matrix.to_scale_rotation_translation();
        Self {
            translation,
            rotation,
            scale,
        }
    }

    /// A transform at `eye` whose -Z axis points at `target` (the glTF camera
    /// convention), with +Y as close to `up` as possible.
    pub fn looking_at(eye: Vec3, target: Vec3, up: Vec3) -> Self {
        let forward = (target - eye).normalize_or(Vec3::NEG_Z);
        let up = if forward.cross(up).length_squared() < 1e-8 {
            Vec3::Z
        } else {
            up
        };
        let right = forward.cross(up).normalize();
        let true_up = right.cross(forward);
        let rotation = Quat::from_mat3(&glam::Mat3::from_cols(right, true_up, -forward));
        Self {
            translation: eye,
            rotation,
            scale: Vec3::ONE,
        }
    }

    /// The matrix of this transform.
    pub fn to_affine(&self) -> Affine3A {
        Affine3A::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite() && self.scale.is_finite()
    }
}

/// World-space placement, written by [`propagate_transforms`]; read-only elsewhere.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct GlobalTransform(pub Affine3A);

/// Writes every entity's [`GlobalTransform`] from its own and its ancestors'
/// [`Transform`]s, walking down from the roots.
pub fn propagate_transforms(
    roots: Query<Entity, (With<Transform>, Without<ChildOf>)>,
    mut transforms: Query<(&Transform, &mut GlobalTransform, Option<&Children>)>,
) {
    let mut stack: Vec<(Entity, Affine3A)> = roots.iter().map(|e| (e, Affine3A::IDENTITY)).collect();
    while let Some((entity, parent)) = stack.pop() {
        let Ok((local, mut global, children)) = transforms.get_mut(entity) else {
            continue;
        };
        let world = parent * local.to_affine();
        if global.0 != world {
            global.0 = world;
        }
        if let Some(children) = children {
            stack.extend(children.iter().map(|child| (child, world)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn children_inherit_parent_transforms() {
        let mut world = World::new();
        let parent = world.spawn(Transform::from_translation(Vec3::new(1.0, 0.0, 0.0))).id();
        let child = world
            .spawn((
                Transform {
                    translation: Vec3::new(0.0, 2.0, 0.0),
                    scale: Vec3::splat(2.0),
                    ..Transform::IDENTITY
                },
                ChildOf(parent),
            ))
            .id();
        let grandchild = world.spawn((Transform::from_translation(Vec3::X), ChildOf(child))).id();
        let mut schedule = Schedule::default();
        schedule.add_systems(propagate_transforms);
        schedule.run(&mut world);
        let global = |e| world.get::<GlobalTransform>(e).expect("global").0;
        assert_eq!(global(parent).translation, Vec3::new(1.0, 0.0, 0.0).into());
        assert_eq!(global(child).translation, Vec3::new(1.0, 2.0, 0.0).into());
        // The grandchild's unit offset is scaled by its parent's 2x.
        assert_eq!(global(grandchild).translation, Vec3::new(3.0, 2.0, 0.0).into());
    }

    #[test]
    fn looking_at_points_minus_z_at_target() {
        let t = Transform::looking_at(Vec3::new(0.0, 3.0, 5.0), Vec3::ZERO, Vec3::Y);
        let forward = t.rotation * Vec3::NEG_Z;
        let expected = (Vec3::ZERO - t.translation).normalize();
        assert!(forward.distance(expected) < 1e-5, "forward {forward} vs {expected}");
    }
}
