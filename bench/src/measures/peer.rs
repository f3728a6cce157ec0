//! The bench driven by the peer harness (`../shared/peers/harness.py`):
//! the harness's standard arguments in, its JSON and per-pixel hits file out.
//!
//! The mesh comes from `--obj`, the camera and the one point light from the
//! arguments (the harness's camera convention is ours, see
//! `rtrt_core::scene::camera`). Builds are timed on 1 and 2 threads; then, on 1
//! and 2 threads, every trace mode's primary rays (rays only), shadow rays
//! (one per primary hit toward the light), incoherent rays (one
//! cosine-distributed bounce per primary hit) and whole shaded frames. The
//! JSON is named after the `--json` file's stem (the harness's peer name),
//! and so is the hits file: `OUT_DIR/<name>_hits.bin`.

use super::concrete_modes;
use super::rays;
use super::timing::{interleaved, Plan, Stats};
use anyhow::{bail, Context, Result};
use glam::Vec3;
use rtrt_core::{
    render_image_in, thread_pool, trace_primary_image, Camera, CameraDesc, PointLight, PreparedScene, PrimaryHit,
    RenderSettings, TraceMode, TriangleTestKind,
};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The harness's standard arguments.
#[derive(Clone, Debug)]
pub struct PeerOptions {
    /// The mesh.
    pub obj: PathBuf,
    /// Camera position.
    pub eye: Vec3,
    /// Point looked at.
    pub look: Vec3,
    /// Up vector.
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_deg: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The one point light.
    pub light: Vec3,
    /// Timed passes per mode (at least).
    pub reps: usize,
    /// Seconds timed per mode (at least).
    pub min_time_s: f64,
    /// Soft budget for the whole run: past it, repetitions drop to the minimum.
    pub budget_s: f64,
    /// Where the hits file goes.
    pub out_dir: Option<PathBuf>,
    /// Where the JSON goes.
    pub json: PathBuf,
    /// Modes to time.
    pub modes: Vec<TraceMode>,
    /// Thread counts.
    pub threads: Vec<usize>,
}

/// Parses `x,y,z`.
pub fn parse_vec3(s: &str) -> Result<Vec3> {
    let p: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("'{s}' is not x,y,z"))?;
    if p.len() != 3 {
        bail!("'{s}' is not x,y,z");
    }
    Ok(Vec3::new(p[0], p[1], p[2]))
}

/// One build measure.
#[derive(Clone, Debug, Serialize)]
pub struct BuildEntry {
    /// What was timed.
    pub kind: String,
    /// Build threads (1 or 2).
    pub build_threads: usize,
    /// Median wall time of the builds timed (ms).
    pub median_ms: f64,
    /// Fastest build (ms).
    pub min_ms: f64,
    /// Slowest build (ms).
    pub max_ms: f64,
    /// Builds timed.
    pub n: usize,
    /// The kd-tree part alone of the median build (ms).
    pub tree_ms: f64,
}

/// One mode at one thread count, as the harness reads it.
#[derive(Clone, Debug, Serialize)]
pub struct ModeEntry {
    /// `primary_<mode>`, `shadow_<mode>`, `incoherent_<mode>` or `shaded_<mode>`.
    pub mode: String,
    /// `primary`, `shadow`, `incoherent` or `shaded`.
    pub kind: String,
    /// Packet shape in pixels (`1x1` for single rays).
    pub packet: String,
    /// Render threads.
    pub threads: usize,
    /// Rays per pass (primary rays for `shaded`).
    pub rays: usize,
    /// Hits (occluded rays for shadow rays).
    pub hits: usize,
    /// Seconds per pass: median, fastest, slowest, passes timed.
    #[serde(flatten)]
    pub timing: Stats,
    /// Millions of rays per second (`rays / median_s`).
    pub mrays_s: f64,
    /// Microseconds per ray (per primary ray, shading included, for `shaded`).
    pub us_per_ray: f64,
    /// Pixels whose primID differs from the single-ray reference (primary modes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prim_mismatch_vs_ref: Option<usize>,
}

