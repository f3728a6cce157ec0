//! The reference image: the shading model of [`rtrt_core::shading::shade`] in f64 on the
//! reference tracer's hits.
//!
//! Same terms in the same order: ambient, then per light a shadow ray and the
//! diffuse (and, where the scene has specular materials, Phong) lobe scaled by
//! intensity over squared distance, then mirror reflection blended by
//! reflectivity, recursing to `max_depth`. Differences that are deliberate:
//! hits come from [`ReferenceScene`]; geometry (hit point, normals, light
//! vectors) is f64; shadow and reflection rays start a relative 1e-9 off the
//! surface instead of at [`rtrt_core::geometry::offset_origin`] (f64 leaves no
//! self-intersection to fight at that distance). Texture lookups reuse the
//! f32 sampler (bilinear on the mip level of the ray cone's footprint), with
//! texture coordinates and footprint rounded from f64.

use super::ReferenceScene;
use glam::DVec3;
use rayon::prelude::*;
use rtrt_core::scene::Camera;
use rtrt_core::scene::PreparedScene;
use rtrt_core::scene::NO_INDEX;
use rtrt_core::shading::srgb;

/// A linear-colour reference render.
#[derive(Clone, Debug, PartialEq)]
pub struct RefImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Linear RGB per pixel, row-major, top row first.
    pub linear: Vec<DVec3>,
    /// Primary hit per pixel (`None` on a miss).
    pub primary: Vec<Option<super::RefHit>>,
}

impl RefImage {
    /// The image encoded to sRGB8 exactly as the f32 renderer encodes its pixels.
    pub fn to_srgb8(&self) -> Vec<[u8; 3]> {
        self.linear
            .iter()
            .map(|c| [srgb::encode(c.x as f32), srgb::encode(c.y as f32), srgb::encode(c.z as f32)])
            .collect()
    }
}

/// Renders `scene` through `camera` with the reference tracer `rs` (built
/// from the same scene), up to `max_depth` reflection bounces, on the
/// current rayon pool. Primary rays are the renderer's own f32 rays widened
/// to f64, so the comparison measures tracing and shading, not ray generation.
pub fn render(rs: &ReferenceScene, scene: &PreparedScene, camera: &Camera, max_depth: u32) -> RefImage {
    let (w, h) = (camera.width, camera.height);
    let eye = camera.eye.as_dvec3();
    let spread = camera.pixel_spread() as f64;
    let px: Vec<(DVec3, Option<super::RefHit>)> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let dir = camera.direction(i % w, i / w).as_dvec3();
            let hit = rs.intersect(eye, dir, 0.0, f64::INFINITY);
            let path = Path { depth: 0, max_depth, spread, length: 0.0 };
            (shade(rs, scene, dir, hit, path), hit)
        })
        .collect();
    let (linear, primary) = px.into_iter().unzip();
    RefImage { width: w, height: h, linear, primary }
}

fn v3(v: glam::Vec3) -> DVec3 {
    v.as_dvec3()
}

/// Where a ray is on its path: bounce `depth` of at most `max_depth`, after
/// `length` of earlier segments, from a pixel of angle `spread`.
#[derive(Clone, Copy)]
struct Path {
    depth: u32,
    max_depth: u32,
    spread: f64,
    length: f64,
}

