//! Tile rendering: the unit of work the cluster sends over the network.
//!
//! [`render_tile`] maps (scene, camera, settings, tile rectangle) to sRGB8
//! pixels. A pixel depends only on those inputs, never on the thread, the
//! tile order or the trace mode, so tiles from different workers fit together
//! bit for bit. [`render_image`] renders all tiles on a thread pool.

use crate::camera::Camera;
use crate::kdtree::traverse::TravRay;
use crate::kdtree::{Frustum, Mailbox, OctantGroups, PacketHit, PacketMailbox};
use crate::lanes::{Mask, Real, V3};
use crate::prepared::PreparedScene;
use crate::shade::{shade, HitLanes, RayTracer, ShadeParams, Shaded, MAX_LANES};
use crate::simd::Isa;
use crate::srgb;
use crate::tri::{Barycentric, TriangleTest, TriangleTestKind};
use crate::watertight::Watertight;
use rayon::prelude::*;
use std::marker::PhantomData;

/// One sRGB8 pixel.
pub type Rgb8 = [u8; 3];

/// How rays are traced. Every mode gives the same pixels, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum TraceMode {
    /// One ray at a time (the reference path; also the fallback for incoherent rays).
    Single,
    /// 2x2 packets of 4 lanes (SSE4.1).
    Packet4,
    /// 4x2 packets of 8 lanes (AVX2).
    Packet8,
    /// 4x4 packets of 16 lanes (AVX-512).
    Packet16,
    /// 8x8 packets: four 4x4 sub-packets (AVX-512) or eight 4x2 (AVX2)
    /// traced together, with a whole-packet triangle test for primary rays;
    /// secondary rays as packets of the sub-packets' width.
    Large,
    /// The fastest mode this machine supports.
    #[default]
    Auto,
}

impl TraceMode {
    /// Every concrete mode, for benches and tests.
    pub const ALL: [TraceMode; 5] =
        [TraceMode::Single, TraceMode::Packet4, TraceMode::Packet8, TraceMode::Packet16, TraceMode::Large];

    /// The instruction set a mode needs.
    pub fn isa(self) -> Isa {
        match self {
            TraceMode::Single | TraceMode::Auto => Isa::Scalar,
            TraceMode::Packet4 => Isa::Sse41,
            TraceMode::Packet8 => Isa::Avx2,
            TraceMode::Packet16 => Isa::Avx512,
            TraceMode::Large => Isa::Avx2,
        }
    }

    /// The packet width, as its instruction set, at which a mode that
    /// [`TraceMode::resolve`] returned runs its kernels on this CPU: the
    /// mode's own, except that large packets are made of the widest
    /// packets the CPU has (4x4 with AVX-512, else 4x2), and their batches
    /// (which have no frustum) run at that width too. Never an instruction
    /// set this CPU lacks, so the dispatch on it is sound.
    pub fn lanes_isa(self) -> Isa {
        match self {
            TraceMode::Large => Isa::detect(),
            m => m.isa(),
        }
    }

    /// Whether this CPU can run the mode (`Auto` always can).
    pub fn available(self) -> bool {
        self.isa().available()
    }

    /// The concrete mode this stands for here: `Auto` becomes the fastest
    /// available one, and a mode the CPU lacks falls back to the next
    /// narrower one (the pixels do not change).
    pub fn resolve(self) -> TraceMode {
        let best = match Isa::detect() {
            Isa::Avx512 => TraceMode::Packet16,
            Isa::Avx2 => TraceMode::Packet8,
            Isa::Sse41 => TraceMode::Packet4,
            Isa::Scalar => TraceMode::Single,
        };
        match self {
            TraceMode::Auto => best,
            m if m.available() => m,
            _ => best,
        }
    }

    /// The modes this CPU can run.
    pub fn available_modes() -> Vec<TraceMode> {
        TraceMode::ALL.into_iter().filter(|m| m.available()).collect()
    }

    /// The mode's name as the CLI and the wire spell it.
    pub fn name(self) -> &'static str {
        match self {
            TraceMode::Single => "single",
            TraceMode::Packet4 => "packet4",
            TraceMode::Packet8 => "packet8",
            TraceMode::Packet16 => "packet16",
            TraceMode::Large => "large",
            TraceMode::Auto => "auto",
        }
    }
}

impl std::fmt::Display for TraceMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TraceMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "single" => Ok(TraceMode::Single),
            "packet4" | "2x2" | "sse" => Ok(TraceMode::Packet4),
            "packet8" | "4x2" | "avx2" => Ok(TraceMode::Packet8),
            "packet16" | "4x4" | "avx512" => Ok(TraceMode::Packet16),
            "large" | "8x8" => Ok(TraceMode::Large),
            "auto" | "" => Ok(TraceMode::Auto),
            other => Err(format!(
                "unknown trace mode '{other}' (expected single, packet4, packet8, packet16, large or auto)"
            )),
        }
    }
}

/// Image-wide render settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Reflection bounces after the primary hit (0: none).
    pub max_depth: u32,
    /// Tile edge length in pixels for [`render_image`].
    pub tile_size: u32,
    /// How rays are traced (does not change the pixels).
    pub mode: TraceMode,
    /// The ray/triangle test (changes the pixels, a little: each test gives
    /// the same pixels in every mode).
    pub triangle_test: TriangleTestKind,
    /// Shading work to do even where the scene does not need it (to measure
    /// what each specialisation saves; the pixels do not change).
    pub force: ForceWork,
}

