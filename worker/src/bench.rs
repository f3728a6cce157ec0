//! `rtrt-worker bench`: the paper's measures on one scene.
//!
//! For each trace mode and thread count: primary-ray throughput (rays only,
//! no shading) and microseconds per primary ray for the whole shaded frame
//! (the paper's Table 3 measure), each the median of several passes after a
//! warm-up pass. Modes are timed interleaved, round after round, so a slow
//! spell of a shared machine hits them alike.

use crate::scene_setup;
use anyhow::{Context, Result};
use rtrt_core::{render_image_in, thread_pool, trace_primary_image, Camera, RenderSettings, TraceMode, TreeStats};
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Scene spec.
    pub scene: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Thread counts to measure.
    pub threads: Vec<usize>,
    /// Trace modes to measure.
    pub modes: Vec<TraceMode>,
    /// Timed passes per measure (at least).
    pub runs: usize,
    /// Keep timing until this many seconds were timed per measure.
    pub min_time_s: f64,
}

/// One mode at one thread count.
#[derive(Clone, Debug, Serialize)]
pub struct ModeResult {
    /// Mode name.
    pub mode: String,
    /// Threads.
    pub threads: usize,
    /// Primary rays per second (millions), rays only.
    pub primary_mrays_per_s: f64,
    /// Microseconds per primary ray for the fully shaded frame.
    pub us_per_primary_ray_shaded: f64,
    /// Timed passes behind the primary figure.
    pub primary_runs: usize,
    /// Timed passes behind the shaded figure.
    pub shaded_runs: usize,
}

/// Tree statistics as the JSON reports them.
#[derive(Clone, Debug, Serialize)]
pub struct TreeReport {
    /// All nodes.
    pub nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Empty leaves.
    pub empty_leaves: usize,
    /// Deepest leaf.
    pub max_depth: u32,
    /// Mean leaf depth.
    pub avg_depth: f64,
    /// Mean triangles per non-empty leaf.
    pub avg_leaf_tris: f64,
    /// SAH cost.
    pub sah_cost: f64,
    /// Build time (ms).
    pub build_ms: f64,
    /// Bytes of nodes and item lists.
    pub memory_bytes: usize,
}

impl From<&TreeStats> for TreeReport {
    fn from(t: &TreeStats) -> Self {
        TreeReport {
            nodes: t.nodes,
            leaves: t.leaves,
            empty_leaves: t.empty_leaves,
            max_depth: t.max_depth,
            avg_depth: t.avg_depth,
            avg_leaf_tris: t.avg_leaf_tris,
            sah_cost: t.sah_cost,
            build_ms: t.build_ms,
            memory_bytes: t.memory_bytes,
        }
    }
}

/// The whole bench result (`--json` prints it).
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Scene spec.
    pub scene: String,
    /// Triangles kept.
    pub triangles: usize,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// kd-tree build time (ms).
    pub build_ms: f64,
    /// Load time (ms).
    pub load_ms: f64,
    /// Tree statistics.
    pub tree: TreeReport,
    /// Per mode and thread count.
    pub modes: Vec<ModeResult>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Times `f` for each entry interleaved: a warm-up round, then rounds until
/// every entry has `runs` samples and `min_time_s` seconds.
fn interleaved(n: usize, runs: usize, min_time_s: f64, mut f: impl FnMut(usize)) -> Vec<Vec<f64>> {
    let mut samples = vec![Vec::new(); n];
    for i in 0..n {
        f(i);
    }
    let mut timed = vec![0.0; n];
    while samples.iter().zip(&timed).any(|(s, &t)| s.len() < runs || t < min_time_s) && samples[0].len() < 200 {
        for i in 0..n {
            let t = Instant::now();
            f(i);
            let s = t.elapsed().as_secs_f64();
            samples[i].push(s);
            timed[i] += s;
        }
    }
    samples
}

/// Runs the bench.
pub fn run(o: &BenchOptions) -> Result<BenchReport> {
    let setup = scene_setup::load_and_prepare(&o.scene)?;
    let scene = &setup.scene;
    let camera = Camera::new(&scene.camera_desc(), o.width, o.height).context("the scene's camera")?;
    let rays = o.width as f64 * o.height as f64;
    let mut modes = Vec::new();
    for &threads in &o.threads {
        let pool = thread_pool(threads);
        let settings: Vec<RenderSettings> = o
            .modes
            .iter()
            .map(|&mode| RenderSettings { width: o.width, height: o.height, mode, ..Default::default() })
            .collect();
        let mut primary = interleaved(settings.len(), o.runs, o.min_time_s, |i| {
            std::hint::black_box(trace_primary_image(&pool, scene, &camera, &settings[i]));
        });
        let mut shaded = interleaved(settings.len(), o.runs, o.min_time_s, |i| {
            std::hint::black_box(render_image_in(&pool, scene, &camera, &settings[i], false));
        });
        for (i, s) in settings.iter().enumerate() {
            let (np, ns) = (primary[i].len(), shaded[i].len());
            modes.push(ModeResult {
                mode: s.mode.resolve().name().to_string(),
                threads: pool.current_num_threads(),
                primary_mrays_per_s: rays / median(&mut primary[i]) / 1e6,
                us_per_primary_ray_shaded: median(&mut shaded[i]) * 1e6 / rays,
                primary_runs: np,
                shaded_runs: ns,
            });
        }
    }
    let b = scene.stats();
    Ok(BenchReport {
        scene: o.scene.clone(),
        triangles: b.triangles,
        width: o.width,
        height: o.height,
        build_ms: b.tree.build_ms,
        load_ms: setup.load.load_ms,
        tree: TreeReport::from(&b.tree),
        modes,
    })
}

/// The report as an aligned table.
pub fn table(r: &BenchReport) -> String {
    let mut s = format!(
        "scene {} ({} triangles, {}x{}), kd-tree build {:.1} ms\n{:<10} {:>7} {:>16} {:>22}\n",
        r.scene,
        r.triangles,
        r.width,
        r.height,
        r.build_ms,
        "mode",
        "threads",
        "primary Mrays/s",
        "us/primary ray shaded"
    );
    for m in &r.modes {
        s += &format!(
            "{:<10} {:>7} {:>16.2} {:>22.4}\n",
            m.mode, m.threads, m.primary_mrays_per_s, m.us_per_primary_ray_shaded
        );
    }
    s
}
