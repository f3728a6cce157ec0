#!/usr/bin/env python3
"""Figure 5 of Wald et al. 2001 for rtrt: microseconds per primary ray against the triangle count of
`builtin:terrain:N`, from the JSON files `bench/own_bench.sh` writes (terrain_*.json).

Usage: python3 bench/plot_terrain.py [RESULTS_DIR] [OUT_PNG]
       (defaults: target/bench-results, docs/terrain_scaling.png)
Plots, per thread count, the best mode's us per primary ray (rays only) and the same mode's us per
shaded primary ray, on a logarithmic triangle axis (a straight line there = logarithmic growth), and
prints the table it plotted as Markdown.
"""
import glob
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def load(results):
    rows = []
    for p in glob.glob(os.path.join(results, "terrain_*.json")):
        with open(p) as f:
            d = json.load(f)
        rows.append(d)
    rows.sort(key=lambda d: d["triangles"])
    return rows


def best(d, threads):
    ms = [m for m in d["modes"] if m["threads"] == threads]
    return max(ms, key=lambda m: m["primary_mrays_per_s"]) if ms else None


def main():
    results = sys.argv[1] if len(sys.argv) > 1 else "target/bench-results"
    out = sys.argv[2] if len(sys.argv) > 2 else "docs/terrain_scaling.png"
    rows = load(results)
    if not rows:
        sys.exit("no terrain_*.json in %s" % results)
    threads = sorted({m["threads"] for d in rows for m in d["modes"]})
    fig, ax = plt.subplots(figsize=(7, 4.5))
    print("| scene | triangles | build ms | threads | best mode | primary Mrays/s | us/primary ray (rays only)"
          " | us/primary ray shaded | single-ray us/ray |")
    print("|---|---|---|---|---|---|---|---|---|")
    for th in threads:
        xs, ys, ysh = [], [], []
        for d in rows:
            b = best(d, th)
            single = next((m for m in d["modes"] if m["threads"] == th and m["mode"] == "single"), None)
            if not b:
                continue
            xs.append(d["triangles"])
            ys.append(1.0 / b["primary_mrays_per_s"])
            ysh.append(b["us_per_primary_ray_shaded"])
            print("| %s | %d | %.0f | %d | %s (%s) | %.2f | %.4f | %.4f | %s |" % (
                d["scene"], d["triangles"], d["build_ms"], th, b["mode"], b["packet"], b["primary_mrays_per_s"],
                ys[-1], ysh[-1], "%.4f" % (1.0 / single["primary_mrays_per_s"]) if single else "-"))
        ax.plot(xs, ys, "o-", label="primary rays only, %d thread%s" % (th, "s" if th > 1 else ""))
        ax.plot(xs, ysh, "s--", label="shaded frame, %d thread%s" % (th, "s" if th > 1 else ""))
    ax.set_xscale("log")
    ax.set_xlabel("triangles (builtin:terrain:N, log scale)")
    ax.set_ylabel("us per primary ray (512x512, best packet mode)")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title("rtrt: cost per primary ray against scene size")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print("\nwrote", out, file=sys.stderr)


if __name__ == "__main__":
    main()
