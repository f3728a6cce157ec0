//! A fixed build workload for profilers and A/B runs of the kd-tree build:
//! `cargo run --release -p rtrt-bench --example build_loop -- SPEC [threads] [passes]`
//! loads the scene once, then prepares it (triangle records and kd-tree)
//! `passes` times on a pool of `threads` threads (default 1 and 5) and
//! prints each pass's times, the fastest, and the tree's shape.
//! `RTRT_KD_BINNED_MIN=N` sets the node size from which the build bins
//! (`max`: the exact sweep everywhere).
use rtrt_core::{thread_pool, BuildOptions, PreparedScene};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let spec = args.get(1).map(String::as_str).unwrap_or("builtin:default");
    let threads: usize = args.get(2).map(|s| s.parse().expect("a thread count")).unwrap_or(1);
    let passes: usize = args.get(3).map(|s| s.parse().expect("a pass count")).unwrap_or(5);
    let desc = rtrt_scenes::load_scene(spec).expect("scene loads").desc;
    let mut opts = BuildOptions::default();
    if let Ok(v) = std::env::var("RTRT_KD_BINNED_MIN") {
        opts.binned_min_tris = if v == "max" { usize::MAX } else { v.parse().expect("RTRT_KD_BINNED_MIN=N|max") };
    }
    let pool = thread_pool(threads);
    let (mut best_total, mut best_tree) = (f64::INFINITY, f64::INFINITY);
    let mut last = None;
    for pass in 0..passes.max(1) {
        let d = desc.clone();
        let t = Instant::now();
        let scene = pool.install(|| PreparedScene::build_with(d, &opts)).expect("scene builds");
        let total = t.elapsed().as_secs_f64() * 1e3;
        let tree = scene.stats().tree.build_ms;
        println!("pass {pass}: {total:.1} ms (tree {tree:.1} ms)");
        best_total = best_total.min(total);
        best_tree = best_tree.min(tree);
        last = Some(scene);
    }
    let scene = last.expect("built at least once");
    let t = &scene.stats().tree;
    println!(
        "{spec}, {threads} threads: fastest {best_total:.1} ms (tree {best_tree:.1} ms); {} nodes, {} leaves ({} empty), \
         depth {} (mean {:.2}), {:.2} tris/leaf, {} refs, SAH cost {:.2}",
        t.nodes, t.leaves, t.empty_leaves, t.max_depth, t.avg_depth, t.avg_leaf_tris, t.item_refs, t.sah_cost
    );
}
