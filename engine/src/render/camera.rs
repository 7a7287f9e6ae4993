//! The pinhole camera as the pixel loop sees it: a frame and the tangent of half the
//! field of view, from the camera entity's global transform.

use glam::{Affine3A, Vec3A};

use crate::scene::Camera;

/// A camera ready to generate rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreparedCamera {
    /// Eye position (m).
    pub origin: Vec3A,
    /// Unit view direction (the camera's -Z).
    pub forward: Vec3A,
    /// Unit right vector (+X).
    pub right: Vec3A,
    /// Unit up vector (+Y).
    pub up: Vec3A,
    /// tan(vertical_fov / 2).
    pub tan_half_fov: f32,
}

impl PreparedCamera {
    /// From the camera's world transform; `None` if it is degenerate or non-finite.
    pub fn new(world: &Affine3A, camera: &Camera) -> Option<Self> {
        let forward = (-world.matrix3.z_axis).normalize_or_zero();
        let up_hint = world.matrix3.y_axis;
        let right = forward.cross(up_hint).normalize_or_zero();
        let up = right.cross(forward);
        let tan_half_fov = (camera.vertical_fov * 0.5).tan();
        let valid = world.is_finite()
            && right != Vec3A::ZERO
            && forward != Vec3A::ZERO
            && tan_half_fov.is_finite()
            && tan_half_fov > 0.0;
        valid.then_some(Self {
            origin: world.translation,
            forward,
            right,
            up,
            tan_half_fov,
        })
    }

    /// Unit direction through the image point (u, v) in [0, 1]^2, from the top-left.
    #[inline]
    pub fn direction(&self, u: f32, v: f32, aspect: f32) -> Vec3A {
        self.direction_through(self.image_x(u, aspect), self.image_y(v))
    }

    /// The right-hand coordinate, on the image plane one metre ahead, of the image
    /// column at `u` in [0, 1] (0 at the left edge) of an image `aspect` wide per unit
    /// of height.
    #[inline]
    pub fn image_x(&self, u: f32, aspect: f32) -> f32 {
        (2.0 * u - 1.0) * aspect * self.tan_half_fov
    }

    /// The upward coordinate, on the image plane one metre ahead, of the image row at
    /// `v` in [0, 1] (0 at the top edge).
    #[inline]
    pub fn image_y(&self, v: f32) -> f32 {
        (1.0 - 2.0 * v) * self.tan_half_fov
    }

    /// Unit direction through the point `(x, y)` of the image plane one metre ahead
    /// ([`Self::image_x`], [`Self::image_y`]): a row's or a column's coordinate is
    /// found once for all its pixels.
    #[inline]
    pub fn direction_through(&self, x: f32, y: f32) -> Vec3A {
        (self.forward + x * self.right + y * self.up).normalize()
    }
}