/// The JSON document.
#[derive(Clone, Debug, Serialize)]
pub struct PeerReport {
    /// Peer name in the harness's tables (`rtrt`).
    pub peer: String,
    /// Tracer description.
    pub tracer: String,
    /// Triangles in the file.
    pub triangles: usize,
    /// Triangles kept (the others are degenerate).
    pub triangles_kept: usize,
    /// OBJ load time (ms).
    pub load_ms: f64,
    /// Builds on 1 and 2 threads.
    pub builds: Vec<BuildEntry>,
    /// Per mode and thread count.
    pub modes: Vec<ModeEntry>,
    /// Peak resident memory and bytes per triangle.
    #[serde(flatten)]
    pub memory: crate::rss::MemoryReport,
    /// What is timed.
    pub notes: String,
}

/// Writes the hits file: `w*h` records (int32 primID in file order, -1 on a
/// miss; float32 t, +inf on a miss), little-endian, row-major from the top.
pub fn write_hits(path: &Path, scene: &PreparedScene, hits: &[PrimaryHit]) -> Result<()> {
    let mut buf = Vec::with_capacity(hits.len() * 8);
    for h in hits {
        let (id, t) = if h.prim == u32::MAX {
            (-1i32, f32::INFINITY)
        } else {
            (scene.shading.source_index[h.prim as usize] as i32, h.t)
        };
        buf.extend_from_slice(&id.to_le_bytes());
        buf.extend_from_slice(&t.to_le_bytes());
    }
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(&buf))
        .with_context(|| format!("writing {}", path.display()))
}

fn entry(kind: &str, m: TraceMode, threads: usize, rays: usize, hits: usize, st: Stats) -> ModeEntry {
    ModeEntry {
        mode: format!("{kind}_{}", m.name()),
        kind: kind.to_string(),
        packet: m.shape().to_string(),
        threads,
        rays,
        hits,
        mrays_s: rays as f64 / st.median_s / 1e6,
        us_per_ray: st.median_s * 1e6 / rays.max(1) as f64,
        timing: st,
        prim_mismatch_vs_ref: None,
    }
}

