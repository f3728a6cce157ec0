//! The automatic camera and light for models that come without them.

use glam::Vec3;
use rtrt_core::{CameraDesc, PointLight};

/// Vertical field of view of the automatic camera.
pub const AUTO_FOV_Y_DEG: f32 = 45.0;

/// A camera that frames the box `lo..hi`: it looks at the centre from the
/// direction (0.6, 0.5, 1.0) (normalised), far enough away that the bounding
/// sphere fits the 45-degree vertical field of view.
pub fn auto_camera(lo: Vec3, hi: Vec3) -> CameraDesc {
    let (centre, radius) = sphere(lo, hi);
    let dir = Vec3::new(0.6, 0.5, 1.0).normalize();
    let distance = radius / (AUTO_FOV_Y_DEG.to_radians() / 2.0).sin();
    CameraDesc { eye: centre + dir * distance, look_at: centre, up: Vec3::Y, fov_y_deg: AUTO_FOV_Y_DEG }
}

/// One white light above and behind `camera`'s eye, bright enough that the
/// irradiance at the look-at point is about 1 (intensity = distance^2).
pub fn auto_light(camera: &CameraDesc, lo: Vec3, hi: Vec3) -> PointLight {
    let (_, radius) = sphere(lo, hi);
    let back = (camera.eye - camera.look_at).normalize_or_zero();
    let position = camera.eye + back * (0.5 * radius) + Vec3::Y * radius;
    let d2 = (position - camera.look_at).length_squared().max(f32::MIN_POSITIVE);
    PointLight { position, intensity: Vec3::splat(d2) }
}

/// Centre and radius of the box's bounding sphere, with a floor on the
/// radius so a flat or single-point model still gets a usable camera.
fn sphere(lo: Vec3, hi: Vec3) -> (Vec3, f32) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (Vec3::ZERO, 1.0);
    }
    let centre = (lo + hi) / 2.0;
    let radius = (hi - lo).length() / 2.0;
    let floor = 1e-6 * centre.abs().max_element().max(1.0);
    (centre, if radius > floor { radius } else { 1.0_f32.max(floor) })
}
