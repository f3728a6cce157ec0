#!/usr/bin/env python3
"""Plot primary-ray throughput against error from `rtrt-worker accuracy --json` output.

Usage: plot_accuracy.py OUT.png RESULT.json [RESULT.json ...]
Also prints the Markdown table of docs/accuracy.md to stdout.
Rows with mode "auto" are shown only when it resolves to another mode than
"single" (otherwise they repeat the single-ray row).
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def scene_name(spec):
    return spec.split(":")[-1] if "scenes.toml" in spec else spec


def rows(paths):
    for p in paths:
        with open(p) as f:
            r = json.load(f)
        for v in r["variants"]:
            if v["mode"] == "auto" and v["resolved_mode"] == "single":
                continue
            yield r, v


def fmt(x, spec=".2e"):
    return "0" if x == 0 else format(x, spec)


def main():
    out, paths = sys.argv[1], sys.argv[2:]
    data = list(rows(paths))
    print("| scene | tris | test | mode | Mrays/s | hit/miss | other tri | depth rel p99 | depth rel max "
          "| escapes | primary false misses | RMSE | PSNR dB | darker px | brighter px |")
    print("|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r, v in data:
        extra = ""
        if r.get("translate", 0) or r.get("scale", 1) != 1:
            extra = f" (x{r['scale']:g} +{r['translate']:g})"
        psnr = "inf" if v["psnr_db"] is None else f"{v['psnr_db']:.1f}"
        print(f"| {scene_name(r['scene'])}{extra} | {r['triangles']} | {v['triangle_test']} | {v['resolved_mode']} "
              f"| {v['mrays_per_s']:.2f} | {fmt(v['hitmiss_frac'])} | {fmt(v['prim_mismatch_frac'])} "
              f"| {fmt(v['depth_rel_p99'])} | {fmt(v['depth_rel_max'])} | {v['escapes']}/{v['escape_rays']} "
              f"| {v['primary_false_misses']} | {v['rmse']:.3f} | {psnr} "
              f"| {fmt(v.get('darker_px_frac', 0))} | {fmt(v.get('brighter_px_frac', 0))} |")
    fig, axes = plt.subplots(1, 2, figsize=(14, 6))
    colors = {"bary": "tab:blue", "watertight": "tab:orange"}
    base = [(r, v) for r, v in data if not r.get("translate", 0) and r.get("scale", 1) == 1]
    for ax, key, label in [
        (axes[0], lambda v: v["hitmiss_frac"] + v["prim_mismatch_frac"], "pixels with another hit than the reference"),
        (axes[1], lambda v: v["rmse"], "shaded RMSE vs reference (8-bit codes)"),
    ]:
        for test, c in colors.items():
            pts = [(v["mrays_per_s"], key(v), scene_name(r["scene"])) for r, v in base if v["triangle_test"] == test]
            ax.scatter([p[0] for p in pts], [p[1] for p in pts], color=c, label=test)
            for x, y, n in pts:
                ax.annotate(n, (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        # Translated or scaled runs: crosses, labelled with the placement.
        moved = [(r, v) for r, v in data if r.get("translate", 0) or r.get("scale", 1) != 1]
        for test, c in colors.items():
            pts = [(v["mrays_per_s"], key(v), f"{scene_name(r['scene'])} x{r['scale']:g}+{r['translate']:g}")
                   for r, v in moved if v["triangle_test"] == test]
            if pts:
                ax.scatter([p[0] for p in pts], [p[1] for p in pts], color=c, marker="x", s=18,
                           label=f"{test}, translated/scaled")
                for x, y, n in pts:
                    ax.annotate(n, (x, y), fontsize=5, color=c, xytext=(2, -6), textcoords="offset points")
        # Pair each scene's two tests with a line: the cost of the switch.
        by_scene = {}
        for r, v in base:
            by_scene.setdefault(r["scene"], {})[v["triangle_test"]] = v
        for s, d in by_scene.items():
            if len(d) == 2:
                ax.plot([d["bary"]["mrays_per_s"], d["watertight"]["mrays_per_s"]],
                        [key(d["bary"]), key(d["watertight"])], color="grey", lw=0.6)
        ax.set_yscale("symlog", linthresh=1e-6 if ax is axes[0] else 1e-3)
        ax.set_xlabel("primary Mrays/s (1 thread, single-ray path)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("rtrt: throughput against error, paper's test (bary) vs watertight, 512x512")
    fig.tight_layout()
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
