//! The pinhole camera and primary-ray generation.
//!
//! Convention (the same as the peer harness's): right-handed world;
//! `w = normalize(look_at - eye)` forward, `u = normalize(cross(w, up))` right,
//! `v = cross(u, w)` the true up. Pixel (x, y) has x to the right and y
//! downward (row 0 is the top row); the ray goes through the pixel centre:
//! `sx = (2 (x + 0.5) / W - 1) tan(fov_y / 2) W / H`,
//! `sy = (1 - 2 (y + 0.5) / H) tan(fov_y / 2)`,
//! `dir = normalize(w + sx u + sy v)`, origin = eye, and `t` is the distance
//! along the unit direction. A camera's [`Camera::sample`] other than 0
//! replaces each pixel's 0.5 offsets by that sample's offsets from
//! [`super::sample::subpixel_offset`].

use super::desc::CameraDesc;
use super::sample::subpixel_offset;
use crate::lanes::{Real, V3};
use glam::Vec3;

/// Why a camera cannot be used.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraError {
    /// A NaN or infinite parameter.
    NonFinite,
    /// Eye and look-at coincide, or up is parallel to the view direction.
    Degenerate,
    /// The field of view is not in (0, 180) degrees.
    BadFov(f32),
    /// Width or height is zero.
    EmptyImage,
}

impl std::fmt::Display for CameraError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CameraError::NonFinite => write!(f, "camera has a NaN or infinite parameter"),
            CameraError::Degenerate => write!(f, "camera eye equals look_at, or up is parallel to the view direction"),
            CameraError::BadFov(v) => write!(f, "camera fov_y_deg {v} is not in (0, 180)"),
            CameraError::EmptyImage => write!(f, "image width and height must be at least 1"),
        }
    }
}

impl std::error::Error for CameraError {}

/// A camera fixed to an image size, ready to make primary rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position (origin of every primary ray).
    pub eye: Vec3,
    /// Unit right vector.
    pub u: Vec3,
    /// Unit true-up vector.
    pub v: Vec3,
    /// Unit forward vector.
    pub w: Vec3,
    /// `tan(fov_y / 2) * width / height`.
    pub scale_x: f32,
    /// `tan(fov_y / 2)`.
    pub scale_y: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Which sample of each pixel the rays go through (0: the pixel centre).
    pub sample: u32,
}

impl Camera {
    /// A pixel's width at unit distance along the view axis: about the
    /// angle (radians) it subtends at the image centre.
    pub fn pixel_spread(&self) -> f32 {
        2.0 * self.scale_y / self.height as f32
    }