/// Specialisations to turn off, each forcing the general code path.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ForceWork {
    /// Run the light loop even without lights.
    pub lights: bool,
    /// Interpolate texcoords and fetch texels even without textured materials.
    pub textures: bool,
    /// Look up reflectivity and follow bounces even without mirrors.
    pub reflections: bool,
    /// Interpolate vertex normals even where the scene has none.
    pub vertex_normals: bool,
    /// Trace tiles whose rays all miss the scene instead of filling them with the background.
    pub empty_tiles: bool,
}

impl ForceWork {
    /// Everything forced: the build that always does the work.
    pub const ALL: ForceWork =
        ForceWork { lights: true, textures: true, reflections: true, vertex_normals: true, empty_tiles: true };
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            max_depth: 3,
            tile_size: 32,
            mode: TraceMode::Auto,
            triangle_test: TriangleTestKind::Watertight,
            force: ForceWork::default(),
        }
    }
}

/// A rectangle of pixels: x to the right, y downward.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TileRect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels.
    pub w: u32,
    /// Height in pixels.
    pub h: u32,
}

impl TileRect {
    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.w as usize * self.h as usize
    }

    /// The tiles covering a `width` x `height` image, row by row.
    pub fn grid(width: u32, height: u32, tile: u32) -> Vec<TileRect> {
        let tile = tile.max(1);
        let mut v = Vec::new();
        for y in (0..height).step_by(tile as usize) {
            for x in (0..width).step_by(tile as usize) {
                v.push(TileRect { x, y, w: tile.min(width - x), h: tile.min(height - y) });
            }
        }
        v
    }
}

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounters {
    /// Rays from the camera.
    pub primary: u64,
    /// Occlusion rays toward lights.
    pub shadow: u64,
    /// Mirror-reflection rays.
    pub secondary: u64,
}

impl RayCounters {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.primary + self.shadow + self.secondary
    }
    /// Adds another count.
    pub fn add(&mut self, o: &RayCounters) {
        self.primary += o.primary;
        self.shadow += o.shadow;
        self.secondary += o.secondary;
    }
}

/// Per-thread scratch reused across tiles: nothing is allocated per tile.
#[derive(Clone, Default)]
pub struct TileScratch {
    mailbox: Mailbox,
    packet_mailbox: PacketMailbox,
    /// Rays traced with this scratch so far.
    pub counters: RayCounters,
}

impl TileScratch {
    /// Fresh scratch.
    pub fn new() -> TileScratch {
        TileScratch::default()
    }
}

/// Optional per-pixel outputs beside the colour.
pub struct Aov<'a> {
    /// Distance from the eye to the primary hit (+inf on a miss), row-major.
    pub depth: &'a mut [f32],
    /// Shading normal at the primary hit (0 on a miss), row-major.
    pub normal: &'a mut [[f32; 3]],
}

/// The single-ray path as a one-lane [`RayTracer`], with triangle test `T`.
struct SingleTracer<'a, T: TriangleTest> {
    scene: &'a PreparedScene,
    tris: &'a [T::Tri],
    mailbox: &'a mut Mailbox,
    counters: &'a mut RayCounters,
    depth0: bool,
}

impl<'a, T: TriangleTest> SingleTracer<'a, T> {
    #[inline(always)]
    fn new(scene: &'a PreparedScene, mailbox: &'a mut Mailbox, counters: &'a mut RayCounters) -> Self {
        SingleTracer { scene, tris: T::records(scene), mailbox, counters, depth0: true }
    }
}

impl<T: TriangleTest> RayTracer<f32> for SingleTracer<'_, T> {
    #[inline]
    fn intersect(&mut self, org: &V3<f32>, dir: &V3<f32>, active: bool) -> HitLanes<f32> {
        let mut out = HitLanes { mask: false, t: f32::INFINITY, u: 0.0, v: 0.0, prim: [0; MAX_LANES] };
        if !active {
            return out;
        }
        if self.depth0 {
            self.counters.primary += 1;
            self.depth0 = false;
        } else {
            self.counters.secondary += 1;
        }
        let ray = TravRay::new(*org, *dir);
        if let Some(h) = self.scene.tree.intersect_with::<T>(self.tris, &ray, 0.0, f32::INFINITY, self.mailbox) {
            out = HitLanes { mask: true, t: h.t, u: h.u, v: h.v, prim: [0; MAX_LANES] };
            out.prim[0] = h.prim;
        }
        out
    }

    #[inline]
    fn occluded(&mut self, org: &V3<f32>, dir: &V3<f32>, t_max: f32, active: bool) -> bool {
        if !active {
            return false;
        }
        self.counters.shadow += 1;
        let ray = TravRay::new(*org, *dir);
        self.scene.tree.occluded_with::<T>(self.tris, &ray, 0.0, t_max, self.mailbox)
    }
}

/// Lanes below this count are traced as single rays rather than as a packet.
const MIN_PACKET_LANES: u32 = 2;

/// A packet path as a [`RayTracer`] with triangle test `T`: lanes are
/// grouped by direction signs, groups traced as packets, tiny groups as
/// single rays (by the same test). Public for tools that trace rays of their
/// own; call it only inside a `#[target_feature]` function of `F`'s
/// instruction set, as the renderer does.
pub struct PacketTracer<'a, T: TriangleTest> {
    scene: &'a PreparedScene,
    tris: &'a [T::Tri],
    mailbox: &'a mut Mailbox,
    packet_mailbox: &'a mut PacketMailbox,
    counters: &'a mut RayCounters,
    depth0: bool,
    test: PhantomData<T>,
}

