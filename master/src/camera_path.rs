//! Where the camera is for each frame when nobody steers it.
//!
//! Three kinds of path:
//!
//! * [`CameraPath::Static`]: the scene's own view for every frame (with
//!   `--static-camera`; then every tile after the first frame is "unchanged"
//!   and costs no pixel bytes on the wire);
//! * [`CameraPath::Orbit`], the default without a window when the scene's
//!   eye is outside the scene's bounds: the eye circles the scene camera's
//!   look-at point about the up axis, [`DEFAULT_ORBIT_DEG`] degrees per
//!   frame, keeping its height and distance;
//! * [`CameraPath::LookAround`], that default when the eye is inside the
//!   bounds (a room, a building): the eye stays and the view turns about the
//!   up axis, so the camera never leaves the room;
//! * [`CameraPath::Keyframes`], read from a `--camera-path FILE`.
//!
//! # Camera path file format
//!
//! A text file, one keyframe per line, `#` starts a comment, blank lines are
//! ignored. Each keyframe is eleven numbers separated by white space:
//!
//! ```text
//! # time  eye.x eye.y eye.z  look.x look.y look.z  up.x up.y up.z  fov_y_deg
//! 0.0     0 1 4              0 1 0                 0 1 0           45
//! 2.0     4 1 0              0 1 0                 0 1 0           45
//! ```
//!
//! `time` is in seconds and must increase strictly from line to line. Frame
//! `i` is taken at time `first_time + i / fps` (`fps` is
//! [`DEFAULT_PATH_FPS`] unless configured). Eye and look-at are interpolated
//! with a Catmull-Rom spline through the keyframes (end points repeated), up
//! and field of view linearly. Before the first and after the last keyframe
//! the camera holds still.

use glam::{Quat, Vec3};
use rtrt_core::CameraDesc;

/// Orbit speed of the default headless camera, in degrees per frame.
pub const DEFAULT_ORBIT_DEG: f32 = 1.0;
/// Frames per second of path time for keyframe paths.
pub const DEFAULT_PATH_FPS: f32 = 30.0;

/// One keyframe of a camera path file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyframe {
    /// Time in seconds.
    pub time: f32,
    /// The camera at that time.
    pub camera: CameraDesc,
}

/// A camera for every frame number; see the module docs.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraPath {
    /// Always the same view.
    Static(CameraDesc),
    /// Circle `base.eye` about `base.look_at` around `base.up`.
    Orbit {
        /// The view at frame 0.
        base: CameraDesc,
        /// Rotation per frame, degrees (counter-clockwise seen from above).
        deg_per_frame: f32,
    },
    /// Turn the view of `base` about its up axis through the eye.
    LookAround {
        /// The view at frame 0.
        base: CameraDesc,
        /// Rotation per frame, degrees (counter-clockwise seen from above).
        deg_per_frame: f32,
    },
    /// Interpolate keyframes.
    Keyframes {
        /// At least one keyframe, times strictly increasing.
        keys: Vec<Keyframe>,
        /// Frames per second of path time.
        fps: f32,
    },
}

/// A line of a camera path file that could not be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PathError {
    /// 1-based line number (0: the file as a whole).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for PathError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.line == 0 {
            write!(f, "camera path: {}", self.message)
        } else {
            write!(f, "camera path line {}: {}", self.line, self.message)
        }
    }
}

impl std::error::Error for PathError {}

/// Parses the camera path file format (module docs).
pub fn parse_keyframes(text: &str) -> Result<Vec<Keyframe>, PathError> {
    let mut keys: Vec<Keyframe> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let err = |message: String| PathError { line: i + 1, message };
        let nums: Vec<f32> = line
            .split_whitespace()
            .map(|w| w.parse::<f32>().map_err(|_| err(format!("`{w}` is not a number"))))
            .collect::<Result<_, _>>()?;
        if nums.len() != 11 {
            return Err(err(format!("expected 11 numbers (time, eye, look_at, up, fov), found {}", nums.len())));
        }
        if nums.iter().any(|v| !v.is_finite()) {
            return Err(err("numbers must be finite".into()));
        }
        let v = |k: usize| Vec3::new(nums[k], nums[k + 1], nums[k + 2]);
        let camera = CameraDesc { eye: v(1), look_at: v(4), up: v(7), fov_y_deg: nums[10] };
        if (camera.eye - camera.look_at).length_squared() == 0.0 || camera.up.length_squared() == 0.0 {
            return Err(err("eye equals look_at, or up is zero".into()));
        }
        if !(camera.fov_y_deg > 0.0 && camera.fov_y_deg < 180.0) {
            return Err(err("fov must lie strictly between 0 and 180 degrees".into()));
        }
        if let Some(prev) = keys.last() {
            if nums[0] <= prev.time {
                return Err(err("times must increase strictly".into()));
            }
        }
        keys.push(Keyframe { time: nums[0], camera });
    }
    if keys.is_empty() {
        return Err(PathError { line: 0, message: "no keyframes".into() });
    }
    Ok(keys)
}

