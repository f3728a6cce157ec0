//! A fixed tracing workload for profilers:
//! `cargo run --release -p rtrt-bench --example trace_loop -- SPEC MODE [primary|shaded] [passes]`
//! (e.g. `perf record -g` or `valgrind --tool=callgrind` around it).
//! `RTRT_KD_COSTS=KT,KI,BONUS` builds the kd-tree with other cost constants
//! (traversal step, triangle test, empty-space factor), for tuning them;
//! `RTRT_KD_MAX_DEPTH=N` overrides the tree's depth limit;
//! `RTRT_KD_BINNED_MIN=N` sets the node size from which the build bins
//! (`max`: the exact sweep everywhere);
//! `RTRT_TRIANGLE_TEST=watertight` runs the watertight test instead of bary,
//! `RTRT_TRIANGLE_TEST=bary,watertight` alternates the two pass by pass on
//! one tree (the fair comparison on a noisy machine); `RTRT_TRI_ORDER=input`
//! keeps the triangles in file order instead of the leaves' order;
//! `RTRT_NO_LIGHTS=1` drops the scene's lights before the build (shading
//! without shadow rays, to see what they cost); `RTRT_NO_TEXTURES=1` drops
//! every material's texture (what texturing costs).
use rtrt_core::kdtree::BuildOptions;
use rtrt_core::{render_image_in, thread_pool, trace_primary_image, Camera, PreparedScene, RenderSettings};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let spec = args.get(1).map(String::as_str).unwrap_or("builtin:default");
    let mode = args.get(2).map(|s| s.parse().expect("a trace mode")).unwrap_or_default();
    let what = args.get(3).map(String::as_str).unwrap_or("primary");
    let passes: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(10);
    let mut desc = rtrt_scenes::load_scene(spec).expect("scene loads").desc;
    let mut opts = BuildOptions::default();
    if let Ok(costs) = std::env::var("RTRT_KD_COSTS") {
        let v: Vec<f32> = costs.split(',').map(|x| x.parse().expect("RTRT_KD_COSTS=KT,KI,BONUS")).collect();
        (opts.traversal_cost, opts.intersect_cost, opts.empty_bonus) = (v[0], v[1], v[2]);
    }
    if let Ok(d) = std::env::var("RTRT_KD_MAX_DEPTH") {
        opts.max_depth = Some(d.parse().expect("RTRT_KD_MAX_DEPTH=N"));
    }
    if let Ok(v) = std::env::var("RTRT_KD_BINNED_MIN") {
        opts.binned_min_tris = if v == "max" { usize::MAX } else { v.parse().expect("RTRT_KD_BINNED_MIN=N|max") };
    }
    opts.leaf_order = std::env::var("RTRT_TRI_ORDER").map_or(true, |v| v != "input");
    if std::env::var_os("RTRT_NO_LIGHTS").is_some() {
        // Before the build, so the scene's features are decided as for any lightless scene.
        desc.lights.clear();
    }
    if std::env::var_os("RTRT_NO_TEXTURES").is_some() {
        for m in &mut desc.materials {
            m.diffuse_texture = None;
        }
    }
    let scene = PreparedScene::build_with(desc, &opts).expect("scene builds");
    let t = &scene.stats().tree;
    println!(
        "tree: {} nodes, {} leaves, depth {} (mean {:.1}), {:.2} tris/leaf, SAH cost {:.1}",
        t.nodes, t.leaves, t.max_depth, t.avg_depth, t.avg_leaf_tris, t.sah_cost
    );
    let tests: Vec<rtrt_core::TriangleTestKind> = match std::env::var("RTRT_TRIANGLE_TEST") {
        Ok(v) => v.split(',').map(|t| t.parse().expect("RTRT_TRIANGLE_TEST=bary|watertight[,...]")).collect(),
        Err(_) => vec![Default::default()],
    };
    let settings = RenderSettings { mode, ..Default::default() };
    let camera = Camera::new(&scene.camera_desc(), settings.width, settings.height).unwrap();
    let pool = thread_pool(1);
    // Per test: total seconds and the fastest pass (on a shared machine
    // other work only ever adds time).
    let mut times = vec![(0.0f64, f64::INFINITY); tests.len()];
    let mut counters = rtrt_core::RayCounters::default();
    for _ in 0..passes {
        for (i, &triangle_test) in tests.iter().enumerate() {
            let settings = RenderSettings { triangle_test, ..settings };
            let p = std::time::Instant::now();
            if what == "shaded" {
                let img = std::hint::black_box(render_image_in(&pool, &scene, &camera, &settings, false));
                counters = img.counters;
            } else {
                std::hint::black_box(trace_primary_image(&pool, &scene, &camera, &settings));
            }
            let s = p.elapsed().as_secs_f64();
            times[i] = (times[i].0 + s, times[i].1.min(s));
        }
    }
    let rays = (settings.width * settings.height) as f64;
    if what == "shaded" {
        println!(
            "rays per pass: {} primary, {} shadow, {} reflected",
            counters.primary, counters.shadow, counters.secondary
        );
    }
    for (test, (total, best)) in tests.iter().zip(times) {
        let s = total / passes as f64;
        println!(
            "{what} {mode} {test}: {:.2} ms per pass, {:.2} Mrays/s (primary); fastest pass {:.2} Mrays/s",
            s * 1e3,
            rays / s / 1e6,
            rays / best / 1e6
        );
    }
}
