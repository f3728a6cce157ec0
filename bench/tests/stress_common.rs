//! Shared helpers of the stress tests: closed meshes, scenes, and one ray
//! traced by every test (kd-tree and brute force, both triangle tests) and
//! by the f64 reference.
#![allow(dead_code)]

use glam::{DVec3, Vec3};
use rtrt_bench::reference::ReferenceScene;
use rtrt_core::geometry::intersect;
use rtrt_core::geometry::{self, Watertight};
use rtrt_core::kdtree::traverse::{Hit, TravRay};
use rtrt_core::kdtree::Mailbox;
use rtrt_core::lanes::V3;
use rtrt_core::{CameraDesc, Material, PointLight, PreparedScene, SceneDesc, TriangleDesc};

/// A deterministic generator (SplitMix64), so the tests need no seeds from outside.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    /// Uniform on the unit sphere.
    pub fn dir(&mut self) -> Vec3 {
        loop {
            let d = Vec3::new(self.f32(), self.f32(), self.f32()) * 2.0 - Vec3::ONE;
            if d.length_squared() > 1e-4 && d.length_squared() <= 1.0 {
                return d.normalize();
            }
        }
    }
}

/// A mesh with shared (welded) vertices.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles.
    pub tris: Vec<[u32; 3]>,
}

impl Mesh {
    /// Appends `o`, re-indexed.
    pub fn append(&mut self, o: &Mesh) {
        let b = self.positions.len() as u32;
        self.positions.extend_from_slice(&o.positions);
        self.tris.extend(o.tris.iter().map(|t| t.map(|i| i + b)));
    }
    /// Every vertex mapped through `f`.
    pub fn map(mut self, f: impl Fn(Vec3) -> Vec3) -> Mesh {
        for p in &mut self.positions {
            *p = f(*p);
        }
        self
    }
}

/// A welded icosphere of radius 1 (20 x 4^subdiv triangles): the scenes
/// crate's generator, which the accuracy command's escape test uses too.
pub fn icosphere(subdiv: u32) -> Mesh {
    Mesh::from(rtrt_scenes::closed::icosphere(subdiv))
}

/// A closed axis-aligned box `[lo, hi]` whose faces are `n` x `n` grids of
/// quads (welded): the scenes crate's generator.
pub fn closed_box(lo: Vec3, hi: Vec3, n: u32) -> Mesh {
    Mesh::from(rtrt_scenes::closed::closed_box(lo, hi, n))
}

impl From<rtrt_scenes::closed::ClosedMesh> for Mesh {
    fn from(m: rtrt_scenes::closed::ClosedMesh) -> Mesh {
        Mesh { positions: m.positions, tris: m.tris }
    }
}

/// A scene of `mesh` with one light and a camera (both may be overridden).
pub fn scene_desc(mesh: &Mesh, light: Vec3, eye: Vec3, look_at: Vec3) -> SceneDesc {
    SceneDesc {
        name: "stress".into(),
        positions: mesh.positions.clone(),
        triangles: mesh.tris.iter().map(|&t| TriangleDesc::new(t, 0)).collect(),
        materials: vec![Material::default()],
        lights: vec![PointLight { position: light, intensity: Vec3::splat(1.0) }],
        camera: Some(CameraDesc { eye, look_at, up: Vec3::Y, fov_y_deg: 50.0 }),
        ambient: Vec3::splat(1.0),
        ..Default::default()
    }
}

/// A prepared scene (whose watertight records it traces) and its reference.
pub struct Traced {
    /// The prepared scene.
    pub scene: PreparedScene,
    /// The f64 reference.
    pub reference: ReferenceScene,
}

/// What one ray hit, by every path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Results {
    /// kd-tree, paper's test.
    pub bary: Option<(f32, u32)>,
    /// Brute force, paper's test.
    pub bary_brute: Option<(f32, u32)>,
    /// kd-tree, watertight test.
    pub wt: Option<(f32, u32)>,
    /// Brute force, watertight test.
    pub wt_brute: Option<(f32, u32)>,
    /// f64 reference.
    pub reference: Option<(f64, u32)>,
}

impl Traced {
    /// Prepares `desc` (panics on an invalid test scene).
    pub fn new(desc: SceneDesc) -> Traced {
        let scene = PreparedScene::build(desc).expect("a valid test scene");
        let reference = ReferenceScene::new(&scene);
        Traced { scene, reference }
    }