impl<'a, T: TriangleTest> PacketTracer<'a, T> {
    /// A tracer whose rays all count as secondary (for batches).
    #[inline(always)]
    pub fn new(
        scene: &'a PreparedScene,
        mailbox: &'a mut Mailbox,
        packet_mailbox: &'a mut PacketMailbox,
        counters: &'a mut RayCounters,
    ) -> Self {
        PacketTracer {
            scene,
            tris: T::records(scene),
            mailbox,
            packet_mailbox,
            counters,
            depth0: false,
            test: PhantomData,
        }
    }

    /// A tracer whose first traced vector counts as primary rays.
    #[inline(always)]
    fn primary(
        scene: &'a PreparedScene,
        mailbox: &'a mut Mailbox,
        packet_mailbox: &'a mut PacketMailbox,
        counters: &'a mut RayCounters,
    ) -> Self {
        PacketTracer { depth0: true, ..Self::new(scene, mailbox, packet_mailbox, counters) }
    }
}

impl<F: Real, T: TriangleTest> RayTracer<F> for PacketTracer<'_, T> {
    #[inline(always)]
    fn intersect(&mut self, org: &V3<F>, dir: &V3<F>, active: F::M) -> HitLanes<F> {
        let zero = F::splat(0.0);
        let mut out =
            HitLanes { mask: F::M::from_bits(0), t: F::splat(f32::INFINITY), u: zero, v: zero, prim: [0; MAX_LANES] };
        let n = active.bits().count_ones() as u64;
        if self.depth0 {
            self.counters.primary += n;
            self.depth0 = false;
        } else {
            self.counters.secondary += n;
        }
        if n == 0 {
            return out;
        }
        let inv = V3::new(F::splat(1.0) / dir.x, F::splat(1.0) / dir.y, F::splat(1.0) / dir.z);
        let (scene, tris, mb, pmb) = (self.scene, self.tris, &mut *self.mailbox, &mut *self.packet_mailbox);
        let mut prim_bits = F::splat_bits(0);
        let mut groups = OctantGroups::new(dir, active);
        while let Some(group) = groups.next_group() {
            if group.bits().count_ones() < MIN_PACKET_LANES {
                for i in 0..F::LANES {
                    if group.bits() >> i & 1 == 0 {
                        continue;
                    }
                    let ray = TravRay::new(V3::splat(org.lane(i)), V3::splat(dir.lane(i)));
                    if let Some(h) = scene.tree.intersect_with::<T>(tris, &ray, 0.0, f32::INFINITY, mb) {
                        let m = F::M::from_bits(1 << i);
                        out.mask = out.mask.or(m);
                        out.t = F::select(m, F::splat(h.t), out.t);
                        out.u = F::select(m, F::splat(h.u), out.u);
                        out.v = F::select(m, F::splat(h.v), out.v);
                        prim_bits = F::select(m, F::splat_bits(h.prim), prim_bits);
                    }
                }
            } else {
                let h = scene.tree.intersect_packet_with::<F, T>(tris, org, dir, &inv, group, pmb);
                let m = h.mask;
                out.mask = out.mask.or(m);
                out.t = F::select(m, h.t, out.t);
                out.u = F::select(m, h.u, out.u);
                out.v = F::select(m, h.v, out.v);
                prim_bits = F::select(m, h.prim, prim_bits);
            }
        }
        let mb = out.mask.bits();
        for (i, p) in out.prim.iter_mut().enumerate().take(F::LANES) {
            *p = if mb >> i & 1 != 0 { prim_bits.lane_bits(i) } else { 0 };
        }
        out
    }

    #[inline(always)]
    fn occluded(&mut self, org: &V3<F>, dir: &V3<F>, t_max: F, active: F::M) -> F::M {
        self.counters.shadow += active.bits().count_ones() as u64;
        let inv = V3::new(F::splat(1.0) / dir.x, F::splat(1.0) / dir.y, F::splat(1.0) / dir.z);
        let (scene, tris, mb, pmb) = (self.scene, self.tris, &mut *self.mailbox, &mut *self.packet_mailbox);
        let mut blocked = F::M::from_bits(0);
        let mut groups = OctantGroups::new(dir, active);
        while let Some(group) = groups.next_group() {
            if group.bits().count_ones() < MIN_PACKET_LANES {
                for i in 0..F::LANES {
                    if group.bits() >> i & 1 == 0 {
                        continue;
                    }
                    let ray = TravRay::new(V3::splat(org.lane(i)), V3::splat(dir.lane(i)));
                    if scene.tree.occluded_with::<T>(tris, &ray, 0.0, t_max.lane(i), mb) {
                        blocked = blocked.or(F::M::from_bits(1 << i));
                    }
                }
            } else {
                blocked = blocked.or(scene.tree.occluded_packet_with::<F, T>(tris, org, dir, &inv, t_max, group, pmb));
            }
        }
        blocked
    }
}

/// Sub-packets of an 8x8 large packet of `lanes`-wide packets: four 4x4
/// (AVX-512) or eight 4x2 (AVX2).
const fn large_subs(lanes: usize) -> usize {
    let (w, h) = packet_shape(lanes);
    (8 / w as usize) * (8 / h as usize)
}

/// An 8x8 block's `S` sub-packets (row by row): directions and active
/// lanes, and whether the whole block may be traced as one large packet (all
/// active rays share direction signs).
struct LargeBlock<F: Real, const S: usize> {
    dirs: [V3<F>; S],
    active: [F::M; S],
    offsets: [(u32, u32); S],
    uniform: bool,
    frustum: Frustum,
}

