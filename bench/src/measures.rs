//! `bench`: the paper's measures on one scene.
//!
//! For each trace mode and thread count: primary-ray throughput (rays only,
//! no shading), microseconds per primary ray for the whole shaded frame (the
//! paper's Table 3 measure), shadow-ray and incoherent-ray throughput (rays
//! made before timing from the primary hits, see [`rays`]) and full shaded
//! frames per second at 512x512 and 1024x1024; with `--spp N`, the time of
//! an image of N accumulated samples per pixel (what a resting camera
//! shows after N frames, see [`rtrt_core::render_samples_in`]). Then what
//! each shading specialisation saves, peak memory and bytes per triangle.
//!
//! Every figure is the median of several passes after a warm-up pass; the
//! modes of one measure are timed interleaved, round after round, so a slow
//! spell of a shared machine hits them alike (see [`timing`]).
//!
//! [`peer`] is the same tracer driven by the peer harness's command line
//! (`--obj FILE --eye=..`), writing the harness's JSON and hits file.

pub mod peer;
pub mod rays;
pub mod timing;

use anyhow::{Context, Result};
use rtrt_core::{
    render_image_in, render_samples_in, thread_pool, tile_misses_scene, trace_primary_image, Camera, ForceWork,
    PreparedScene, RenderSettings, SceneFeatures, TileRect, TraceMode, TreeStats, TriangleTestKind,
};
use serde::Serialize;
use timing::{interleaved, Plan};

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// The scene spec as given (`PATH/scenes.toml:NAME`, an OBJ, `builtin:...`).
    pub scene: String,
    /// Image width (primary, shadow and incoherent rays, us per shaded ray).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Thread counts to measure.
    pub threads: Vec<usize>,
    /// Trace modes to measure.
    pub modes: Vec<TraceMode>,
    /// Timed passes per measure (at least).
    pub runs: usize,
    /// Keep timing until this many seconds were timed per measure.
    pub min_time_s: f64,
    /// Keep only the first N lights of the scene (`None`: all).
    pub max_lights: Option<usize>,
    /// Also time 1024x1024 shaded frames.
    pub fps_1024: bool,
    /// Also time what each specialisation saves.
    pub specialisations: bool,
    /// The ray/triangle test every measure runs.
    pub triangle_test: TriangleTestKind,
    /// Also time images of this many accumulated samples per pixel.
    pub spp: Option<u32>,
}

/// One mode at one thread count.
#[derive(Clone, Debug, Serialize)]
pub struct ModeResult {
    /// Mode name.
    pub mode: String,
    /// Packet shape in pixels (`1x1` for single rays).
    pub packet: String,
    /// Render threads of this measure (the rayon pool's size).
    pub threads: usize,
    /// Primary rays per second (millions), rays only.
    pub primary_mrays_per_s: f64,
    /// Microseconds per primary ray for the fully shaded frame at the
    /// bench's width x height (512x512 by default).
    pub us_per_primary_ray_shaded: f64,
    /// Shadow rays per second (millions), one per primary hit toward the
    /// first light; `None` when the scene has no light.
    pub shadow_mrays_per_s: Option<f64>,
    /// Diffuse-bounce rays per second (millions), one per primary hit.
    pub incoherent_mrays_per_s: Option<f64>,
    /// Shaded frames per second at 512x512.
    pub fps_shaded_512: f64,
    /// Shaded frames per second at 1024x1024 (`None` when not measured).
    pub fps_shaded_1024: Option<f64>,
    /// Timed passes behind the primary figure.
    pub primary_runs: usize,
    /// Timed passes behind the shaded figure.
    pub shaded_runs: usize,
    /// Milliseconds per shaded image of [`BenchReport::spp`] accumulated
    /// samples per pixel at the bench's width x height (`None` without `--spp`).
    pub ms_per_spp_image: Option<f64>,
    /// The same per sample: `ms_per_spp_image / spp`.
    pub ms_per_sample: Option<f64>,
    /// Timed passes behind the accumulated-samples figure.
    pub spp_runs: Option<usize>,
}

/// Writes core's tree statistics into the JSON report (core itself has no
/// serde), field for field under the same names.
fn serialize_tree<S: serde::Serializer>(t: &TreeStats, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeStruct;
    let mut m = s.serialize_struct("TreeStats", 10)?;
    m.serialize_field("nodes", &t.nodes)?;
    m.serialize_field("leaves", &t.leaves)?;
    m.serialize_field("empty_leaves", &t.empty_leaves)?;
    m.serialize_field("max_depth", &t.max_depth)?;
    m.serialize_field("avg_depth", &t.avg_depth)?;
    m.serialize_field("avg_leaf_tris", &t.avg_leaf_tris)?;
    m.serialize_field("item_refs", &t.item_refs)?;
    m.serialize_field("sah_cost", &t.sah_cost)?;
    m.serialize_field("build_ms", &t.build_ms)?;
    m.serialize_field("memory_bytes", &t.memory_bytes)?;
    m.end()
}