    /// Traces `org + t dir`, `t` in `(0, inf)`, by every path.
    pub fn trace(&self, org: Vec3, dir: Vec3, mb: &mut Mailbox) -> Results {
        let ray = TravRay::new(V3::splat(org), V3::splat(dir));
        let pick = |h: Option<Hit>| {
            h.map(|h| {
                assert!(h.t.is_finite() && h.u.is_finite() && h.v.is_finite(), "non-finite hit {h:?}");
                (h.t, h.prim)
            })
        };
        let s = &self.scene;
        let bary = pick(s.tree.intersect(s.accel(), &ray, 0.0, f32::INFINITY, mb));
        let wt = pick(s.tree.intersect_with::<Watertight>(s.watertight_tris(), &ray, 0.0, f32::INFINITY, mb));
        let wt_brute =
            geometry::brute_force_intersect(s.watertight_tris(), org, dir, 0.0, f32::INFINITY).map(|h| (h.0, h.1));
        let reference =
            self.reference.intersect(org.as_dvec3(), dir.as_dvec3(), 0.0, f64::INFINITY).map(|h| (h.t, h.prim));
        Results { bary, bary_brute: bary_brute(s.accel(), org, dir), wt, wt_brute, reference }
    }

    /// Whether the kd-tree found what brute force found, per test (paper's,
    /// watertight): the same `t` bit for bit, and the same triangle unless
    /// the tree's triangle has exactly that `t` too (a tie across leaves).
    pub fn tree_matches_brute(&self, org: Vec3, dir: Vec3, r: &Results) -> (bool, bool) {
        let t_of_bary = |p: u32| {
            let h =
                intersect::<f32>(&self.scene.accel()[p as usize], &V3::splat(org), &V3::splat(dir), 0.0, f32::INFINITY);
            h.mask.then_some(h.t)
        };
        let t_of_wt = |p: u32| {
            geometry::brute_force_intersect(
                &self.scene.watertight_tris()[p as usize..p as usize + 1],
                org,
                dir,
                0.0,
                f32::INFINITY,
            )
            .map(|h| h.0)
        };
        let same = |tree: Option<(f32, u32)>, brute: Option<(f32, u32)>, t_of: &dyn Fn(u32) -> Option<f32>| match (
            tree, brute,
        ) {
            (None, None) => true,
            (Some(a), Some(b)) => a.0.to_bits() == b.0.to_bits() && (a.1 == b.1 || t_of(a.1) == Some(a.0)),
            _ => false,
        };
        (same(r.bary, r.bary_brute, &t_of_bary), same(r.wt, r.wt_brute, &t_of_wt))
    }

    /// Asserts [`Traced::tree_matches_brute`] for the watertight test, and for
    /// the paper's test too when `bary_too`. The paper's test can not promise
    /// it far from the origin: its plane equations are relative to the world
    /// origin, so a hit's `t` can be off by more than the traversal's slack
    /// and fall outside the leaf that holds its triangle.
    pub fn assert_tree_matches_brute(&self, org: Vec3, dir: Vec3, r: &Results, bary_too: bool, ctx: &str) -> bool {
        let (b, w) = self.tree_matches_brute(org, dir, r);
        assert!(w, "{ctx}: watertight: kd-tree {:?} vs brute force {:?}, ray {org} {dir}", r.wt, r.wt_brute);
        assert!(
            b || !bary_too,
            "{ctx}: paper's test: kd-tree {:?} vs brute force {:?}, ray {org} {dir}",
            r.bary,
            r.bary_brute
        );
        b
    }

    /// Occlusion in `(0, t_max)` by the kd-tree: (paper's test, watertight).
    pub fn occluded(&self, org: Vec3, dir: Vec3, t_max: f32, mb: &mut Mailbox) -> (bool, bool) {
        let ray = TravRay::new(V3::splat(org), V3::splat(dir));
        let s = &self.scene;
        (
            s.tree.occluded(s.accel(), &ray, 0.0, t_max, mb),
            s.tree.occluded_with::<Watertight>(s.watertight_tris(), &ray, 0.0, t_max, mb),
        )
    }
}

/// Nearest hit by testing every record with the paper's test (lower index on equal t).
pub fn bary_brute(tris: &[rtrt_core::geometry::TriAccel], o: Vec3, d: Vec3) -> Option<(f32, u32)> {
    let mut best: Option<(f32, u32)> = None;
    for (i, t) in tris.iter().enumerate() {
        let h = intersect::<f32>(t, &V3::splat(o), &V3::splat(d), 0.0, f32::INFINITY);
        if h.mask && best.is_none_or(|(bt, _)| h.t < bt) {
            best = Some((h.t, i as u32));
        }
    }
    best
}

/// `p` widened to f64.
pub fn d(p: Vec3) -> DVec3 {
    p.as_dvec3()
}