#[inline(always)]
fn large_block<F: Real, const S: usize>(camera: &Camera, rect: TileRect, bx: u32, by: u32) -> LargeBlock<F, S> {
    debug_assert_eq!(S, large_subs(F::LANES));
    let (pw, ph) = packet_shape(F::LANES);
    let per_row = 8 / pw;
    let zero = F::splat(0.0);
    let mut dirs = [V3::new(zero, zero, zero); S];
    let mut active = [F::M::from_bits(0); S];
    let mut offsets = [(0, 0); S];
    let (mut neg, mut pos) = ([0u32; 3], [0u32; 3]);
    for s in 0..S {
        offsets[s] = ((s as u32 % per_row) * pw, (s as u32 / per_row) * ph);
        let (bits, dir) = packet_rays::<F>(camera, rect, bx + offsets[s].0, by + offsets[s].1);
        active[s] = F::M::from_bits(bits);
        dirs[s] = dir;
        for (k, d) in dirs[s].as_array().iter().enumerate() {
            let sb = d.sign_bit().bits();
            neg[k] |= sb & bits;
            pos[k] |= !sb & bits;
        }
    }
    let uniform = (0..3).all(|k| neg[k] == 0 || pos[k] == 0);
    let (x0, y0) = (rect.x + bx, rect.y + by);
    let (x1, y1) = (rect.x + (bx + 7).min(rect.w - 1), rect.y + (by + 7).min(rect.h - 1));
    let frustum = Frustum {
        origin: camera.eye,
        corners: [
            camera.direction(x0, y0),
            camera.direction(x1, y0),
            camera.direction(x1, y1),
            camera.direction(x0, y1),
        ],
    };
    LargeBlock { dirs, active, offsets, uniform, frustum }
}

#[inline(always)]
fn to_hit_lanes<F: Real>(h: &PacketHit<F>) -> HitLanes<F> {
    let mut prim = [0u32; MAX_LANES];
    let m = h.mask.bits();
    for (i, p) in prim.iter_mut().enumerate().take(F::LANES) {
        if m >> i & 1 != 0 {
            *p = h.prim.lane_bits(i);
        }
    }
    HitLanes { mask: h.mask, t: h.t, u: h.u, v: h.v, prim }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tile_large<F: Real, const S: usize, T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool>(
    scene: &PreparedScene,
    camera: &Camera,
    params: ShadeParams,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    mut aov: Option<Aov>,
) {
    let (pw, _) = packet_shape(F::LANES);
    let eye = V3::<F>::splat(camera.eye);
    for by in (0..rect.h).step_by(8) {
        for bx in (0..rect.w).step_by(8) {
            let blk = large_block::<F, S>(camera, rect, bx, by);
            let hits = if blk.uniform {
                let h = scene.tree.intersect_large::<F, S, T>(
                    &scene.tris,
                    T::records(scene),
                    &eye,
                    &blk.dirs,
                    blk.active,
                    &blk.frustum,
                    &mut scratch.packet_mailbox,
                );
                Some(h)
            } else {
                None
            };
            for s in 0..S {
                let active = blk.active[s];
                if !active.any() {
                    continue;
                }
                let first = hits.as_ref().map(|h| to_hit_lanes(&h[s]));
                if first.is_some() {
                    scratch.counters.primary += active.bits().count_ones() as u64;
                }
                let mut tracer = PacketTracer::<T>::new(
                    scene,
                    &mut scratch.mailbox,
                    &mut scratch.packet_mailbox,
                    &mut scratch.counters,
                );
                tracer.depth0 = first.is_none();
                let sh = shade::<F, _, L, X, R, N>(scene, &mut tracer, &eye, &blk.dirs[s], active, params, first);
                let at = (bx + blk.offsets[s].0, by + blk.offsets[s].1);
                store(&sh, active.bits(), at, pw, rect.w, out, &mut aov);
            }
        }
    }
}

#[inline(always)]
#[allow(clippy::needless_range_loop)] // several arrays indexed by sub-packet
fn primary_large<F: Real, const S: usize, T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    let eye = V3::<F>::splat(camera.eye);
    for by in (0..rect.h).step_by(8) {
        for bx in (0..rect.w).step_by(8) {
            let blk = large_block::<F, S>(camera, rect, bx, by);
            let zero = F::splat(0.0);
            let miss = HitLanes { mask: F::M::from_bits(0), t: zero, u: zero, v: zero, prim: [0; MAX_LANES] };
            let mut hits = [miss; S];
            if blk.uniform {
                let h = scene.tree.intersect_large::<F, S, T>(
                    &scene.tris,
                    T::records(scene),
                    &eye,
                    &blk.dirs,
                    blk.active,
                    &blk.frustum,
                    &mut scratch.packet_mailbox,
                );
                for s in 0..S {
                    scratch.counters.primary += blk.active[s].bits().count_ones() as u64;
                    hits[s] = to_hit_lanes(&h[s]);
                }
            } else {
                let mut t = PacketTracer::<T>::primary(
                    scene,
                    &mut scratch.mailbox,
                    &mut scratch.packet_mailbox,
                    &mut scratch.counters,
                );
                for s in 0..S {
                    t.depth0 = true;
                    hits[s] = t.intersect(&eye, &blk.dirs[s], blk.active[s]);
                }
            }
            for s in 0..S {
                let at = (bx + blk.offsets[s].0, by + blk.offsets[s].1);
                store_primary(&hits[s], blk.active[s].bits(), at, rect.w, out);
            }
        }
    }
}

/// Packet shape (width x height in pixels) for a lane count.
const fn packet_shape(lanes: usize) -> (u32, u32) {
    match lanes {
        4 => (2, 2),
        8 => (4, 2),
        16 => (4, 4),
        _ => (1, 1),
    }
}

