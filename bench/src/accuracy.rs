//! `accuracy`: what each speed trick costs in correctness.
//!
//! For each triangle test (the paper's projected barycentric test and the
//! watertight test) and each trace mode: primary-ray throughput, and the
//! error against the double-precision reference tracer on the very same f32
//! rays: hit/miss disagreements, different triangles (ties aside), depth
//! error, false misses of random rays from inside the scene's bounds, and the
//! shaded image's RMSE and PSNR against the reference image. Every figure
//! runs through the renderer's own entry points, so each mode is measured,
//! not assumed.
//!
//! The scene can be translated and scaled first (`--translate`, `--scale`),
//! to measure how far from the origin and at what size f32 stays accurate.
//! `--closed-mesh-rays N` adds the escape test: N random rays from inside
//! each of a set of closed meshes per test and mode, counting the rays that
//! hit nothing.

use crate::batch::{trace_nearest, BatchScratch, RayBatch};
use crate::reference::{image as refimage, ReferenceScene};
use anyhow::{bail, Context, Result};
use glam::Vec3;
use rayon::prelude::*;
use rtrt_core::{
    render_image_in, thread_pool, trace_primary_image, Camera, Material, PointLight, PreparedScene, PrimaryHit,
    RenderSettings, SceneDesc, TraceMode, TriangleDesc,
};
use serde::Serialize;
use std::time::Instant;

pub use rtrt_core::TriangleTestKind;

/// What to measure.
#[derive(Clone, Debug)]
pub struct AccuracyOptions {
    /// Scene spec.
    pub scene: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Threads (0 = one per core).
    pub threads: usize,
    /// Reflection bounces of the shaded images.
    pub max_depth: u32,
    /// Triangle tests to measure.
    pub tests: Vec<TriangleTestKind>,
    /// Added to every position (and the camera and lights) before the build.
    pub translate: f32,
    /// Every position (and the camera and lights) is multiplied by this first.
    pub scale: f32,
    /// Random rays from inside the scene bounds for the false-miss count.
    pub random_rays: usize,
    /// Seconds of timing per throughput figure (at least 5 passes, interleaved).
    pub min_time_s: f64,
    /// Rays per closed mesh, test and mode for the escape test (0: skip it).
    pub closed_mesh_rays: u64,
    /// Trace modes to measure.
    pub modes: Vec<TraceMode>,
}

/// One triangle test in one trace mode.
#[derive(Clone, Debug, Serialize)]
pub struct Variant {
    /// `bary` or `watertight`.
    pub triangle_test: String,
    /// Trace mode as asked for.
    pub mode: String,
    /// The mode it resolved to on this machine.
    pub resolved_mode: String,
    /// Primary rays per second (millions), rays only, median pass.
    pub mrays_per_s: f64,
    /// Fraction of pixels whose hit/miss differs from the reference.
    pub hitmiss_frac: f64,
    /// Fraction of pixels that hit a different triangle than the reference
    /// (both hit; same `t` within 1e-6 relative counts as a tie, not a mismatch).
    pub prim_mismatch_frac: f64,
    /// 99th percentile of `|t - t_ref| / t_ref` over pixels hitting the same triangle.
    pub depth_rel_p99: f64,
    /// Maximum of the same.
    pub depth_rel_max: f64,
    /// Random rays from inside the bounds that the reference sees hit and this variant misses.
    pub escapes: u64,
    /// Random rays tested for escapes.
    pub escape_rays: u64,
    /// The largest reference `t` among the escapes (0 when none): tiny values
    /// mean rays starting on a surface, not cracks.
    pub escape_ref_t_max: f64,
    /// Primary rays the reference sees hit and this variant misses.
    pub primary_false_misses: u64,
    /// RMSE of the shaded sRGB8 image against the reference image, 8-bit units.
    pub rmse: f64,
    /// PSNR of the same, dB (+inf is printed as null in JSON).
    pub psnr_db: Option<f64>,
    /// Fraction of pixels darker than the reference by more than 2 codes in
    /// some channel: false shadows (acne, self-shadowing at seams).
    pub darker_px_frac: f64,
    /// Fraction of pixels brighter than the reference by more than 2 codes:
    /// missing shadows (light leaking through cracks), or other hits.
    pub brighter_px_frac: f64,
}