/// What one specialisation saves: a shaded frame with its `ForceWork` flag
/// set (the general path) against the default frame.
#[derive(Clone, Debug, Serialize)]
pub struct Skipped {
    /// The `ForceWork` flag.
    pub flag: String,
    /// Whether the specialisation applies to this scene (the scene lacks
    /// the feature, or has tiles that miss it); where it does not, forcing
    /// changes nothing and no time is measured.
    pub applies: bool,
    /// Why it applies or not.
    pub reason: String,
    /// Median ms per default frame (same interleaved rounds).
    pub default_ms: Option<f64>,
    /// Median ms per frame with the flag forced.
    pub forced_ms: Option<f64>,
    /// `forced_ms - default_ms`.
    pub saving_ms: Option<f64>,
    /// `saving_ms / forced_ms`: the share of the general path's frame time the specialisation removes.
    pub saving_fraction: Option<f64>,
}

/// How the specialisation savings were measured.
#[derive(Clone, Debug, Serialize)]
pub struct SkippedReport {
    /// Mode (the fastest this CPU runs).
    pub mode: String,
    /// Render threads the savings were timed on (the first of `--threads`).
    pub threads: usize,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// One entry per `ForceWork` flag, in the order `ForceWork` lists them.
    pub flags: Vec<Skipped>,
}

/// The whole bench result (`--json` prints it).
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// The scene spec as given.
    pub scene: String,
    /// Triangles kept.
    pub triangles: usize,
    /// Degenerate triangles dropped before the build.
    pub degenerate_dropped: usize,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The ray/triangle test measured (`bary` or `watertight`).
    pub triangle_test: String,
    /// kd-tree build time (ms).
    pub build_ms: f64,
    /// Triangle records and shading data (ms, before the tree build).
    pub prepare_ms: f64,
    /// Reading and parsing the scene files (ms, before preparing).
    pub load_ms: f64,
    /// Tree statistics.
    #[serde(serialize_with = "serialize_tree")]
    pub tree: TreeStats,
    /// Lights used by shading (after `--max-lights`).
    pub lights: usize,
    /// Which lights the shadow-ray measure uses.
    pub shadow_light: String,
    /// Shadow rays per pass (one per primary hit).
    pub shadow_rays: usize,
    /// Of which occluded.
    pub shadow_occluded: usize,
    /// Incoherent rays per pass (one per primary hit).
    pub incoherent_rays: usize,
    /// Of which hit something.
    pub incoherent_hits: usize,
    /// What shading needs for this scene.
    pub features: FeaturesReport,
    /// Per mode and thread count.
    pub modes: Vec<ModeResult>,
    /// Peak resident memory and bytes per triangle.
    #[serde(flatten)]
    pub memory: crate::rss::MemoryReport,
    /// What each specialisation saves (`None` when not measured).
    pub skipped: Option<SkippedReport>,
    /// Samples per pixel of the accumulated images (`--spp`).
    pub spp: Option<u32>,
    /// The accumulated image's FNV-1a 64 hash (16 hex digits) over its
    /// row-major RGB8 bytes: the same in every mode and thread count (the
    /// bench fails otherwise), and the same as the pixels `rtrt-worker render
    /// --spp N` writes.
    pub spp_pixels_hash: Option<String>,
}

/// [`SceneFeatures`] for the JSON.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FeaturesReport {
    /// Some light: shading traces shadow rays.
    pub lights: bool,
    /// Some material has a texture: texcoords are interpolated and texels fetched.
    pub textures: bool,
    /// Some material reflects: shading traces mirror rays.
    pub reflections: bool,
    /// Some triangle has vertex normals: they are interpolated (otherwise geometric normals).
    pub vertex_normals: bool,
    /// Some material has a specular colour: the Phong lobe is evaluated.
    pub specular: bool,
}

impl From<SceneFeatures> for FeaturesReport {
    fn from(f: SceneFeatures) -> Self {
        FeaturesReport {
            lights: f.lights,
            textures: f.textures,
            reflections: f.reflections,
            vertex_normals: f.vertex_normals,
            specular: f.specular,
        }
    }
}