/// Runs the harness measures and writes the JSON and the hits file.
pub fn run(o: &PeerOptions) -> Result<PeerReport> {
    let start = Instant::now();
    let deadline = start + Duration::from_secs_f64(o.budget_s.max(1.0));
    let spec = o.obj.to_str().context("the OBJ path is not UTF-8")?;
    let mut loaded = rtrt_scenes::load_scene(spec).with_context(|| format!("loading '{spec}'"))?;
    let cam_desc = CameraDesc { eye: o.eye, look_at: o.look, up: o.up, fov_y_deg: o.fov_deg };
    loaded.desc.camera = Some(cam_desc);
    // Intensity so the irradiance is about 1 at the scene's centre (timing does not depend on it).
    let (lo, hi) = loaded.desc.bounds();
    let d2 = (o.light - (lo + hi) * 0.5).length_squared().max(1e-12);
    loaded.desc.lights = vec![PointLight { position: o.light, intensity: Vec3::splat(d2) }];
    let n_input = loaded.desc.triangles.len();
    let name = o.json.file_stem().and_then(|s| s.to_str()).unwrap_or("rtrt").to_string();

    // Builds: records + kd-tree, 1 and 2 threads, one warm-up each.
    let mut builds = Vec::new();
    let mut scene = None;
    for threads in [1usize, 2] {
        let pool = thread_pool(threads);
        let mut ms = Vec::new();
        let mut tree_ms = Vec::new();
        for r in 0..6 {
            let desc = loaded.desc.clone();
            let t = Instant::now();
            // The hits file names source triangles.
            let opts = rtrt_core::BuildOptions { source_index: true, ..Default::default() };
            let s = pool.install(|| PreparedScene::build_with(desc, &opts)).context("preparing the scene")?;
            let e = t.elapsed().as_secs_f64() * 1e3;
            if r > 0 {
                ms.push(e);
                tree_ms.push(s.stats().tree.build_ms);
            }
            scene = Some(s);
            let late = start.elapsed().as_secs_f64() > o.budget_s * 0.15;
            if ms.len() >= 5 || (late && ms.len() >= 3) {
                break;
            }
        }
        let st = Stats::of(&ms.iter().map(|x| x / 1e3).collect::<Vec<_>>());
        builds.push(BuildEntry {
            kind: "records+kdtree".into(),
            build_threads: threads,
            median_ms: st.median_s * 1e3,
            min_ms: st.min_s * 1e3,
            max_ms: st.max_s * 1e3,
            n: st.n,
            tree_ms: super::timing::median(&mut tree_ms),
        });
    }
    let scene = scene.expect("built at least once");
    let scene = &scene;
    let camera = Camera::new(&cam_desc, o.width, o.height).context("the camera")?;
    let modes = concrete_modes(&o.modes);
    let plan = Plan { runs: o.reps.max(1), min_time_s: o.min_time_s, deadline: Some(deadline), max_runs: 50 };
    // The paper's test, the fastest: the peers run their default, non-watertight tests too.
    let base = RenderSettings {
        width: o.width,
        height: o.height,
        triangle_test: TriangleTestKind::Bary,
        ..Default::default()
    };

    // Reference hits (single rays) and the secondary rays, before timing.
    let pool1 = thread_pool(1);
    let reference = trace_primary_image(&pool1, scene, &camera, &RenderSettings { mode: TraceMode::Single, ..base });
    if let Some(dir) = &o.out_dir {
        write_hits(&dir.join(format!("{name}_hits.bin")), scene, &reference)?;
    }
    let surf = rays::surfaces(scene, &camera, &reference);
    let shadow = rays::shadow_rays(&surf, o.light, scene.offset_scale);
    let incoherent = rays::incoherent_rays(&surf, scene.offset_scale);
    let mut sh_out = rays::Outputs::new(&shadow);
    let mut inc_out = rays::Outputs::new(&incoherent);
    let npix = o.width as usize * o.height as usize;

    let mut entries = Vec::new();
    for &threads in &o.threads {
        let pool = thread_pool(threads);
        let nt = pool.current_num_threads();
        let s: Vec<RenderSettings> = modes.iter().map(|&mode| RenderSettings { mode, ..base }).collect();
        let mut last: Vec<Vec<PrimaryHit>> = vec![Vec::new(); modes.len()];
        let prim = interleaved(modes.len(), &plan, |i| {
            last[i] = trace_primary_image(&pool, scene, &camera, &s[i]);
        });
        for (i, &m) in modes.iter().enumerate() {
            let hits = last[i].iter().filter(|h| h.prim != u32::MAX).count();
            let mut e = entry("primary", m, nt, npix, hits, prim[i]);
            e.prim_mismatch_vs_ref = Some(last[i].iter().zip(&reference).filter(|(a, b)| a.prim != b.prim).count());
            entries.push(e);
        }
        if !shadow.is_empty() {
            let mut occ = vec![0; modes.len()];
            let st = interleaved(modes.len(), &plan, |i| {
                rays::occlusion_pass(&pool, scene, modes[i], TriangleTestKind::Bary, &shadow, &mut sh_out.occluded);
                occ[i] = sh_out.occluded_count();
            });
            for (i, &m) in modes.iter().enumerate() {
                entries.push(entry("shadow", m, nt, rays::ray_count(&shadow), occ[i], st[i]));
            }
            let mut hit = vec![0; modes.len()];
            let st = interleaved(modes.len(), &plan, |i| {
                rays::nearest_pass(&pool, scene, modes[i], TriangleTestKind::Bary, &incoherent, &mut inc_out.nearest);
                hit[i] = inc_out.hit_count();
            });
            for (i, &m) in modes.iter().enumerate() {
                entries.push(entry("incoherent", m, nt, rays::ray_count(&incoherent), hit[i], st[i]));
            }
        }
        let st = interleaved(modes.len(), &plan, |i| {
            std::hint::black_box(render_image_in(&pool, scene, &camera, &s[i], false));
        });
        let hits = reference.iter().filter(|h| h.prim != u32::MAX).count();
        for (i, &m) in modes.iter().enumerate() {
            entries.push(entry("shaded", m, nt, npix, hits, st[i]));
        }
    }
    let b = scene.stats();
    let report = PeerReport {
        peer: name,
        tracer: "rtrt (kd-tree after Wald et al. 2001)".into(),
        triangles: n_input,
        triangles_kept: b.triangles,
        load_ms: loaded.stats.load_ms,
        builds,
        modes: entries,
        memory: crate::rss::MemoryReport::of(b),
        notes: "primary: rays made inside the timed loop (packet by packet, as the renderer does), hits stored \
                row-major; shadow (toward the light, t_max = its distance) and incoherent (one cosine bounce) \
                rays made before timing from the single-ray primary hits, in 4x4-pixel-block order, chunks of \
                1024 rays per thread task; shaded: whole frame (Phong, one shadow ray per hit); builds: \
                triangle records + kd-tree"
            .into(),
    };
    let text = serde_json::to_string_pretty(&report)?;
    std::fs::write(&o.json, text).with_context(|| format!("writing {}", o.json.display()))?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_with_minus_signs_parse() {
        assert_eq!(parse_vec3("-400,230,-600").unwrap(), Vec3::new(-400.0, 230.0, -600.0));
        assert_eq!(parse_vec3(" 1.5, -2e-3 ,3").unwrap(), Vec3::new(1.5, -0.002, 3.0));
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("a,b,c").is_err());
    }

    #[test]
    fn harness_mode_writes_the_json_and_file_order_hits() {
        let dir = std::env::temp_dir().join(format!("rtrt-peer-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Two quads (four triangles in file order), a small near one in front of a large far one.
        let obj = dir.join("m.obj");
        std::fs::write(
            &obj,
            "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv -4 -4 -2\nv 4 -4 -2\nv 4 4 -2\nv -4 4 -2\n\
             f 1 2 3 4\nf 5 6 7 8\n",
        )
        .unwrap();
        let json = dir.join("mine.json");
        let o = PeerOptions {
            obj,
            eye: Vec3::new(0.0, 0.0, 5.0),
            look: Vec3::ZERO,
            up: Vec3::Y,
            fov_deg: 60.0,
            width: 16,
            height: 8,
            light: Vec3::new(0.0, 0.0, 5.0),
            reps: 1,
            min_time_s: 0.0,
            budget_s: 10.0,
            out_dir: Some(dir.clone()),
            json: json.clone(),
            modes: TraceMode::available_modes(),
            threads: vec![1, 2],
        };
        let r = run(&o).unwrap();
        assert_eq!(r.peer, "mine");
        assert_eq!(r.triangles, 4);
        assert_eq!(r.builds.len(), 2);
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        for k in ["peer", "builds", "modes"] {
            assert!(v.get(k).is_some(), "missing {k}");
        }
        for m in v["modes"].as_array().unwrap() {
            for k in ["mode", "threads", "rays", "hits", "median_s", "min_s", "max_s", "n", "mrays_s"] {
                assert!(m.get(k).is_some(), "missing modes[].{k}");
            }
            if m["kind"] == "primary" {
                assert_eq!(m["prim_mismatch_vs_ref"], 0);
            }
        }
        let bytes = std::fs::read(dir.join("mine_hits.bin")).unwrap();
        assert_eq!(bytes.len(), 16 * 8 * 8);
        let rec = |i: usize| {
            let id = i32::from_le_bytes(bytes[i * 8..i * 8 + 4].try_into().unwrap());
            let t = f32::from_le_bytes(bytes[i * 8 + 4..i * 8 + 8].try_into().unwrap());
            (id, t)
        };
        // A pixel next to the centre sees the near quad (triangle 0 or 1) at t of about 5; a corner the far one or nothing.
        let (id, t) = rec(4 * 16 + 8);
        assert!(id == 0 || id == 1, "{id}");
        assert!((t - 5.0).abs() < 0.1, "{t}");
        let (id, t) = rec(0);
        assert!(id == 2 || id == 3 || (id == -1 && t == f32::INFINITY), "{id} {t}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
