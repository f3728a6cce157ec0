//! Texture sampling: bilinear with wrap-around addressing.

use crate::scene::Texture;
use glam::Vec3;

impl Texture {
    /// The bilinearly filtered colour at texture coordinates (u, v), wrapping
    /// in both directions; v = 0 is the bottom row (OBJ convention). Non-finite
    /// coordinates give black.
    pub fn sample_bilinear(&self, u: f32, v: f32) -> Vec3 {
        if !(u.is_finite() && v.is_finite()) || self.texels.is_empty() {
            return Vec3::ZERO;
        }
        let (w, h) = (self.width as i64, self.height as i64);
        // Reduce first so huge coordinates keep their fraction.
        let x = u.rem_euclid(1.0) * w as f32 - 0.5;
        let y = (1.0 - v.rem_euclid(1.0)) * h as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let at = |xi: i64, yi: i64| {
            let t = self.texels[(yi.rem_euclid(h) * w + xi.rem_euclid(w)) as usize];
            Vec3::from(t)
        };
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture {
        Texture { name: "c".into(), width: 2, height: 2, texels: vec![[1.0; 3], [0.0; 3], [0.0; 3], [1.0; 3]] }
    }

    #[test]
    fn texel_centres_and_wrap() {
        let t = checker();
        // Texel (0, 0) is the top-left: u = 0.25, v = 0.75.
        assert_eq!(t.sample_bilinear(0.25, 0.75), Vec3::ONE);
        assert_eq!(t.sample_bilinear(0.75, 0.75), Vec3::ZERO);
        assert_eq!(t.sample_bilinear(1.25, -0.25), Vec3::ONE);
        let mid = t.sample_bilinear(0.5, 0.75);
        assert!((mid - Vec3::splat(0.5)).length() < 1e-6);
        assert_eq!(t.sample_bilinear(f32::NAN, 0.0), Vec3::ZERO);
    }
}