/// The concrete modes of `modes`, each once, in order.
pub fn concrete_modes(modes: &[TraceMode]) -> Vec<TraceMode> {
    let mut out: Vec<TraceMode> = Vec::new();
    for m in modes.iter().map(|m| m.resolve()) {
        if !out.contains(&m) {
            out.push(m);
        }
    }
    out
}

/// Loads `spec`, keeps the first `max_lights` lights, and builds it.
pub fn load(spec: &str, max_lights: Option<usize>) -> Result<(PreparedScene, f64)> {
    let mut loaded = rtrt_scenes::load_scene(spec).with_context(|| format!("loading scene '{spec}'"))?;
    if let Some(n) = max_lights {
        loaded.desc.lights.truncate(n);
    }
    let scene = PreparedScene::build(loaded.desc).with_context(|| format!("preparing scene '{spec}'"))?;
    Ok((scene, loaded.stats.load_ms))
}

fn settings(w: u32, h: u32, mode: TraceMode, triangle_test: TriangleTestKind) -> RenderSettings {
    RenderSettings { width: w, height: h, mode, triangle_test, ..Default::default() }
}

/// Runs the bench.
pub fn run(o: &BenchOptions) -> Result<BenchReport> {
    if o.spp == Some(0) {
        anyhow::bail!("--spp must be at least 1");
    }
    let (scene, load_ms) = load(&o.scene, o.max_lights)?;
    let scene = &scene;
    let camera = Camera::new(&scene.camera_desc(), o.width, o.height).context("the scene's camera")?;
    let cam512 = Camera::new(&scene.camera_desc(), 512, 512).context("the scene's camera")?;
    let cam1024 = Camera::new(&scene.camera_desc(), 1024, 1024).context("the scene's camera")?;
    let modes = concrete_modes(&o.modes);
    let plan = Plan::new(o.runs, o.min_time_s);
    let plan1024 = Plan::new((o.runs / 2).max(3), 0.0);
    let same512 = o.width == 512 && o.height == 512;
    let mut spp_hash: Option<u64> = None;

    // Secondary rays, made once before any timing from the primary hits.
    let pool1 = thread_pool(1);
    let tt = o.triangle_test;
    let hits = trace_primary_image(&pool1, scene, &camera, &settings(o.width, o.height, TraceMode::Auto, tt));
    let surf = rays::surfaces(scene, &camera, &hits);
    let shadow = scene.lights.first().map(|l| rays::shadow_rays(&surf, l.position, scene.offset_scale));
    let incoherent = rays::incoherent_rays(&surf, scene.offset_scale);
    let mut shadow_out = shadow.as_deref().map(rays::Outputs::new);
    let mut inc_out = rays::Outputs::new(&incoherent);
    let n_primary = o.width as f64 * o.height as f64;

    let mut results = Vec::new();
    for &threads in &o.threads {
        let pool = thread_pool(threads);
        let nt = pool.current_num_threads();
        let s: Vec<RenderSettings> = modes.iter().map(|&m| settings(o.width, o.height, m, tt)).collect();
        let primary = interleaved(modes.len(), &plan, |i| {
            std::hint::black_box(trace_primary_image(&pool, scene, &camera, &s[i]));
        });
        let shaded = interleaved(modes.len(), &plan, |i| {
            std::hint::black_box(render_image_in(&pool, scene, &camera, &s[i], false));
        });
        let shaded512 = if same512 {
            shaded.clone()
        } else {
            let s512: Vec<RenderSettings> = modes.iter().map(|&m| settings(512, 512, m, tt)).collect();
            interleaved(modes.len(), &plan, |i| {
                std::hint::black_box(render_image_in(&pool, scene, &cam512, &s512[i], false));
            })
        };
        let shadow_t = match (&shadow, &mut shadow_out) {
            (Some(chunks), Some(out)) => Some(interleaved(modes.len(), &plan, |i| {
                rays::occlusion_pass(&pool, scene, modes[i], tt, chunks, &mut out.occluded);
            })),
            _ => None,
        };
        let inc_t = (!incoherent.is_empty()).then(|| {
            interleaved(modes.len(), &plan, |i| {
                rays::nearest_pass(&pool, scene, modes[i], tt, &incoherent, &mut inc_out.nearest);
            })
        });
        let f1024 = o.fps_1024.then(|| {
            let s1024: Vec<RenderSettings> = modes.iter().map(|&m| settings(1024, 1024, m, tt)).collect();
            interleaved(modes.len(), &plan1024, |i| {
                std::hint::black_box(render_image_in(&pool, scene, &cam1024, &s1024[i], false));
            })
        });
        let spp_t = o.spp.map(|spp| {
            let mut last: Vec<Option<Vec<rtrt_core::Rgb8>>> = vec![None; modes.len()];
            let t = interleaved(modes.len(), &plan, |i| {
                last[i] = Some(render_samples_in(&pool, scene, &camera, &s[i], spp, false).pixels);
            });
            (t, last)
        });
        if let Some((_, last)) = &spp_t {
            for (m, px) in modes.iter().zip(last) {
                let h = rtrt_proto::pixels_hash(px.as_deref().unwrap_or_default().as_flattened());
                match spp_hash {
                    Some(first) if first != h => anyhow::bail!(
                        "the accumulated image differs in mode {} on {nt} threads ({h:016x}, not {first:016x})",
                        m.name()
                    ),
                    _ => spp_hash = Some(h),
                }
            }
        }
        let n_shadow = shadow.as_deref().map_or(0, rays::ray_count) as f64;
        let n_inc = rays::ray_count(&incoherent) as f64;
        for (i, &m) in modes.iter().enumerate() {
            results.push(ModeResult {
                mode: m.name().to_string(),
                packet: m.shape().to_string(),
                threads: nt,
                primary_mrays_per_s: n_primary / primary[i].median_s / 1e6,
                us_per_primary_ray_shaded: shaded[i].median_s * 1e6 / n_primary,
                shadow_mrays_per_s: shadow_t.as_ref().map(|t| n_shadow / t[i].median_s / 1e6),
                incoherent_mrays_per_s: inc_t.as_ref().map(|t| n_inc / t[i].median_s / 1e6),
                fps_shaded_512: 1.0 / shaded512[i].median_s,
                fps_shaded_1024: f1024.as_ref().map(|t| 1.0 / t[i].median_s),
                primary_runs: primary[i].n,
                shaded_runs: shaded[i].n,
                ms_per_spp_image: spp_t.as_ref().map(|(t, _)| t[i].median_s * 1e3),
                ms_per_sample: spp_t.as_ref().zip(o.spp).map(|((t, _), spp)| t[i].median_s * 1e3 / spp as f64),
                spp_runs: spp_t.as_ref().map(|(t, _)| t[i].n),
            });
        }
    }
    let skipped = o.specialisations.then(|| {
        let threads = o.threads.first().copied().unwrap_or(1);
        specialisation_savings(scene, &camera, threads, o.width, o.height, tt, &plan)
    });
    let b = scene.stats();
    Ok(BenchReport {
        scene: o.scene.clone(),
        triangles: b.triangles,
        degenerate_dropped: b.degenerate_dropped,
        width: o.width,
        height: o.height,
        triangle_test: tt.name().to_string(),
        build_ms: b.tree.build_ms,
        prepare_ms: b.prepare_ms,
        load_ms,
        tree: b.tree.clone(),
        lights: scene.lights.len(),
        shadow_light: if scene.lights.is_empty() { "none (no light)".into() } else { "first light".into() },
        shadow_rays: shadow.as_deref().map_or(0, rays::ray_count),
        shadow_occluded: shadow_out.as_ref().map_or(0, rays::Outputs::occluded_count),
        incoherent_rays: rays::ray_count(&incoherent),
        incoherent_hits: inc_out.hit_count(),
        features: scene.features.into(),
        modes: results,
        memory: crate::rss::MemoryReport::of(b),
        skipped,
        spp: o.spp,
        spp_pixels_hash: spp_hash.map(|h| format!("{h:016x}")),
    })
}