/// Shades one ray whose nearest hit is `hit`.
fn shade(rs: &ReferenceScene, scene: &PreparedScene, dir: DVec3, hit: Option<super::RefHit>, path: Path) -> DVec3 {
    let Some(h) = hit else { return v3(scene.background) };
    let sh = &scene.shading;
    let f = scene.features;
    let prim = h.prim as usize;
    let [a, b, c] = rs.triangle(h.prim);
    let w0 = 1.0 - h.u - h.v;
    let p = a + (b - a) * h.u + (c - a) * h.v;
    let cross = (b - a).cross(c - a);
    let mut ng = cross.normalize();
    if ng.dot(dir) > 0.0 {
        ng = -ng;
    }
    let mut n = ng;
    if f.vertex_normals {
        let tn = sh.tri_normals.get(prim).copied().unwrap_or([NO_INDEX; 3]);
        if tn[0] != NO_INDEX {
            let vn = |k: u32| if k == NO_INDEX { DVec3::Z } else { v3(sh.normals[k as usize]) };
            let ni = (vn(tn[0]) * w0 + vn(tn[1]) * h.u + vn(tn[2]) * h.v).normalize();
            if ni.is_finite() {
                n = if ni.dot(ng) < 0.0 { -ni } else { ni };
            }
        }
    }
    let mat = &scene.materials[sh.tri_material.get(prim)];
    let mut albedo = v3(mat.diffuse);
    if f.textures {
        if let (Some(t), Some(tc)) = (mat.diffuse_texture, sh.uv(prim)) {
            let uv = |k: usize| tc[k].as_dvec2();
            let st = uv(0) * w0 + uv(1) * h.u + uv(2) * h.v;
            let (d1, d2) = (uv(1) - uv(0), uv(2) - uv(0));
            let uv_area = (d1.x * d2.y - d2.x * d1.y).abs();
            let world_area = cross.length();
            let cone = (path.length + h.t) * path.spread;
            let uv_width = cone / ng.dot(dir).abs() * (uv_area / world_area).sqrt();
            albedo *= v3(scene.textures[t as usize].sample(st.x as f32, st.y as f32, uv_width as f32));
        }
    }
    let mut color = v3(mat.ambient) * v3(scene.ambient);
    let eps = 1e-9 * p.abs().max_element().max(1.0);
    let origin = p + ng * eps;
    if f.lights {
        for light in &scene.lights {
            let lp = v3(light.position);
            let l = lp - p;
            let dist2 = l.dot(l);
            let ldir = l / dist2.sqrt();
            let ndotl = n.dot(ldir);
            if !(ndotl > 0.0) {
                continue;
            }
            let ls = lp - origin;
            let ds = ls.length();
            if rs.occluded(origin, ls / ds, 0.0, ds) {
                continue;
            }
            let mut lobe = albedo * ndotl;
            if f.specular {
                let r = n * (2.0 * ndotl) - ldir;
                let rv = r.dot(-dir).max(0.0);
                lobe += v3(mat.specular) * rv.powf(mat.shininess as f64);
            }
            color += v3(light.intensity) / dist2 * lobe;
        }
    }
    let refl = mat.reflectivity as f64;
    if f.reflections && path.depth < path.max_depth && refl > 0.0 {
        let rdir = dir - n * (2.0 * dir.dot(n));
        let rh = rs.intersect(origin, rdir, 0.0, f64::INFINITY);
        let next = Path { depth: path.depth + 1, length: path.length + h.t, ..path };
        let rc = shade(rs, scene, rdir, rh, next);
        color = color * (1.0 - refl) + rc * refl;
    }
    color
}

/// Root-mean-square difference of two sRGB8 images over all channels, in
/// 8-bit code units (0 for identical images).
///
/// # Panics
/// If the images differ in size: a caller bug.
pub fn rmse(a: &[[u8; 3]], b: &[[u8; 3]]) -> f64 {
    assert_eq!(a.len(), b.len(), "image sizes");
    if a.is_empty() {
        return 0.0;
    }
    let s: f64 = a.iter().zip(b).flat_map(|(p, q)| (0..3).map(move |c| (p[c] as f64 - q[c] as f64).powi(2))).sum();
    (s / (3 * a.len()) as f64).sqrt()
}

/// Peak signal-to-noise ratio in dB for an 8-bit RMSE (+inf for 0).
pub fn psnr_db(rmse: f64) -> f64 {
    if rmse == 0.0 {
        f64::INFINITY
    } else {
        20.0 * (255.0 / rmse).log10()
    }
}