    /// A camera for `desc` and an image of `width` x `height` pixels.
    pub fn new(desc: &CameraDesc, width: u32, height: u32) -> Result<Camera, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::EmptyImage);
        }
        if !(desc.eye.is_finite() && desc.look_at.is_finite() && desc.up.is_finite() && desc.fov_y_deg.is_finite()) {
            return Err(CameraError::NonFinite);
        }
        if !(desc.fov_y_deg > 0.0 && desc.fov_y_deg < 180.0) {
            return Err(CameraError::BadFov(desc.fov_y_deg));
        }
        let fwd = desc.look_at - desc.eye;
        let right = fwd.cross(desc.up);
        if fwd.length_squared() == 0.0
            || right.length_squared() <= 1e-12 * fwd.length_squared() * desc.up.length_squared()
        {
            return Err(CameraError::Degenerate);
        }
        let w = fwd.normalize();
        let u = w.cross(desc.up).normalize();
        let v = u.cross(w);
        let t = (desc.fov_y_deg.to_radians() * 0.5).tan();
        Ok(Camera {
            eye: desc.eye,
            u,
            v,
            w,
            scale_x: t * width as f32 / height as f32,
            scale_y: t,
            width,
            height,
            sample: 0,
        })
    }

    /// This camera with its rays through sample `sample` of each pixel.
    pub fn with_sample(self, sample: u32) -> Camera {
        Camera { sample, ..self }
    }

    /// Unit directions through the pixels `(px, py)` (integer coordinates
    /// as f32) at [`Camera::sample`]: their centres for sample 0.
    #[inline(always)]
    pub fn directions<F: Real>(&self, px: F, py: F) -> V3<F> {
        let (ox, oy) = if self.sample == 0 {
            (F::splat(0.5), F::splat(0.5))
        } else {
            let at = |i: usize| subpixel_offset(px.lane(i) as u32, py.lane(i) as u32, self.sample);
            (F::from_fn(|i| at(i).0), F::from_fn(|i| at(i).1))
        };
        self.directions_at(px + ox, py + oy)
    }

    /// Unit directions through image-plane points `(x, y)` in pixels from
    /// the top-left corner of the image (`x + 0.5` is the centre of column `x`).
    #[inline(always)]
    pub fn directions_at<F: Real>(&self, x: F, y: F) -> V3<F> {
        let two = F::splat(2.0);
        let one = F::splat(1.0);
        let sx = (two * x / F::splat(self.width as f32) - one) * F::splat(self.scale_x);
        let sy = (one - two * y / F::splat(self.height as f32)) * F::splat(self.scale_y);
        let (u, v, w) = (V3::<F>::splat(self.u), V3::<F>::splat(self.v), V3::<F>::splat(self.w));
        w.add(u.scale(sx)).add(v.scale(sy)).normalize()
    }

    /// The unit direction through pixel (x, y) at [`Camera::sample`].
    pub fn direction(&self, x: u32, y: u32) -> Vec3 {
        self.directions::<f32>(x as f32, y as f32).lane(0)
    }

    /// Four directions, in order around the block of pixels from (`x0`,
    /// `y0`) to (`x1`, `y1`) (inclusive), whose positive combinations hold
    /// every ray of those pixels at [`Camera::sample`]: the corner pixels'
    /// centre rays for sample 0, the block's outer corners otherwise.
    pub fn corner_directions(&self, x0: u32, y0: u32, x1: u32, y1: u32) -> [Vec3; 4] {
        if self.sample == 0 {
            return [self.direction(x0, y0), self.direction(x1, y0), self.direction(x1, y1), self.direction(x0, y1)];
        }
        let (l, t, r, b) = (x0 as f32, y0 as f32, (x1 + 1) as f32, (y1 + 1) as f32);
        let at = |x: f32, y: f32| self.directions_at::<f32>(x, y).lane(0);
        [at(l, t), at(r, t), at(r, b), at(l, b)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn desc() -> CameraDesc {
        CameraDesc { eye: Vec3::ZERO, look_at: -Vec3::Z, up: Vec3::Y, fov_y_deg: 90.0 }
    }

    #[test]
    fn centre_ray_looks_forward_and_axes_are_right_and_down() {
        let c = Camera::new(&desc(), 3, 3).unwrap();
        let d = c.direction(1, 1);
        assert!((d - -Vec3::Z).length() < 1e-6);
        assert!(c.direction(2, 1).x > 0.0, "x grows to the right");
        assert!(c.direction(1, 2).y < 0.0, "y grows downward");
    }

    #[test]
    fn fov_is_vertical_and_aspect_widens_x() {
        let c = Camera::new(&desc(), 200, 100).unwrap();
        // The top edge of the image is at 45 degrees up for a 90 degree fov.
        let top = c.directions::<f32>(99.5, -0.5).lane(0);
        assert!((top.y / -top.z - 1.0).abs() < 1e-5);
        let right = c.directions::<f32>(199.5, 49.5).lane(0);
        assert!((right.x / -right.z - 2.0).abs() < 1e-5);
    }

    #[test]
    fn bad_cameras_are_errors() {
        let mut d = desc();
        d.eye.x = f32::NAN;
        assert_eq!(Camera::new(&d, 8, 8), Err(CameraError::NonFinite));
        let mut d = desc();
        d.up = -Vec3::Z;
        assert_eq!(Camera::new(&d, 8, 8), Err(CameraError::Degenerate));
        let mut d = desc();
        d.fov_y_deg = 180.0;
        assert!(matches!(Camera::new(&d, 8, 8), Err(CameraError::BadFov(_))));
        assert_eq!(Camera::new(&desc(), 0, 8), Err(CameraError::EmptyImage));
    }
}
