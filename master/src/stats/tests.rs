//! The counters against the documents they feed.

use super::summary::quantile;
use super::*;

#[test]
fn quantiles() {
    let v = [1.0, 2.0, 3.0, 4.0, 5.0];
    assert_eq!(quantile(&v, 0.5), 3.0);
    assert_eq!(quantile(&v, 0.0), 1.0);
    assert_eq!(quantile(&v, 1.0), 5.0);
    assert_eq!(quantile(&[], 0.5), 0.0);
}

#[test]
fn no_frames_no_per_frame_figures() {
    let t = Instant::now();
    let j = Stats::new(t).summary(t);
    for key in ["wire_bytes_per_frame", "message_bytes_per_frame", "link_bound_fps_100mbit", "link_bound_fps_1gbit"] {
        assert!(j[key].is_null(), "{key}: {j}");
    }
}

#[test]
fn summary_has_the_documented_fields() {
    let t = Instant::now();
    let mut s = Stats::new(t);
    s.worker_joined(1, "a", 2, t);
    s.worker_left(1, t + Duration::from_secs(1));
    s.worker_joined(2, "a", 2, t + Duration::from_secs(1));
    for i in 0..5u64 {
        s.result_received(2, ResultBytes { wire: 100, raw: 300, message: 150, ..Default::default() }, 200_000);
        s.tile_accepted(2, i == 0);
        s.frame_shown(t + Duration::from_millis(100 * i), Duration::from_millis(10 + i));
    }
    let r = s.tick(t + Duration::from_secs(1));
    assert!((r.fps - 5.0).abs() < 1e-9);
    assert_eq!(r.workers, 1);
    let p = r.per_frame.unwrap();
    assert_eq!((p.wire_bytes, p.raw_bytes, p.message_bytes), (100.0, 300.0, 150.0));
    assert!((p.link_bound_fps_100mbit.unwrap() - 12.5e6 / 150.0).abs() < 1e-6);
    assert!((p.link_bound_fps_1gbit.unwrap() - 125e6 / 150.0).abs() < 1e-6);
    // A second without frames has no per-frame figures.
    assert_eq!(s.tick(t + Duration::from_secs(2)).per_frame, None);
    let j = s.summary(t + Duration::from_secs(2));
    assert_eq!(j["frames"], 5);
    assert_eq!(j["reconnects"], 1);
    assert!((j["fps_mean"].as_f64().unwrap() - 10.0).abs() < 1e-6);
    assert!((j["fps_median"].as_f64().unwrap() - 10.0).abs() < 1e-6);
    assert!((j["frame_latency_ms"]["median"].as_f64().unwrap() - 12.0).abs() < 1e-9);
    assert_eq!(j["compression_ratio"], 3.0);
    assert_eq!(j["tiles_unchanged"], 1);
    assert_eq!(j["wire_bytes_per_frame"], 100.0);
    assert_eq!(j["raw_bytes_per_frame"], 300.0);
    assert_eq!(j["message_bytes_per_frame"], 150.0);
    assert!((j["link_bound_fps_1gbit"].as_f64().unwrap() - 125e6 / 150.0).abs() < 1e-6);
    assert!((j["link_bound_fps_100mbit"].as_f64().unwrap() - 12.5e6 / 150.0).abs() < 1e-6);
    let text = summary_text(&j);
    assert!(text.starts_with("5 frames in 2.0 s: 10.0 fps"), "{text}");
    assert!(text.contains("a                       0 tiles   0.0 %"), "{text}");
    assert!(text.contains("a                       5 tiles 100.0 %"), "{text}");
    let w = &j["workers"][1];
    assert_eq!(w["name"], "a");
    assert_eq!(w["tiles"], 5);
    assert!((w["busy_frac"].as_f64().unwrap() - 0.5).abs() < 1e-6);
    for key in [
        "fps_p5",
        "wire_bytes",
        "raw_bytes",
        "wire_mb_per_s",
        "raw_mb_per_s",
        "lost_jobs",
        "abandoned_jobs",
        "duplicates_sent",
        "verify_mismatches",
        "message_bytes",
        "aov_wire_bytes",
        "aov_raw_bytes",
    ] {
        assert!(!j[key].is_null(), "{key}");
    }
}