/// Fractions of pixels of `ours` darker and brighter than `reference` by more than 2 sRGB8 codes.
pub fn darker_brighter(ours: &[[u8; 3]], reference: &[[u8; 3]]) -> (f64, f64) {
    let n = ours.len().max(1) as f64;
    let (mut d, mut b) = (0usize, 0usize);
    for (o, r) in ours.iter().zip(reference) {
        d += (0..3).any(|c| (o[c] as i32) < r[c] as i32 - 2) as usize;
        b += (0..3).any(|c| (o[c] as i32) > r[c] as i32 + 2) as usize;
    }
    (d as f64 / n, b as f64 / n)
}

/// The whole accuracy result (`--json` prints it).
#[derive(Clone, Debug, Serialize)]
pub struct AccuracyReport {
    /// Scene spec.
    pub scene: String,
    /// Primary rays per image.
    pub rays: u64,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Triangles kept.
    pub triangles: usize,
    /// Translation applied.
    pub translate: f32,
    /// Scale applied.
    pub scale: f32,
    /// Per test and mode.
    pub variants: Vec<Variant>,
    /// The closed-mesh escape test (empty when not run).
    pub closed_mesh: Vec<ClosedMeshResult>,
}

/// Rays from inside one closed mesh, traced by one test in one mode.
#[derive(Clone, Debug, Serialize)]
pub struct ClosedMeshResult {
    /// Mesh name.
    pub mesh: String,
    /// Triangles of the mesh.
    pub triangles: usize,
    /// `bary` or `watertight`.
    pub triangle_test: String,
    /// Trace mode as asked for.
    pub mode: String,
    /// The mode it resolved to on this machine.
    pub resolved_mode: String,
    /// Rays traced.
    pub rays: u64,
    /// Rays that hit nothing (each one went through a crack).
    pub escapes: u64,
    /// Millions of rays per second, all threads, making the random rays included.
    pub mrays_per_s: f64,
}

/// Scales then translates the scene's positions, camera and lights.
pub fn transform_scene(desc: &mut SceneDesc, scale: f32, translate: f32) {
    let f = |p: Vec3| p * scale + Vec3::splat(translate);
    for p in &mut desc.positions {
        *p = f(*p);
    }
    for l in &mut desc.lights {
        l.position = f(l.position);
        // Keep the irradiance at corresponding points: intensity / distance^2.
        l.intensity *= scale * scale;
    }
    if let Some(c) = desc.camera.as_mut() {
        c.eye = f(c.eye);
        c.look_at = f(c.look_at);
    }
}

/// Hit/miss, triangle and depth disagreement of `ours` with the reference.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HitErrors {
    /// Fraction of rays whose hit/miss differs.
    pub hitmiss_frac: f64,
    /// Fraction of rays hitting another triangle (not a tie).
    pub prim_mismatch_frac: f64,
    /// p99 relative depth error over same-triangle hits.
    pub depth_rel_p99: f64,
    /// Max relative depth error over same-triangle hits.
    pub depth_rel_max: f64,
    /// Reference hits, our misses.
    pub false_misses: u64,
}

/// Compares primary hits with the reference hits of the same rays.
pub fn compare_hits(ours: &[PrimaryHit], reference: &[Option<crate::reference::RefHit>]) -> HitErrors {
    let n = ours.len().max(1) as f64;
    let (mut hitmiss, mut mismatch, mut false_misses) = (0u64, 0u64, 0u64);
    let mut rel = Vec::new();
    for (o, r) in ours.iter().zip(reference) {
        let hit = o.prim != u32::MAX;
        match (hit, r) {
            (true, Some(r)) => {
                let e = (o.t as f64 - r.t).abs() / r.t.abs().max(f64::MIN_POSITIVE);
                if o.prim == r.prim {
                    rel.push(e);
                } else if e > 1e-6 {
                    mismatch += 1;
                }
            }
            (false, Some(_)) => {
                hitmiss += 1;
                false_misses += 1;
            }
            (true, None) => hitmiss += 1,
            (false, None) => {}
        }
    }
    rel.sort_by(f64::total_cmp);
    let p99 = if rel.is_empty() { 0.0 } else { rel[((rel.len() - 1) as f64 * 0.99).round() as usize] };
    HitErrors {
        hitmiss_frac: hitmiss as f64 / n,
        prim_mismatch_frac: mismatch as f64 / n,
        depth_rel_p99: p99,
        depth_rel_max: rel.last().copied().unwrap_or(0.0),
        false_misses,
    }
}