/// Times a default frame against one with each applicable `ForceWork` flag
/// set, interleaved, in the fastest mode on `threads` threads.
pub fn specialisation_savings(
    scene: &PreparedScene,
    camera: &Camera,
    threads: usize,
    width: u32,
    height: u32,
    triangle_test: TriangleTestKind,
    plan: &Plan,
) -> SkippedReport {
    let f = scene.features;
    let tiles = TileRect::grid(width, height, RenderSettings::default().tile_size);
    let empty = tiles.iter().filter(|&&r| tile_misses_scene(scene, camera, r)).count();
    let has = |b: bool, what: &str| {
        if b {
            (false, format!("the scene has {what}: the general path runs anyway"))
        } else {
            (true, format!("the scene has no {what}"))
        }
    };
    let candidates: Vec<(&str, (bool, String), ForceWork)> = vec![
        ("lights", has(f.lights, "lights"), ForceWork { lights: true, ..Default::default() }),
        ("textures", has(f.textures, "textured materials"), ForceWork { textures: true, ..Default::default() }),
        ("reflections", has(f.reflections, "mirrors"), ForceWork { reflections: true, ..Default::default() }),
        (
            "vertex_normals",
            has(f.vertex_normals, "vertex normals"),
            ForceWork { vertex_normals: true, ..Default::default() },
        ),
        (
            "empty_tiles",
            if empty > 0 {
                (true, format!("{empty} of {} tiles miss the scene", tiles.len()))
            } else {
                (false, format!("none of the {} tiles misses the scene", tiles.len()))
            },
            ForceWork { empty_tiles: true, ..Default::default() },
        ),
    ];
    let pool = thread_pool(threads);
    let base = settings(width, height, TraceMode::Auto, triangle_test);
    let mut runs = vec![base];
    for (_, (applies, _), force) in &candidates {
        if *applies {
            runs.push(RenderSettings { force: *force, ..base });
        }
    }
    let t = interleaved(runs.len(), plan, |i| {
        std::hint::black_box(render_image_in(&pool, scene, camera, &runs[i], false));
    });
    let default_ms = t[0].median_s * 1e3;
    let mut k = 0;
    let flags = candidates
        .into_iter()
        .map(|(flag, (applies, reason), _)| {
            let forced = applies.then(|| {
                k += 1;
                t[k].median_s * 1e3
            });
            Skipped {
                flag: flag.to_string(),
                applies,
                reason,
                default_ms: applies.then_some(default_ms),
                forced_ms: forced,
                saving_ms: forced.map(|x| x - default_ms),
                saving_fraction: forced.map(|x| (x - default_ms) / x),
            }
        })
        .collect();
    SkippedReport {
        mode: TraceMode::Auto.resolve().name().to_string(),
        threads: pool.current_num_threads(),
        width,
        height,
        flags,
    }
}