/// Catmull-Rom between `p1` and `p2` at `t` in [0, 1].
fn catmull_rom(p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3, t: f32) -> Vec3 {
    let (t2, t3) = (t * t, t * t * t);
    0.5 * ((2.0 * p1)
        + (p2 - p0) * t
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3)
}

impl CameraPath {
    /// The default path of a camera nobody steers: [`CameraPath::LookAround`]
    /// when `base.eye` lies inside the box `bounds` (min, max), else
    /// [`CameraPath::Orbit`], both turning `deg_per_frame`.
    pub fn default_for(base: CameraDesc, bounds: (Vec3, Vec3), deg_per_frame: f32) -> CameraPath {
        let inside = bounds.0.cmple(base.eye).all() && base.eye.cmple(bounds.1).all();
        if inside {
            CameraPath::LookAround { base, deg_per_frame }
        } else {
            CameraPath::Orbit { base, deg_per_frame }
        }
    }

    /// The camera for frame `frame`.
    pub fn at(&self, frame: u64) -> CameraDesc {
        match self {
            CameraPath::Static(c) => *c,
            CameraPath::Orbit { base, deg_per_frame } => {
                let angle = ((frame as f64 * *deg_per_frame as f64) % 360.0).to_radians() as f32;
                let axis = base.up.normalize_or_zero();
                if axis == Vec3::ZERO {
                    return *base;
                }
                let rot = Quat::from_axis_angle(axis, angle);
                CameraDesc { eye: base.look_at + rot * (base.eye - base.look_at), ..*base }
            }
            CameraPath::LookAround { base, deg_per_frame } => {
                let angle = ((frame as f64 * *deg_per_frame as f64) % 360.0).to_radians() as f32;
                let axis = base.up.normalize_or_zero();
                if axis == Vec3::ZERO {
                    return *base;
                }
                let rot = Quat::from_axis_angle(axis, angle);
                CameraDesc { look_at: base.eye + rot * (base.look_at - base.eye), ..*base }
            }
            CameraPath::Keyframes { keys, fps } => {
                let t = keys[0].time + frame as f32 / fps.max(f32::MIN_POSITIVE);
                let last = keys.len() - 1;
                if t <= keys[0].time || last == 0 {
                    return keys[0].camera;
                }
                if t >= keys[last].time {
                    return keys[last].camera;
                }
                let i = keys.partition_point(|k| k.time <= t) - 1;
                let (a, b) = (&keys[i], &keys[i + 1]);
                let u = (t - a.time) / (b.time - a.time);
                let k = |j: isize| &keys[j.clamp(0, last as isize) as usize].camera;
                let (c0, c1, c2, c3) = (k(i as isize - 1), k(i as isize), k(i as isize + 1), k(i as isize + 2));
                CameraDesc {
                    eye: catmull_rom(c0.eye, c1.eye, c2.eye, c3.eye, u),
                    look_at: catmull_rom(c0.look_at, c1.look_at, c2.look_at, c3.look_at, u),
                    up: c1.up.lerp(c2.up, u),
                    fov_y_deg: c1.fov_y_deg + (c2.fov_y_deg - c1.fov_y_deg) * u,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> CameraDesc {
        CameraDesc { eye: Vec3::new(0.0, 1.0, 4.0), look_at: Vec3::new(0.0, 1.0, 0.0), up: Vec3::Y, fov_y_deg: 45.0 }
    }

    #[test]
    fn orbit_keeps_distance_and_height_and_turns() {
        let p = CameraPath::Orbit { base: cam(), deg_per_frame: 1.0 };
        assert_eq!(p.at(0), cam());
        let c90 = p.at(90);
        assert!((c90.eye - Vec3::new(4.0, 1.0, 0.0)).length() < 1e-4, "{:?}", c90.eye);
        for f in [1, 17, 359, 1000] {
            let c = p.at(f);
            assert!(((c.eye - c.look_at).length() - 4.0).abs() < 1e-4);
            assert!((c.eye.y - 1.0).abs() < 1e-5);
            assert_eq!((c.look_at, c.up, c.fov_y_deg), (cam().look_at, cam().up, cam().fov_y_deg));
        }
        assert!((p.at(360).eye - cam().eye).length() < 1e-4);
    }

    #[test]
    fn default_looks_around_inside_the_bounds_and_orbits_outside() {
        let room = (Vec3::splat(-5.0), Vec3::splat(5.0));
        let p = CameraPath::default_for(cam(), room, 1.0);
        assert!(matches!(p, CameraPath::LookAround { .. }));
        for f in [0, 45, 90, 200] {
            let c = p.at(f);
            assert_eq!(c.eye, cam().eye, "the eye stays in the room");
            assert!(((c.look_at - c.eye).length() - 4.0).abs() < 1e-4);
        }
        assert!((p.at(90).look_at - Vec3::new(-4.0, 1.0, 4.0)).length() < 1e-4, "{:?}", p.at(90).look_at);
        let small = (Vec3::splat(-1.0), Vec3::splat(0.5));
        assert!(matches!(CameraPath::default_for(cam(), small, 1.0), CameraPath::Orbit { .. }));
    }

    #[test]
    fn static_path_never_moves() {
        let p = CameraPath::Static(cam());
        assert_eq!(p.at(0), p.at(12345));
    }

    #[test]
    fn parses_the_documented_format() {
        let text = "# a path\n0.0 0 1 4  0 1 0  0 1 0  45\n\n2.0 4 1 0 0 1 0 0 1 0 45 # end\n";
        let keys = parse_keyframes(text).unwrap();
        assert_eq!(keys.len(), 2);
        assert_eq!(keys[1].time, 2.0);
        assert_eq!(keys[1].camera.eye, Vec3::new(4.0, 1.0, 0.0));
    }

    #[test]
    fn rejects_bad_files_with_line_numbers() {
        assert_eq!(parse_keyframes("").unwrap_err().line, 0);
        assert_eq!(parse_keyframes("# only\n0 1 2\n").unwrap_err().line, 2);
        assert_eq!(parse_keyframes("0 0 1 4 0 1 0 0 1 0 x").unwrap_err().line, 1);
        let back = "1 0 1 4 0 1 0 0 1 0 45\n0.5 0 1 4 0 1 0 0 1 0 45\n";
        assert_eq!(parse_keyframes(back).unwrap_err().line, 2);
        assert!(parse_keyframes("0 0 1 0 0 1 0 0 1 0 45").is_err(), "eye == look_at");
        assert!(parse_keyframes("0 0 1 4 0 1 0 0 1 0 180").is_err(), "fov");
    }

    #[test]
    fn keyframes_pass_through_keys_and_clamp() {
        let text = "0 0 0 4 0 0 0 0 1 0 40\n1 4 0 0 0 0 0 0 1 0 50\n2 0 0 -4 0 0 0 0 1 0 60\n";
        let p = CameraPath::Keyframes { keys: parse_keyframes(text).unwrap(), fps: 10.0 };
        assert_eq!(p.at(0).eye, Vec3::new(0.0, 0.0, 4.0));
        assert!((p.at(10).eye - Vec3::new(4.0, 0.0, 0.0)).length() < 1e-5);
        assert!((p.at(5).fov_y_deg - 45.0).abs() < 1e-4);
        assert_eq!(p.at(20).eye, Vec3::new(0.0, 0.0, -4.0));
        assert_eq!(p.at(500), p.at(20));
        // Catmull-Rom bends outwards between keys of a circle-ish path.
        let mid = p.at(5).eye;
        assert!(mid.x > 2.0 && mid.z > 2.0, "{mid:?}");
    }
}