/// `n` seeded random rays: origins uniform in the box `[lo, hi]`, directions uniform on the sphere.
pub fn random_rays(lo: Vec3, hi: Vec3, n: usize, seed: u64) -> Vec<(Vec3, Vec3)> {
    // SplitMix64: deterministic and dependency-free.
    let mut s = seed;
    let mut next = move || {
        s = s.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n)
        .map(|_| {
            let o = lo + (hi - lo) * Vec3::new(next(), next(), next());
            loop {
                let d = Vec3::new(next(), next(), next()) * 2.0 - Vec3::ONE;
                if d.length_squared() > 1e-4 && d.length_squared() <= 1.0 {
                    break (o, d.normalize());
                }
            }
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Rays per batch of the escape measures: a multiple of every packet width.
const CHUNK: usize = 4096;

/// Whether each ray of `rays` hits something, traced in batches of
/// [`CHUNK`] by the renderer's batch entry point in `mode` with `test`.
fn trace_hits(scene: &PreparedScene, mode: TraceMode, test: TriangleTestKind, rays: &[(Vec3, Vec3)]) -> Vec<bool> {
    rays.par_chunks(CHUNK)
        .map_init(BatchScratch::default, |s, c| {
            let mut b = RayBatch::default();
            for &(o, d) in c {
                b.push(o, d, f32::INFINITY);
            }
            let mut out = vec![PrimaryHit { prim: u32::MAX, t: 0.0 }; c.len()];
            trace_nearest(scene, mode, test, &b, s, &mut out);
            out.into_iter().map(|h| h.prim != u32::MAX).collect::<Vec<_>>()
        })
        .flatten_iter()
        .collect()
}

/// Runs the measurement.
pub fn run(o: &AccuracyOptions) -> Result<AccuracyReport> {
    if o.width == 0 || o.height == 0 {
        bail!("--width and --height must be at least 1");
    }
    if !(o.scale.is_finite() && o.scale > 0.0 && o.translate.is_finite()) {
        bail!("--scale must be finite and positive and --translate finite (got {} and {})", o.scale, o.translate);
    }
    let mut loaded = rtrt_scenes::load_scene(&o.scene).with_context(|| format!("loading scene '{}'", o.scene))?;
    transform_scene(&mut loaded.desc, o.scale, o.translate);
    let scene = PreparedScene::build(loaded.desc).with_context(|| format!("preparing scene '{}'", o.scene))?;
    let camera = Camera::new(&scene.camera_desc(), o.width, o.height).context("the scene's camera")?;
    let pool = thread_pool(o.threads);
    let rs = ReferenceScene::new(&scene);
    let reference = pool.install(|| refimage::render(&rs, &scene, &camera, o.max_depth));
    let ref_px = reference.to_srgb8();
    let (lo, hi) = (scene.tree.bounds.min, scene.tree.bounds.max);
    let rand = random_rays(lo, hi, o.random_rays, 0x5eed);
    let rand_ref: Vec<Option<f64>> = pool.install(|| {
        rand.par_iter()
            .map(|&(p, d)| rs.intersect(p.as_dvec3(), d.as_dvec3(), 0.0, f64::INFINITY).map(|h| h.t))
            .collect()
    });
    // (escapes, the largest reference t among them)
    let count_escapes = |hits: Vec<bool>| {
        hits.iter()
            .zip(&rand_ref)
            .filter_map(|(&h, r)| r.filter(|_| !h))
            .fold((0u64, 0.0f64), |(n, m), t| (n + 1, m.max(t)))
    };
    let rays = o.width as u64 * o.height as u64;
    let mut jobs = Vec::new();
    for &test in &o.tests {
        for &mode in &o.modes {
            jobs.push((test, mode, mode.resolve()));
        }
    }
    let settings = |mode, triangle_test| RenderSettings {
        width: o.width,
        height: o.height,
        mode,
        triangle_test,
        max_depth: o.max_depth,
        ..Default::default()
    };
    // The renderer's own entry point: what the bench measures, in every mode.
    let primary_pass =
        |test: TriangleTestKind, mode: TraceMode| trace_primary_image(&pool, &scene, &camera, &settings(mode, test));
    // Interleaved, round after round, so a slow spell of a shared machine hits every variant alike.
    let mut samples = vec![Vec::new(); jobs.len()];
    let mut hits = vec![Vec::new(); jobs.len()];
    for (i, &(test, mode, _)) in jobs.iter().enumerate() {
        hits[i] = primary_pass(test, mode);
    }
    let mut timed = vec![0.0; jobs.len()];
    while !jobs.is_empty()
        && samples.iter().zip(&timed).any(|(s, &t)| s.len() < 5 || t < o.min_time_s)
        && samples[0].len() < 100
    {
        for (i, &(test, mode, _)) in jobs.iter().enumerate() {
            let t0 = Instant::now();
            hits[i] = primary_pass(test, mode);
            let dt = t0.elapsed().as_secs_f64();
            samples[i].push(dt);
            timed[i] += dt;
        }
    }
    let mut variants = Vec::new();
    for (i, &(test, mode, resolved)) in jobs.iter().enumerate() {
        let pixels = render_image_in(&pool, &scene, &camera, &settings(mode, test), false).pixels;
        let (escapes, escape_ref_t_max) = count_escapes(pool.install(|| trace_hits(&scene, mode, test, &rand)));
        let e = compare_hits(&hits[i], &reference.primary);
        let rmse = refimage::rmse(&pixels, &ref_px);
        let psnr = refimage::psnr_db(rmse);
        let (darker, brighter) = darker_brighter(&pixels, &ref_px);
        variants.push(Variant {
            triangle_test: test.name().into(),
            mode: mode.name().into(),
            resolved_mode: resolved.name().into(),
            mrays_per_s: rays as f64 / median(&mut samples[i]) / 1e6,
            hitmiss_frac: e.hitmiss_frac,
            prim_mismatch_frac: e.prim_mismatch_frac,
            depth_rel_p99: e.depth_rel_p99,
            depth_rel_max: e.depth_rel_max,
            escapes,
            escape_rays: rand.len() as u64,
            escape_ref_t_max,
            primary_false_misses: e.false_misses,
            rmse,
            psnr_db: psnr.is_finite().then_some(psnr),
            darker_px_frac: darker,
            brighter_px_frac: brighter,
        });
    }
    let closed_mesh = if o.closed_mesh_rays > 0 {
        pool.install(|| closed_mesh_escapes(&o.tests, &o.modes, o.closed_mesh_rays))?
    } else {
        Vec::new()
    };
    Ok(AccuracyReport {
        scene: o.scene.clone(),
        rays,
        width: o.width,
        height: o.height,
        triangles: scene.stats().triangles,
        translate: o.translate,
        scale: o.scale,
        variants,
        closed_mesh,
    })
}

/// The rays of chunk `chunk` of the escape test in `mesh`: origins uniform in
/// the cube of edge `mesh.extent` around `mesh.centre`, directions uniform on
/// the sphere, seeded by the chunk number (the same rays for every thread
/// count, test and mode).
fn closed_mesh_chunk(mesh: &rtrt_scenes::closed::ClosedMesh, chunk: u64, n: usize) -> RayBatch {
    let half = Vec3::splat(0.5 * mesh.extent);
    let (lo, hi) = (mesh.centre - half, mesh.centre + half);
    let mut b = RayBatch::default();
    for (o, d) in random_rays(lo, hi, n, 0xc105_ed00 ^ chunk.wrapping_mul(0x9E37_79B9_7F4A_7C15)) {
        b.push(o, d, f32::INFINITY);
    }
    b
}

/// The escape test: `rays` rays from inside each closed mesh per test and
/// mode, on the current pool; a closed mesh must stop every one of them.
pub fn closed_mesh_escapes(
    tests: &[TriangleTestKind],
    modes: &[TraceMode],
    rays: u64,
) -> Result<Vec<ClosedMeshResult>> {
    let mut out = Vec::new();
    for mesh in rtrt_scenes::closed::escape_meshes() {
        let desc = SceneDesc {
            name: mesh.name.clone(),
            positions: mesh.positions.clone(),
            triangles: mesh.tris.iter().map(|&t| TriangleDesc::new(t, 0)).collect(),
            materials: vec![Material::default()],
            lights: vec![PointLight { position: mesh.centre, intensity: Vec3::ONE }],
            ..Default::default()
        };
        let scene = PreparedScene::build(desc).with_context(|| format!("preparing closed mesh {}", mesh.name))?;
        let chunks = rays.div_ceil(CHUNK as u64);
        for &test in tests {
            for &mode in modes {
                let t0 = Instant::now();
                let escapes: u64 = (0..chunks)
                    .into_par_iter()
                    .map_init(
                        || (BatchScratch::default(), vec![PrimaryHit { prim: 0, t: 0.0 }; CHUNK]),
                        |(s, hits), c| {
                            let n = (rays - c * CHUNK as u64).min(CHUNK as u64) as usize;
                            let b = closed_mesh_chunk(&mesh, c, n);
                            trace_nearest(&scene, mode, test, &b, s, &mut hits[..n]);
                            hits[..n].iter().filter(|h| h.prim == u32::MAX).count() as u64
                        },
                    )
                    .sum();
                let secs = t0.elapsed().as_secs_f64();
                out.push(ClosedMeshResult {
                    mesh: mesh.name.clone(),
                    triangles: scene.stats().triangles,
                    triangle_test: test.name().into(),
                    mode: mode.name().into(),
                    resolved_mode: mode.resolve().name().into(),
                    rays,
                    escapes,
                    mrays_per_s: rays as f64 / secs / 1e6,
                });
            }
        }
    }
    Ok(out)
}

/// The report as an aligned table.
pub fn table(r: &AccuracyReport) -> String {
    let mut s = format!(
        "scene {} ({} triangles, {}x{}, scale {}, translate {})\n{:<10} {:<7} {:>8} {:>10} {:>10} {:>10} {:>10} {:>9} {:>8} {:>7} {:>9} {:>9}\n",
        r.scene,
        r.triangles,
        r.width,
        r.height,
        r.scale,
        r.translate,
        "test",
        "mode",
        "Mrays/s",
        "hit/miss",
        "prim diff",
        "depth p99",
        "depth max",
        "escapes",
        "RMSE",
        "PSNR",
        "darker",
        "brighter"
    );
    for v in &r.variants {
        s += &format!(
            "{:<10} {:<7} {:>8.2} {:>10.2e} {:>10.2e} {:>10.2e} {:>10.2e} {:>9} {:>8.4} {:>7} {:>9.2e} {:>9.2e}\n",
            v.triangle_test,
            v.mode,
            v.mrays_per_s,
            v.hitmiss_frac,
            v.prim_mismatch_frac,
            v.depth_rel_p99,
            v.depth_rel_max,
            format!("{}/{}", v.escapes, v.escape_rays),
            v.rmse,
            v.psnr_db.map_or("inf".to_string(), |p| format!("{p:.1}")),
            v.darker_px_frac,
            v.brighter_px_frac
        );
    }
    if !r.closed_mesh.is_empty() {
        s += &format!(
            "closed meshes, rays from inside:\n{:<12} {:>9} {:<10} {:<9} {:>12} {:>9} {:>8}\n",
            "mesh", "triangles", "test", "mode", "rays", "escapes", "Mrays/s"
        );
        for c in &r.closed_mesh {
            s += &format!(
                "{:<12} {:>9} {:<10} {:<9} {:>12} {:>9} {:>8.2}\n",
                c.mesh, c.triangles, c.triangle_test, c.mode, c.rays, c.escapes, c.mrays_per_s
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_mesh_escape_test_runs_in_every_mode() {
        let modes = TraceMode::available_modes();
        let r = thread_pool(1).install(|| closed_mesh_escapes(&TriangleTestKind::ALL, &modes, 5000)).unwrap();
        assert_eq!(r.len(), 5 * 2 * modes.len());
        for c in &r {
            if c.triangle_test == "watertight" {
                assert_eq!(c.escapes, 0, "{} {}", c.mesh, c.mode);
            }
        }
        // The same rays in every mode: the same escapes per mesh and test.
        for c in &r {
            let first = r.iter().find(|d| d.mesh == c.mesh && d.triangle_test == c.triangle_test).unwrap();
            assert_eq!(c.escapes, first.escapes, "{} {} {}", c.mesh, c.triangle_test, c.mode);
        }
    }
}
