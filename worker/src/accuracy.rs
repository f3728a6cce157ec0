//! `rtrt-worker accuracy`: what each speed trick costs in correctness.
//!
//! For each triangle test (the paper's projected barycentric test and the
//! watertight test) and each trace mode: primary-ray throughput, and the
//! error against the double-precision reference tracer on the very same f32
//! rays: hit/miss disagreements, different triangles (ties aside), depth
//! error, false misses of random rays from inside the scene's bounds, and the
//! shaded image's RMSE and PSNR against the reference image.
//!
//! The scene can be translated and scaled first (`--translate`, `--scale`),
//! to measure how far from the origin and at what size f32 stays accurate.

use anyhow::{bail, Context, Result};
use glam::Vec3;
use rayon::prelude::*;
use rtrt_core::kdtree::traverse::TravRay;
use rtrt_core::kdtree::Mailbox;
use rtrt_core::lanes::V3;
use rtrt_core::reference::{image as refimage, ReferenceScene};
use rtrt_core::shade::{shade, HitLanes, RayTracer, MAX_LANES};
use rtrt_core::tri::{Barycentric, TriangleTest};
use rtrt_core::watertight::{self, Watertight};
use rtrt_core::{
    render_image_in, srgb, thread_pool, trace_primary_image, Camera, PreparedScene, PrimaryHit, RenderSettings,
    SceneDesc, TileRect, TraceMode,
};
use serde::Serialize;
use std::time::Instant;

/// Which ray/triangle test traversal runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum TriangleTestKind {
    /// The paper's projected barycentric test (`TriAccel`).
    #[default]
    Bary,
    /// Woop, Benthin and Wald's watertight test.
    Watertight,
}

impl TriangleTestKind {
    /// Both tests.
    pub const ALL: [TriangleTestKind; 2] = [TriangleTestKind::Bary, TriangleTestKind::Watertight];

    /// The name the CLI and the JSON use.
    pub fn name(self) -> &'static str {
        match self {
            TriangleTestKind::Bary => "bary",
            TriangleTestKind::Watertight => "watertight",
        }
    }
}

impl std::str::FromStr for TriangleTestKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "bary" => Ok(TriangleTestKind::Bary),
            "watertight" => Ok(TriangleTestKind::Watertight),
            o => Err(format!("unknown triangle test '{o}' (expected one of: bary, watertight)")),
        }
    }
}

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

/// A [`RayTracer`] over the kd-tree with triangle test `T`: the single-ray
/// path of the renderer with the test made selectable.
pub struct TestTracer<'a, T: TriangleTest<f32>> {
    scene: &'a PreparedScene,
    tris: &'a [T::Tri],
    mailbox: Mailbox,
}

impl<'a, T: TriangleTest<f32>> TestTracer<'a, T> {
    /// A tracer over `scene`'s tree with `tris` as `T`'s records.
    pub fn new(scene: &'a PreparedScene, tris: &'a [T::Tri]) -> Self {
        TestTracer { scene, tris, mailbox: Mailbox::default() }
    }

    /// Nearest primary hit of one ray.
    pub fn primary(&mut self, org: Vec3, dir: Vec3) -> PrimaryHit {
        let ray = TravRay::new(V3::splat(org), V3::splat(dir));
        match self.scene.tree.intersect_with::<T>(self.tris, &ray, 0.0, f32::INFINITY, &mut self.mailbox) {
            Some(h) => PrimaryHit { prim: h.prim, t: h.t },
            None => PrimaryHit { prim: u32::MAX, t: f32::INFINITY },
        }
    }
}

