//! The same closed scene translated by 0 to 1e6 and scaled by 1e-4 to 1e4:
//! escapes and error against the f64 reference at each placement; no cracks
//! for the watertight test anywhere, none for the paper's test in the range
//! measured safe.

mod stress_common;

use glam::Vec3;
use rtrt_core::kdtree::Mailbox;
use stress_common::{closed_box, icosphere, scene_desc, Mesh, Rng, Traced};

/// A closed room (5.56 units) holding a closed sphere and a closed block.
fn room() -> Mesh {
    let mut m = closed_box(Vec3::ZERO, Vec3::splat(5.56), 4);
    m.append(&icosphere(3).map(|p| p * 1.2 + Vec3::new(1.8, 1.2, 3.5)));
    m.append(&closed_box(Vec3::new(3.2, 0.0, 0.8), Vec3::new(4.6, 3.0, 2.2), 2));
    m
}

struct Placement {
    scale: f32,
    offset: f32,
}

struct Errors {
    bary_escapes: usize,
    wt_escapes: usize,
    bary_depth_max: f64,
    wt_depth_max: f64,
    bary_hitmiss: usize,
    wt_hitmiss: usize,
}

fn measure(p: &Placement, rays: usize) -> Errors {
    let f = |v: Vec3| v * p.scale + Vec3::splat(p.offset);
    let mesh = room().map(f);
    let t = Traced::new(scene_desc(&mesh, f(Vec3::splat(2.78)), f(Vec3::new(2.78, 2.78, -8.0)), f(Vec3::splat(2.78))));
    let mut r = Rng(21);
    let mut mb = Mailbox::default();
    let mut e = Errors {
        bary_escapes: 0,
        wt_escapes: 0,
        bary_depth_max: 0.0,
        wt_depth_max: 0.0,
        bary_hitmiss: 0,
        wt_hitmiss: 0,
    };
    for _ in 0..rays {
        // Anywhere inside the room: every ray must hit something.
        let o = f(Vec3::new(0.2 + r.f32() * 5.16, 0.2 + r.f32() * 5.16, 0.2 + r.f32() * 5.16));
        let d = r.dir();
        let h = t.trace(o, d, &mut mb);
        let reference = h.reference.expect("the reference sees a closed room from inside");
        for (ours, esc, hm, dm) in [
            (h.bary, &mut e.bary_escapes, &mut e.bary_hitmiss, &mut e.bary_depth_max),
            (h.wt, &mut e.wt_escapes, &mut e.wt_hitmiss, &mut e.wt_depth_max),
        ] {
            match ours {
                None => {
                    *esc += 1;
                    *hm += 1;
                }
                Some((tt, prim)) => {
                    // Relative to the scene size: the origins can lie arbitrarily
                    // close to a wall, where t itself is tiny.
                    let err = (tt as f64 - reference.0).abs() / (5.56 * p.scale as f64);
                    if prim == reference.1 {
                        *dm = dm.max(err);
                    } else if err > 1e-6 {
                        *hm += 1;
                    }
                }
            }
        }
    }
    e
}

#[test]
fn translated_and_scaled_scenes_stay_closed_and_accurate() {
    let rays = 10_000;
    let placements = [
        Placement { scale: 1.0, offset: 0.0 },
        Placement { scale: 1.0, offset: 1e2 },
        Placement { scale: 1.0, offset: 1e3 },
        Placement { scale: 1.0, offset: 1e4 },
        Placement { scale: 1.0, offset: 1e5 },
        Placement { scale: 1.0, offset: 1e6 },
        Placement { scale: 1e-4, offset: 0.0 },
        Placement { scale: 1e4, offset: 0.0 },
    ];
    eprintln!("depth-err: max |t - t_ref| / scene size (5.56 * scale); other-tri: another triangle, not a tie");
    eprintln!("scale   offset  | paper's: escapes other-tri depth-err | watertight: escapes other-tri depth-err   ({rays} rays)");
    for p in &placements {
        let e = measure(p, rays);
        eprintln!(
            "{:<7e} {:<7e} | {:>7} {:>9} {:>9.2e} | {:>7} {:>9} {:>9.2e}",
            p.scale,
            p.offset,
            e.bary_escapes,
            e.bary_hitmiss,
            e.bary_depth_max,
            e.wt_escapes,
            e.wt_hitmiss,
            e.wt_depth_max
        );
        // The watertight test has no cracks at any placement, and its error
        // does not grow with the offset (it works relative to the ray origin).
        assert_eq!(e.wt_escapes, 0, "watertight escapes at scale {} offset {}", p.scale, p.offset);
        assert!(e.wt_depth_max < 1e-5, "watertight depth error {} at offset {}", e.wt_depth_max, p.offset);
        // The range measured safe for the paper's test: offsets up to about 20
        // scene sizes (here 1e2), any scale from 1e-4 to 1e4: no cracks, no
        // other triangle, depth within 1e-4 of the scene size. Its error grows
        // like ulp(offset); the first escapes appear at 1e4 (1800 scene sizes).
        if p.offset <= 1e2 {
            assert_eq!(e.bary_escapes + e.bary_hitmiss, 0, "paper's test at scale {} offset {}", p.scale, p.offset);
            assert!(e.bary_depth_max < 1e-4, "paper's depth error {} at offset {}", e.bary_depth_max, p.offset);
        }
    }
}