fn opt(x: Option<f64>, prec: usize) -> String {
    x.map_or("-".into(), |v| format!("{v:.prec$}"))
}

/// The report as aligned tables.
pub fn table(r: &BenchReport) -> String {
    let mut s = format!(
        "scene {} ({} triangles, {}x{}, triangle test {}), kd-tree build {:.1} ms, {:.1} bytes/triangle, peak RSS {}\n",
        r.scene,
        r.triangles,
        r.width,
        r.height,
        r.triangle_test,
        r.build_ms,
        r.memory.bytes_per_triangle,
        r.memory.peak_rss_bytes.map_or("-".into(), |b| format!("{:.1} MB", b as f64 / 1e6)),
    );
    s += &format!(
        "shadow rays: {} ({} occluded, {}); incoherent rays: {} ({} hit)\n",
        r.shadow_rays, r.shadow_occluded, r.shadow_light, r.incoherent_rays, r.incoherent_hits
    );
    s += &format!(
        "{:<10} {:>5} {:>7} {:>10} {:>12} {:>10} {:>12} {:>9} {:>10}\n",
        "mode", "pkt", "threads", "primary", "us/ray shd", "shadow", "incoherent", "fps 512", "fps 1024"
    );
    for m in &r.modes {
        s += &format!(
            "{:<10} {:>5} {:>7} {:>10.2} {:>12.4} {:>10} {:>12} {:>9.1} {:>10}\n",
            m.mode,
            m.packet,
            m.threads,
            m.primary_mrays_per_s,
            m.us_per_primary_ray_shaded,
            opt(m.shadow_mrays_per_s, 2),
            opt(m.incoherent_mrays_per_s, 2),
            m.fps_shaded_512,
            opt(m.fps_shaded_1024, 2)
        );
    }
    s += "(primary, shadow, incoherent: Mrays/s)\n";
    if let Some(spp) = r.spp {
        s += &format!(
            "accumulated samples ({spp} spp, {}x{}, pixels {}):\n",
            r.width,
            r.height,
            r.spp_pixels_hash.as_deref().unwrap_or("-")
        );
        s += &format!("  {:<10} {:>7} {:>12} {:>12}\n", "mode", "threads", "ms/image", "ms/sample");
        for m in &r.modes {
            s += &format!(
                "  {:<10} {:>7} {:>12} {:>12}\n",
                m.mode,
                m.threads,
                opt(m.ms_per_spp_image, 1),
                opt(m.ms_per_sample, 2)
            );
        }
    }
    if let Some(k) = &r.skipped {
        s += &format!("specialisation savings ({}, {} thread(s), {}x{}):\n", k.mode, k.threads, k.width, k.height);
        for f in &k.flags {
            s += &format!(
                "  {:<15} {:>10} ms forced {:>10} ms default {:>8} ms saved {:>7}  {}\n",
                f.flag,
                opt(f.forced_ms, 2),
                opt(f.default_ms, 2),
                opt(f.saving_ms, 2),
                f.saving_fraction.map_or("-".into(), |x| format!("{:.1}%", x * 100.0)),
                f.reason
            );
        }
    }
    s
}