impl<T: TriangleTest<f32>> RayTracer<f32> for TestTracer<'_, T> {
    fn intersect(&mut self, org: &V3<f32>, dir: &V3<f32>, active: bool) -> HitLanes<f32> {
        let mut out = HitLanes { mask: false, t: f32::INFINITY, u: 0.0, v: 0.0, prim: [0; MAX_LANES] };
        if active {
            let ray = TravRay::new(*org, *dir);
            if let Some(h) = self.scene.tree.intersect_with::<T>(self.tris, &ray, 0.0, f32::INFINITY, &mut self.mailbox)
            {
                out = HitLanes { mask: true, t: h.t, u: h.u, v: h.v, prim: [0; MAX_LANES] };
                out.prim[0] = h.prim;
            }
        }
        out
    }

    fn occluded(&mut self, org: &V3<f32>, dir: &V3<f32>, t_max: f32, active: bool) -> bool {
        active
            && self.scene.tree.occluded_with::<T>(self.tris, &TravRay::new(*org, *dir), 0.0, t_max, &mut self.mailbox)
    }
}

/// Primary hits of the whole image with test `T`, row-major, on the current pool.
pub fn primary_hits<T: TriangleTest<f32>>(scene: &PreparedScene, tris: &[T::Tri], camera: &Camera) -> Vec<PrimaryHit>
where
    T::Tri: Sync,
{
    // The renderer's tiling (32 x 32, row by row inside a tile), so the
    // throughput compares with `trace_primary_image` on equal terms.
    let (w, h) = (camera.width, camera.height);
    let tiles = TileRect::grid(w, h, RenderSettings::default().tile_size);
    let done: Vec<(TileRect, Vec<PrimaryHit>)> = tiles
        .par_iter()
        .map_init(
            || TestTracer::<T>::new(scene, tris),
            |tr, &r| {
                let mut out = Vec::with_capacity(r.pixels());
                for y in r.y..r.y + r.h {
                    for x in r.x..r.x + r.w {
                        let dir = camera.directions::<f32>(x as f32, y as f32).lane(0);
                        out.push(tr.primary(camera.eye, dir));
                    }
                }
                (r, out)
            },
        )
        .collect();
    let mut img = vec![PrimaryHit { prim: u32::MAX, t: f32::INFINITY }; w as usize * h as usize];
    for (r, px) in done {
        for row in 0..r.h as usize {
            let dst = (r.y as usize + row) * w as usize + r.x as usize;
            img[dst..dst + r.w as usize].copy_from_slice(&px[row * r.w as usize..(row + 1) * r.w as usize]);
        }
    }
    img
}

