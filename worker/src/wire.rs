//! Where the core's types meet the wire's: every conversion between an
//! `rtrt-core` value and its `rtrt-proto` message, both ways, for the node
//! and the master alike. The protocol knows nothing of ray tracing, so its
//! messages are plain numbers and strings; nothing else converts them.

use rtrt_core::{BuildStats, CameraDesc, RenderSettings, TileRect, TraceMode, TriangleTestKind};
use rtrt_proto::{BuildStatsMsg, CameraMsg, RenderSettingsMsg};

/// A tile rectangle as a job or result carries it.
pub fn rect_to_wire(r: TileRect) -> rtrt_proto::TileRect {
    rtrt_proto::TileRect { x: r.x, y: r.y, w: r.w, h: r.h }
}

/// A job's rectangle as the tracer takes it.
pub fn rect_from_wire(r: rtrt_proto::TileRect) -> TileRect {
    TileRect { x: r.x, y: r.y, w: r.w, h: r.h }
}

/// A camera as a frame start carries it.
pub fn camera_to_wire(c: &CameraDesc) -> CameraMsg {
    CameraMsg { eye: c.eye.into(), look_at: c.look_at.into(), up: c.up.into(), fov_y_deg: c.fov_y_deg }
}

/// A frame start's camera as the tracer takes it.
pub fn camera_from_wire(c: &CameraMsg) -> CameraDesc {
    CameraDesc { eye: c.eye.into(), look_at: c.look_at.into(), up: c.up.into(), fov_y_deg: c.fov_y_deg }
}

/// The settings a frame start carries: what changes pixels and the mode
/// asked for; the rest (forced work of benchmarks) stays on this side.
pub fn settings_to_wire(s: &RenderSettings) -> RenderSettingsMsg {
    RenderSettingsMsg {
        width: s.width,
        height: s.height,
        max_depth: s.max_depth,
        tile_size: s.tile_size,
        mode: s.mode.to_string(),
        triangle_test: s.triangle_test.name().to_string(),
    }
}

/// A frame start's settings, with the node's own mode in place of the
/// master's when `forced`. An unknown mode becomes `auto` (the pixels do
/// not depend on it); an unknown triangle test is an error, since it would
/// change them.
pub fn settings_from_wire(s: &RenderSettingsMsg, forced: Option<TraceMode>) -> Result<RenderSettings, String> {
    let mode = match forced {
        Some(m) => m,
        None => s.mode.parse::<TraceMode>().unwrap_or_else(|e| {
            tracing::warn!("{e}; using auto");
            TraceMode::Auto
        }),
    };
    let triangle_test = if s.triangle_test.is_empty() {
        TriangleTestKind::default()
    } else {
        s.triangle_test.parse::<TriangleTestKind>()?
    };
    Ok(RenderSettings {
        width: s.width,
        height: s.height,
        max_depth: s.max_depth,
        tile_size: s.tile_size,
        mode,
        triangle_test,
        ..RenderSettings::default()
    })
}

/// What `SceneReady` reports of a built scene, with the times its load
/// and build took.
pub fn build_stats_to_wire(s: &BuildStats, load_ms: f64, build_ms: f64) -> BuildStatsMsg {
    BuildStatsMsg {
        triangles: s.triangles as u64,
        nodes: s.tree.nodes as u64,
        leaves: s.tree.leaves as u64,
        max_depth: s.tree.max_depth,
        load_ms,
        build_ms,
        memory_bytes: s.memory_bytes() as u64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rects_cameras_and_settings_survive_the_round_trip() {
        let r = TileRect { x: 128, y: 256, w: 64, h: 32 };
        assert_eq!(rect_from_wire(rect_to_wire(r)), r);
        let c = CameraDesc {
            eye: glam::Vec3::new(1.0, -2.5, 3.0),
            look_at: glam::Vec3::ZERO,
            up: glam::Vec3::Y,
            fov_y_deg: 39.5,
        };
        assert_eq!(camera_from_wire(&camera_to_wire(&c)), c);
        let s = RenderSettings {
            width: 640,
            height: 480,
            max_depth: 3,
            tile_size: 128,
            mode: TraceMode::Packet8,
            triangle_test: TriangleTestKind::Bary,
            ..RenderSettings::default()
        };
        let back = settings_from_wire(&settings_to_wire(&s), None).expect("known names");
        assert_eq!((back.width, back.height, back.max_depth, back.tile_size), (640, 480, 3, 128));
        assert_eq!((back.mode, back.triangle_test), (TraceMode::Packet8, TriangleTestKind::Bary));
        let forced = settings_from_wire(&settings_to_wire(&s), Some(TraceMode::Single)).expect("known names");
        assert_eq!(forced.mode, TraceMode::Single);
        let bad = RenderSettingsMsg { triangle_test: "nope".into(), ..settings_to_wire(&s) };
        assert!(settings_from_wire(&bad, None).is_err());
    }
}