/// The packet whose top-left pixel is (`x`, `y`) of `rect` (tile-relative):
/// the lanes that fall inside the tile, as bits, and every lane's primary
/// direction; lane `i` is pixel (`x + i % pw`, `y + i / pw`) for the
/// [`packet_shape`] `pw`. Every packet path builds its rays here, so every
/// path shoots the same rays.
#[inline(always)]
fn packet_rays<F: Real>(camera: &Camera, rect: TileRect, x: u32, y: u32) -> (u32, V3<F>) {
    let (pw, _) = packet_shape(F::LANES);
    let mut bits = 0u32;
    for i in 0..F::LANES as u32 {
        if x + i % pw < rect.w && y + i / pw < rect.h {
            bits |= 1 << i;
        }
    }
    let lx = F::from_fn(|i| (i as u32 % pw) as f32);
    let ly = F::from_fn(|i| (i as u32 / pw) as f32);
    (bits, camera.directions::<F>(lx + F::splat((rect.x + x) as f32), ly + F::splat((rect.y + y) as f32)))
}

/// Writes the primary hits of the lanes `bits` of a packet whose top-left
/// pixel is `at` into a tile `w` pixels wide (the lane layout of
/// [`packet_rays`]); a lane without a hit gets `prim` `u32::MAX` and an
/// infinite `t`.
#[inline(always)]
fn store_primary<F: Real>(h: &HitLanes<F>, bits: u32, at: (u32, u32), w: u32, out: &mut [PrimaryHit]) {
    let (pw, _) = packet_shape(F::LANES);
    let m = h.mask.bits();
    for i in 0..F::LANES as u32 {
        if bits >> i & 1 == 0 {
            continue;
        }
        let idx = ((at.1 + i / pw) * w + at.0 + i % pw) as usize;
        out[idx] = if m >> i & 1 != 0 {
            PrimaryHit { prim: h.prim[i as usize], t: h.t.lane(i as usize) }
        } else {
            PrimaryHit { prim: u32::MAX, t: f32::INFINITY }
        };
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tile_packets<F: Real, T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool>(
    scene: &PreparedScene,
    camera: &Camera,
    params: ShadeParams,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    mut aov: Option<Aov>,
) {
    let (pw, ph) = packet_shape(F::LANES);
    let eye = V3::<F>::splat(camera.eye);
    let mut y = 0;
    while y < rect.h {
        let mut x = 0;
        while x < rect.w {
            let (bits, dir) = packet_rays::<F>(camera, rect, x, y);
            let active = F::M::from_bits(bits);
            let mut tracer = PacketTracer::<T>::primary(
                scene,
                &mut scratch.mailbox,
                &mut scratch.packet_mailbox,
                &mut scratch.counters,
            );
            let s = shade::<F, _, L, X, R, N>(scene, &mut tracer, &eye, &dir, active, params, None);
            store(&s, bits, (x, y), pw, rect.w, out, &mut aov);
            x += pw;
        }
        y += ph;
    }
}

/// One `#[target_feature]` entry point per packet width and kind (packets,
/// large packets): the generic kernel is inlined into it, so all of it is
/// compiled for that instruction set. `$kernel[$lead]` names the kernel and
/// its generic arguments before the triangle test (the lane type, and for
/// large packets the sub-packet count).
macro_rules! packet_entry {
    ($name:ident, $feature:literal, $kernel:ident[$($lead:tt)*]) => {
        /// # Safety
        /// The CPU must support the instruction set (checked by [`TraceMode::resolve`]).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $name<T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool>(
            scene: &PreparedScene,
            camera: &Camera,
            params: ShadeParams,
            rect: TileRect,
            scratch: &mut TileScratch,
            out: &mut [Rgb8],
            aov: Option<Aov>,
        ) {
            $kernel::<$($lead)*, T, L, X, R, N>(scene, camera, params, rect, scratch, out, aov)
        }
    };
}
packet_entry!(tile_sse41, "sse4.1", tile_packets[crate::simd::sse::F32x4]);
packet_entry!(tile_avx2, "avx2", tile_packets[crate::simd::avx2::F32x8]);
packet_entry!(tile_avx512, "avx512f", tile_packets[crate::simd::avx512::F32x16]);
packet_entry!(tile_large_avx2, "avx2", tile_large[crate::simd::avx2::F32x8, { large_subs(8) }]);
packet_entry!(tile_large_avx512, "avx512f", tile_large[crate::simd::avx512::F32x16, { large_subs(16) }]);

/// Writes the lanes `bits` of a shaded packet into a tile `w` pixels wide:
/// lane `i` is pixel (`x + i % pw`, `y + i / pw`), as sRGB8 and, when asked,
/// its depth and normal. Every path stores through here (a single ray is a
/// one-lane packet), so every path quantises alike.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn store<F: Real>(
    s: &Shaded<F>,
    bits: u32,
    (x, y): (u32, u32),
    pw: u32,
    w: u32,
    out: &mut [Rgb8],
    aov: &mut Option<Aov>,
) {
    let rgb = srgb::encode_rgb_lanes(&s.color);
    for i in 0..F::LANES as u32 {
        if bits >> i & 1 == 0 {
            continue;
        }
        let idx = ((y + i / pw) * w + x + i % pw) as usize;
        out[idx] = rgb[i as usize];
        if let Some(a) = aov.as_mut() {
            a.depth[idx] = s.t.lane(i as usize);
            a.normal[idx] = s.normal.lane(i as usize).to_array();
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn tile_single<T: TriangleTest, const L: bool, const X: bool, const R: bool, const N: bool>(
    scene: &PreparedScene,
    camera: &Camera,
    params: ShadeParams,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    mut aov: Option<Aov>,
) {
    let eye = V3::<f32>::splat(camera.eye);
    for y in 0..rect.h {
        for x in 0..rect.w {
            let (px, py) = ((rect.x + x) as f32, (rect.y + y) as f32);
            let dir = camera.directions::<f32>(px, py);
            let mut tracer = SingleTracer::<T>::new(scene, &mut scratch.mailbox, &mut scratch.counters);
            let s = shade::<f32, _, L, X, R, N>(scene, &mut tracer, &eye, &dir, true, params, None);
            store(&s, 1, (x, y), 1, rect.w, out, &mut aov);
        }
    }
}

/// Renders one tile into `out` (`rect.w * rect.h` pixels, row-major).
///
/// # Panics
/// If `out` (or an AOV buffer) has the wrong length: a caller bug, not input.
pub fn render_tile(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
) {
    render_tile_aov(scene, camera, settings, rect, scratch, out, None)
}

/// [`render_tile`] that also writes depth and normal AOVs.
#[allow(clippy::too_many_arguments)]
pub fn render_tile_aov(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    aov: Option<Aov>,
) {
    assert_eq!(out.len(), rect.pixels(), "tile buffer size");
    if let Some(a) = &aov {
        assert!(a.depth.len() == rect.pixels() && a.normal.len() == rect.pixels(), "AOV buffer size");
    }
    if !settings.force.empty_tiles && tile_misses_scene(scene, camera, rect) {
        fill_background(scene, rect, scratch, out, aov);
        return;
    }
    match settings.triangle_test {
        TriangleTestKind::Bary => tile_with::<Barycentric>(scene, camera, settings, rect, scratch, out, aov),
        TriangleTestKind::Watertight => tile_with::<Watertight>(scene, camera, settings, rect, scratch, out, aov),
    }
}

/// [`render_tile_aov`] specialised for the triangle test `T`, then for the
/// scene's features and the trace mode.
#[allow(clippy::too_many_arguments)]
fn tile_with<T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    aov: Option<Aov>,
) {
    let f = scene.features;
    let force = settings.force;
    let mode = settings.mode.resolve();
    // Once per tile, for every kernel: the only part of the settings they read.
    let params = ShadeParams::new(camera, settings.max_depth);
    macro_rules! go {
        ($l:literal, $x:literal, $r:literal, $n:literal) => {
            match (mode, mode.lanes_isa()) {
                // SAFETY (all): `lanes_isa` of a resolved mode is one this CPU has.
                #[cfg(target_arch = "x86_64")]
                (TraceMode::Large, Isa::Avx512) => unsafe {
                    tile_large_avx512::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (TraceMode::Large, _) => unsafe {
                    tile_large_avx2::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (_, Isa::Sse41) => unsafe {
                    tile_sse41::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (_, Isa::Avx2) => unsafe {
                    tile_avx2::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                #[cfg(target_arch = "x86_64")]
                (_, Isa::Avx512) => unsafe {
                    tile_avx512::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov)
                },
                _ => tile_single::<T, $l, $x, $r, $n>(scene, camera, params, rect, scratch, out, aov),
            }
        };
    }
    let refl = (f.reflections || force.reflections) && settings.max_depth > 0;
    match (f.lights || force.lights, f.textures || force.textures, refl, f.vertex_normals || force.vertex_normals) {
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

/// Whether every primary ray of `rect` certainly misses the scene's bounds:
/// all eight corners of the box lie outside one side of the tile's frustum
/// (the cone of the rays through its corner pixel centres, which holds every
/// ray of the tile), by a margin that covers rounding. Never true when the
/// eye is inside the box.
pub fn tile_misses_scene(scene: &PreparedScene, camera: &Camera, rect: TileRect) -> bool {
    let b = scene.tree.bounds;
    let e = camera.eye;
    let margin = 1e-3 * b.diagonal().max(f32::MIN_POSITIVE);
    if (b.min - glam::Vec3::splat(margin)).cmple(e).all() && e.cmple(b.max + glam::Vec3::splat(margin)).all() {
        return false;
    }
    let (x0, y0, x1, y1) = (rect.x, rect.y, rect.x + rect.w - 1, rect.y + rect.h - 1);
    // Corners in order around the tile, so adjacent pairs span its sides.
    let c = [camera.direction(x0, y0), camera.direction(x1, y0), camera.direction(x1, y1), camera.direction(x0, y1)];
    let centre = (c[0] + c[1] + c[2] + c[3]).normalize();
    let corners = (0..8).map(|i| {
        glam::Vec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        ) - e
    });
    let corners: Vec<glam::Vec3> = corners.collect();
    for i in 0..4 {
        let mut n = c[i].cross(c[(i + 1) % 4]);
        if n.length_squared() < 1e-20 {
            continue; // a one-pixel-wide tile: that side is degenerate
        }
        n = n.normalize();
        if n.dot(centre) < 0.0 {
            n = -n; // face the inside of the frustum
        }
        if corners.iter().all(|p| n.dot(*p) < -margin) {
            return true;
        }
    }
    // Behind the eye: every corner on the far side of the image plane.
    corners.iter().all(|p| p.dot(camera.w) < -margin)
}

fn fill_background(
    scene: &PreparedScene,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [Rgb8],
    aov: Option<Aov>,
) {
    let bg = scene.background;
    // Exactly what shading a miss gives: background * 1.0, through the same table.
    let px = [srgb::encode(bg.x * 1.0), srgb::encode(bg.y * 1.0), srgb::encode(bg.z * 1.0)];
    out.fill(px);
    if let Some(a) = aov {
        a.depth.fill(f32::INFINITY);
        a.normal.fill([0.0; 3]);
    }
    scratch.counters.primary += rect.pixels() as u64;
}

/// A whole rendered image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major sRGB8 pixels, top row first.
    pub pixels: Vec<Rgb8>,
    /// Primary-hit distances (+inf on a miss), when AOVs were asked for.
    pub depth: Option<Vec<f32>>,
    /// Primary-hit shading normals, when AOVs were asked for.
    pub normal: Option<Vec<[f32; 3]>>,
    /// Rays traced.
    pub counters: RayCounters,
}

/// Renders the whole image on `pool`, tile by tile (all tiles in parallel).
pub fn render_image_in(
    pool: &rayon::ThreadPool,
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    with_aov: bool,
) -> Image {
    let (w, h) = (settings.width, settings.height);
    let tiles = TileRect::grid(w, h, settings.tile_size);
    let n = w as usize * h as usize;
    // Tiles render into one tile-major buffer per plane (no allocation per
    // tile), which is then scattered into the row-major image.
    let mut px = vec![[0u8; 3]; n];
    let (mut d, mut nn) = if with_aov { (vec![0.0; n], vec![[0.0; 3]; n]) } else { (Vec::new(), Vec::new()) };
    let px_tiles = split_tile_major(&mut px, &tiles);
    let mut aov_tiles: Vec<_> = if with_aov {
        split_tile_major(&mut d, &tiles).into_iter().zip(split_tile_major(&mut nn, &tiles)).map(Some).collect()
    } else {
        tiles.iter().map(|_| None).collect()
    };
    let counters: Vec<RayCounters> = pool.install(|| {
        tiles
            .par_iter()
            .zip(px_tiles)
            .zip(aov_tiles.par_iter_mut())
            .map_init(TileScratch::new, |scratch, ((&rect, px), aov)| {
                let before = scratch.counters;
                let aov = aov.as_mut().map(|(d, n)| Aov { depth: d, normal: n });
                render_tile_aov(scene, camera, settings, rect, scratch, px, aov);
                let mut c = scratch.counters;
                c.primary -= before.primary;
                c.shadow -= before.shadow;
                c.secondary -= before.secondary;
                c
            })
            .collect()
    });
    drop(aov_tiles);
    let mut img = Image {
        width: w,
        height: h,
        pixels: scatter_tile_major(&px, &tiles, w, h),
        depth: with_aov.then(|| scatter_tile_major(&d, &tiles, w, h)),
        normal: with_aov.then(|| scatter_tile_major(&nn, &tiles, w, h)),
        counters: RayCounters::default(),
    };
    for c in &counters {
        img.counters.add(c);
    }
    img
}

/// `buf` (at least as long as the tiles' pixels) cut into one slice per tile,
/// in `tiles`' order, each as long as its tile: a tile-major frame buffer.
fn split_tile_major<'a, T>(mut buf: &'a mut [T], tiles: &[TileRect]) -> Vec<&'a mut [T]> {
    tiles
        .iter()
        .map(|t| {
            let (tile, rest) = std::mem::take(&mut buf).split_at_mut(t.pixels());
            buf = rest;
            tile
        })
        .collect()
}

/// The row-major `w` x `h` image of a tile-major buffer made by
/// [`split_tile_major`] over `tiles` (which cover the image).
fn scatter_tile_major<T: Copy>(src: &[T], tiles: &[TileRect], w: u32, h: u32) -> Vec<T> {
    let (w, mut start) = (w as usize, 0);
    let Some(&first) = src.first() else { return Vec::new() };
    let mut img = vec![first; w * h as usize];
    for rect in tiles {
        let len = rect.w as usize;
        for row in 0..rect.h as usize {
            let dst = (rect.y as usize + row) * w + rect.x as usize;
            img[dst..dst + len].copy_from_slice(&src[start + row * len..start + (row + 1) * len]);
        }
        start += rect.pixels();
    }
    img
}

/// Renders the whole image on `threads` threads (0 = all cores).
pub fn render_image(scene: &PreparedScene, camera: &Camera, settings: &RenderSettings, threads: usize) -> Vec<Rgb8> {
    let pool = thread_pool(threads);
    render_image_in(&pool, scene, camera, settings, false).pixels
}

/// A rayon pool of `threads` threads (0 = one per core).
pub fn thread_pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool can be built")
}

/// A primary hit as the peer harness records it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrimaryHit {
    /// Triangle index in the scene's kept triangles (`u32::MAX` on a miss);
    /// [`crate::prepared::ShadingData::source_index`] maps it to file order.
    pub prim: u32,
    /// Distance along the unit ray (+inf on a miss).
    pub t: f32,
}

/// Traces the primary rays of one tile without shading (the "primary rays
/// only" measure and the per-pixel hits other tracers are compared on), in
/// `mode`; every mode gives the same hits.
pub fn trace_primary_tile(
    scene: &PreparedScene,
    camera: &Camera,
    mode: TraceMode,
    test: TriangleTestKind,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    assert_eq!(out.len(), rect.pixels(), "tile buffer size");
    match test {
        TriangleTestKind::Bary => primary_with::<Barycentric>(scene, camera, mode, rect, scratch, out),
        TriangleTestKind::Watertight => primary_with::<Watertight>(scene, camera, mode, rect, scratch, out),
    }
}

fn primary_with<T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    mode: TraceMode,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    let mode = mode.resolve();
    match (mode, mode.lanes_isa()) {
        // SAFETY (all): `lanes_isa` of a resolved mode is one this CPU has.
        #[cfg(target_arch = "x86_64")]
        (TraceMode::Large, Isa::Avx512) => unsafe { primary_large_avx512::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (TraceMode::Large, _) => unsafe { primary_large_avx2::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (_, Isa::Sse41) => unsafe { primary_sse41::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (_, Isa::Avx2) => unsafe { primary_avx2::<T>(scene, camera, rect, scratch, out) },
        #[cfg(target_arch = "x86_64")]
        (_, Isa::Avx512) => unsafe { primary_avx512::<T>(scene, camera, rect, scratch, out) },
        _ => primary_packets::<f32, T>(scene, camera, rect, scratch, out),
    }
}

#[inline(always)]
fn primary_packets<F: Real, T: TriangleTest>(
    scene: &PreparedScene,
    camera: &Camera,
    rect: TileRect,
    scratch: &mut TileScratch,
    out: &mut [PrimaryHit],
) {
    let (pw, ph) = packet_shape(F::LANES);
    let eye = V3::<F>::splat(camera.eye);
    let mut y = 0;
    while y < rect.h {
        let mut x = 0;
        while x < rect.w {
            let (bits, dir) = packet_rays::<F>(camera, rect, x, y);
            let h = if F::LANES == 1 {
                // One lane: the single-ray path (F is f32 here).
                let mut t = SingleTracer::<T>::new(scene, &mut scratch.mailbox, &mut scratch.counters);
                let r = t.intersect(&V3::splat(eye.lane(0)), &V3::splat(dir.lane(0)), true);
                let m = F::M::from_bits(r.mask as u32);
                HitLanes { mask: m, t: F::splat(r.t), u: F::splat(r.u), v: F::splat(r.v), prim: r.prim }
            } else {
                let mut t = PacketTracer::<T>::primary(
                    scene,
                    &mut scratch.mailbox,
                    &mut scratch.packet_mailbox,
                    &mut scratch.counters,
                );
                t.intersect(&eye, &dir, F::M::from_bits(bits))
            };
            store_primary(&h, bits, (x, y), rect.w, out);
            x += pw;
        }
        y += ph;
    }
}

/// `$kernel[$lead]` as for [`packet_entry!`].
macro_rules! primary_entry {
    ($name:ident, $feature:literal, $kernel:ident[$($lead:tt)*]) => {
        /// # Safety
        /// The CPU must support the instruction set (checked by [`TraceMode::resolve`]).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name<T: TriangleTest>(
            scene: &PreparedScene,
            camera: &Camera,
            rect: TileRect,
            scratch: &mut TileScratch,
            out: &mut [PrimaryHit],
        ) {
            $kernel::<$($lead)*, T>(scene, camera, rect, scratch, out)
        }
    };
}
primary_entry!(primary_sse41, "sse4.1", primary_packets[crate::simd::sse::F32x4]);
primary_entry!(primary_avx2, "avx2", primary_packets[crate::simd::avx2::F32x8]);
primary_entry!(primary_avx512, "avx512f", primary_packets[crate::simd::avx512::F32x16]);
primary_entry!(primary_large_avx2, "avx2", primary_large[crate::simd::avx2::F32x8, { large_subs(8) }]);
primary_entry!(primary_large_avx512, "avx512f", primary_large[crate::simd::avx512::F32x16, { large_subs(16) }]);

/// [`trace_primary_tile`] over the whole image on `pool`; row-major hits.
pub fn trace_primary_image(
    pool: &rayon::ThreadPool,
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
) -> Vec<PrimaryHit> {
    let (w, h) = (settings.width, settings.height);
    let tiles = TileRect::grid(w, h, settings.tile_size);
    let mut hits = vec![PrimaryHit { prim: u32::MAX, t: f32::INFINITY }; w as usize * h as usize];
    let tile_hits = split_tile_major(&mut hits, &tiles);
    pool.install(|| {
        tiles.par_iter().zip(tile_hits).for_each_init(TileScratch::new, |scratch, (&rect, out)| {
            trace_primary_tile(scene, camera, settings.mode, settings.triangle_test, rect, scratch, out);
        })
    });
    scatter_tile_major(&hits, &tiles, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_major_buffers_scatter_to_the_row_major_image() {
        // Sizes that do not divide into whole tiles, so edge tiles are short.
        for (w, h, tile) in [(37u32, 21u32, 8u32), (5, 3, 16), (64, 64, 32), (1, 9, 4)] {
            let tiles = TileRect::grid(w, h, tile);
            let mut buf = vec![(u32::MAX, u32::MAX); w as usize * h as usize];
            for (rect, part) in tiles.iter().zip(split_tile_major(&mut buf, &tiles)) {
                assert_eq!(part.len(), rect.pixels());
                for (i, p) in part.iter_mut().enumerate() {
                    *p = (rect.x + i as u32 % rect.w, rect.y + i as u32 / rect.w);
                }
            }
            let img = scatter_tile_major(&buf, &tiles, w, h);
            let expected: Vec<_> = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).collect();
            assert_eq!(img, expected, "{w}x{h}, tiles of {tile}");
        }
    }

    #[test]
    fn every_resolved_mode_dispatches_to_an_instruction_set_this_cpu_has() {
        for m in TraceMode::ALL.into_iter().chain([TraceMode::Auto]) {
            let r = m.resolve();
            // The dispatch's safety rests on this.
            assert!(r.lanes_isa().available(), "{m:?} -> {r:?} runs at {:?}", r.lanes_isa());
            // Large packets are made of the widest packets the CPU has.
            if r == TraceMode::Large {
                assert_eq!(r.lanes_isa(), Isa::detect());
                assert!(r.lanes_isa() >= Isa::Avx2);
            } else {
                assert_eq!(r.lanes_isa(), r.isa());
            }
        }
    }
}