/// The shaded image with test `T` (the renderer's shading, single-ray path),
/// sRGB8, row-major, on the current pool.
pub fn shaded_image<T: TriangleTest<f32>>(
    scene: &PreparedScene,
    tris: &[T::Tri],
    camera: &Camera,
    max_depth: u32,
) -> Vec<[u8; 3]>
where
    T::Tri: Sync,
{
    let f = scene.features;
    let refl = f.reflections && max_depth > 0;
    let eye = V3::<f32>::splat(camera.eye);
    let w = camera.width;
    macro_rules! go {
        ($l:literal, $x:literal, $r:literal, $n:literal) => {
            (0..camera.height)
                .into_par_iter()
                .map_init(
                    || TestTracer::<T>::new(scene, tris),
                    |tr, y| {
                        (0..w)
                            .map(|x| {
                                let dir = camera.directions::<f32>(x as f32, y as f32);
                                let c =
                                    shade::<f32, _, $l, $x, $r, $n>(scene, tr, &eye, &dir, true, max_depth, None).color;
                                [srgb::encode(c.x), srgb::encode(c.y), srgb::encode(c.z)]
                            })
                            .collect::<Vec<_>>()
                    },
                )
                .flatten_iter()
                .collect()
        };
    }
    match (f.lights, f.textures, refl, f.vertex_normals) {
        (false, false, false, false) => go!(false, false, false, false),
        (false, false, false, true) => go!(false, false, false, true),
        (false, false, true, false) => go!(false, false, true, false),
        (false, false, true, true) => go!(false, false, true, true),
        (false, true, false, false) => go!(false, true, false, false),
        (false, true, false, true) => go!(false, true, false, true),
        (false, true, true, false) => go!(false, true, true, false),
        (false, true, true, true) => go!(false, true, true, true),
        (true, false, false, false) => go!(true, false, false, false),
        (true, false, false, true) => go!(true, false, false, true),
        (true, false, true, false) => go!(true, false, true, false),
        (true, false, true, true) => go!(true, false, true, true),
        (true, true, false, false) => go!(true, true, false, false),
        (true, true, false, true) => go!(true, true, false, true),
        (true, true, true, false) => go!(true, true, true, false),
        (true, true, true, true) => go!(true, true, true, true),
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
pub fn compare_hits(ours: &[PrimaryHit], reference: &[Option<rtrt_core::reference::RefHit>]) -> HitErrors {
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
    let wt = watertight::triangles(&scene);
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
        for mode in TraceMode::ALL {
            let resolved = mode.resolve();
            if test == TriangleTestKind::Watertight && resolved != TraceMode::Single {
                eprintln!("accuracy: mode {mode} resolves to {resolved}, which has no watertight path yet: skipped");
                continue;
            }
            jobs.push((test, mode, resolved));
        }
    }
    let settings =
        |mode| RenderSettings { width: o.width, height: o.height, mode, max_depth: o.max_depth, ..Default::default() };
    let primary_pass = |test: TriangleTestKind, mode: TraceMode| match test {
        // The renderer's own entry point: what the bench measures, in every mode.
        TriangleTestKind::Bary => trace_primary_image(&pool, &scene, &camera, &settings(mode)),
        TriangleTestKind::Watertight => pool.install(|| primary_hits::<Watertight>(&scene, &wt, &camera)),
    };
    // Interleaved, round after round, so a slow spell of a shared machine hits every variant alike.
    let mut samples = vec![Vec::new(); jobs.len()];
    let mut hits = vec![Vec::new(); jobs.len()];
    for (i, &(test, mode, _)) in jobs.iter().enumerate() {
        hits[i] = primary_pass(test, mode);
    }
    let mut timed = vec![0.0; jobs.len()];
    while samples.iter().zip(&timed).any(|(s, &t)| s.len() < 5 || t < o.min_time_s) && samples[0].len() < 100 {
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
        let (pixels, (escapes, escape_ref_t_max)) = match test {
            TriangleTestKind::Bary => pool.install(|| {
                let pixels = render_image_in(&pool, &scene, &camera, &settings(mode), false).pixels;
                (pixels, count_escapes(trace_random::<Barycentric>(&scene, &scene.tris, &rand)))
            }),
            TriangleTestKind::Watertight => pool.install(|| {
                let pixels = shaded_image::<Watertight>(&scene, &wt, &camera, o.max_depth);
                (pixels, count_escapes(trace_random::<Watertight>(&scene, &wt, &rand)))
            }),
        };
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
    Ok(AccuracyReport {
        scene: o.scene.clone(),
        rays,
        width: o.width,
        height: o.height,
        triangles: scene.tris.len(),
        translate: o.translate,
        scale: o.scale,
        variants,
    })
}

fn trace_random<T: TriangleTest<f32>>(scene: &PreparedScene, tris: &[T::Tri], rays: &[(Vec3, Vec3)]) -> Vec<bool>
where
    T::Tri: Sync,
{
    rays.par_iter()
        .map_init(|| TestTracer::<T>::new(scene, tris), |tr, &(o, d)| tr.primary(o, d).prim != u32::MAX)
        .collect()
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
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generic_bary_path_equals_the_renderer() {
        let scene = PreparedScene::build(rtrt_scenes::load_scene("builtin:cornell").unwrap().desc).unwrap();
        let camera = Camera::new(&scene.camera_desc(), 48, 32).unwrap();
        let s = RenderSettings { width: 48, height: 32, ..Default::default() };
        let pool = thread_pool(1);
        let lib = render_image_in(&pool, &scene, &camera, &s, false).pixels;
        let ours = pool.install(|| shaded_image::<Barycentric>(&scene, &scene.tris, &camera, s.max_depth));
        assert_eq!(lib, ours);
        let lib_hits = trace_primary_image(&pool, &scene, &camera, &s);
        let our_hits = pool.install(|| primary_hits::<Barycentric>(&scene, &scene.tris, &camera));
        assert_eq!(lib_hits, our_hits);
    }
}
