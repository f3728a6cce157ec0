#!/usr/bin/env python3
"""Markdown tables for BENCHMARKS.md from one run of the peer harness and our own bench JSONs.

Usage: python3 bench/tables.py PEERS_OUT_DIR OWN_RESULTS_DIR [PEER_NAME]
  PEERS_OUT_DIR    the harness's out/ folder (one <scene>/summary.json per scene; default of run.sh:
                   ~/.cache/rtrt-peers/out)
  OWN_RESULTS_DIR  where bench/own_bench.sh wrote <scene>.json (default target/bench-results)
  PEER_NAME        the name given to --extra-peer (default rtrt)
Prints every table; the text around them is written by hand.
"""
import json
import os
import sys

SCENES = ["cornell", "teapot", "bunny", "sponza", "conference", "faerie", "dragon", "hawaii"]


def f(x, nd=2):
    if x is None:
        return "-"
    if abs(x) >= 100:
        return "%.0f" % x
    if abs(x) >= 10:
        return "%.1f" % x
    return ("%." + str(nd) + "f") % x


def ratio(a, b):
    return "%.2fx" % (a / b) if a and b else "-"


def peer(res, name):
    return next((d for d in res["peers"] if d.get("peer") == name and "error" not in d), None)


def modes(doc, pred):
    return [m for m in (doc or {}).get("modes", []) if "error" not in m and pred(m)]


def best(ms, key="mrays_s"):
    return max(ms, key=lambda m: m[key]) if ms else None


def harness_rows(out, name):
    res_all = []
    for sc in SCENES:
        p = os.path.join(out, sc, "summary.json")
        if os.path.exists(p):
            res_all.append(json.load(open(p)))
    return res_all


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.expanduser("~/.cache/rtrt-peers/out")
    own = sys.argv[2] if len(sys.argv) > 2 else "target/bench-results"
    name = sys.argv[3] if len(sys.argv) > 3 else "rtrt"
    results = harness_rows(out, name)

    print("### (1) rtrt beside the peers (one harness run), primary rays, 512x512\n")
    for th in (1, 2):
        print("**%d thread%s** (Mrays/s; ratio = rtrt's best mode / the peer)\n" % (th, "s" if th > 1 else ""))
        print("| scene | triangles | rtrt best (mode) | Embree 3 best coherent packet (mode) | rtrt / Embree 3 packets"
              " | Embree 3 rtcIntersect1 | rtrt / Embree 3 single | Mitsuba 3 (preliminary) | rtrt / Mitsuba 3"
              " | bvh crate best | rtrt / bvh | rtrt single-ray mode |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for res in results:
            r = peer(res, name)
            rb = best(modes(r, lambda m: m.get("kind") == "primary" and m["threads"] == th))
            rs = best(modes(r, lambda m: m.get("mode") == "primary_single" and m["threads"] == th))
            e = peer(res, "embree3")
            ep = best(modes(e, lambda m: m["threads"] == th and m.get("bvh") == "medium" and
                            m["mode"].startswith("primary_") and m["mode"] != "primary_1" and
                            m.get("ctx_flags") == "coherent"))
            e1 = best(modes(e, lambda m: m["threads"] == th and m.get("bvh") == "medium" and m["mode"] == "primary_1"))
            mi = best(modes(peer(res, "mitsuba3"), lambda m: m["threads"] == th and
                            m["mode"] == "ray_intersect_preliminary"))
            bv = best(modes(peer(res, "rust_bvh"), lambda m: m["threads"] == th))
            g = lambda m: m["mrays_s"] if m else None  # noqa: E731
            print("| %s | %s | %s (%s) | %s (%s) | %s | %s | %s | %s | %s | %s (%s) | %s | %s |" % (
                res["scene"], res.get("triangles"), f(g(rb)), rb["mode"] if rb else "-", f(g(ep)),
                ep["mode"] if ep else "-", ratio(g(rb), g(ep)), f(g(e1)), ratio(g(rb), g(e1)), f(g(mi)),
                ratio(g(rb), g(mi)), f(g(bv)), bv["mode"] if bv else "-", ratio(g(rb), g(bv)), f(g(rs))))
        print()

    print("### Shadow and incoherent rays beside Embree 3 (same run)\n")
    for th in (1, 2):
        print("**%d thread%s** (Mrays/s)\n" % (th, "s" if th > 1 else ""))
        print("| scene | rtrt shadow best (mode) | Embree 3 shadow best (mode) | ratio | rtrt incoherent best (mode)"
              " | Embree 3 incoherent_1 | ratio |")
        print("|---|---|---|---|---|---|---|")
        for res in results:
            r = peer(res, name)
            e = peer(res, "embree3")
            rs = best(modes(r, lambda m: m.get("kind") == "shadow" and m["threads"] == th))
            es = best(modes(e, lambda m: m["threads"] == th and m["mode"].startswith("shadow")))
            ri = best(modes(r, lambda m: m.get("kind") == "incoherent" and m["threads"] == th))
            ei = best(modes(e, lambda m: m["threads"] == th and m["mode"].startswith("incoherent")))
            g = lambda m: m["mrays_s"] if m else None  # noqa: E731
            lab = lambda m: "%s (%s%s)" % (f(m["mrays_s"]), m["mode"], (" " + m["ctx_flags"]) if m.get("ctx_flags") else "") if m else "-"  # noqa: E731,E501
            print("| %s | %s | %s | %s | %s | %s | %s |" % (res["scene"], lab(rs), lab(es), ratio(g(rs), g(es)),
                                                          lab(ri), lab(ei), ratio(g(ri), g(ei))))
        print()

    print("### Shaded us per primary ray against POV-Ray's trace phase (same run)\n")
    print("Embree 3 kernels = its best coherent primary packets plus its best shadow rays (one per primary hit,"
          " as POV-Ray traces), per pixel: what those two kernels cost a frame"
          " before any shading.\n")
    print("| scene | threads | rtrt shaded us/ray (mode) | POV-Ray trace-phase us/ray | POV-Ray / rtrt | >= 15x"
          " | Embree 3 kernels us/ray | POV-Ray / Embree 3 kernels |")
    print("|---|---|---|---|---|---|---|---|")
    for res in results:
        r = peer(res, name)
        pv = peer(res, "povray")
        e = peer(res, "embree3")
        for th in (1, 2):
            rs = best(modes(r, lambda m: m.get("kind") == "shaded" and m["threads"] == th))
            p = next(iter(modes(pv, lambda m: m["threads"] == th)), None)
            ep = best(modes(e, lambda m: m["threads"] == th and m.get("bvh") == "medium" and
                            m["mode"].startswith("primary_") and m["mode"] != "primary_1" and
                            m.get("ctx_flags") == "coherent"))
            es = best(modes(e, lambda m: m["threads"] == th and m["mode"].startswith("shadow")))
            kernels = None
            if ep and es and ep.get("rays") and es.get("rays") is not None:
                # rays / (Mrays/s) is microseconds; per pixel of the frame.
                kernels = (ep["rays"] / ep["mrays_s"] + es["rays"] / es["mrays_s"]) / ep["rays"]
            if rs and p:
                x = p["us_per_primary_render"] / rs["us_per_ray"]
                print("| %s | %d | %.4f (%s) | %.3f | %.1fx | %s | %s | %s |" % (
                    res["scene"], th, rs["us_per_ray"], rs["mode"], p["us_per_primary_render"], x,
                    "yes" if x >= 15 else "**no**", "%.4f" % kernels if kernels else "-",
                    "%.1fx" % (p["us_per_primary_render"] / kernels) if kernels else "-"))
    print()

    print("### Build times (ms, median, same run)\n")
    print("| scene | triangles | rtrt 1 thread | rtrt 2 threads | Embree 3 MEDIUM 1t | Embree 3 HIGH 1t | Embree 3 MEDIUM 2t"
          " | bvh crate build (1t) | bvh crate build_par (2t) | rtrt peak RSS MB | rtrt bytes/tri |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for res in results:
        r = peer(res, name) or {}
        e = peer(res, "embree3") or {}
        bv = peer(res, "rust_bvh") or {}
        rb = {b["build_threads"]: b["median_ms"] for b in r.get("builds", [])}
        eb = {(b.get("quality"), b["build_threads"]): b["median_ms"] for b in e.get("builds", [])}
        bb = {(b["kind"], b["build_threads"]): b["median_ms"] for b in bv.get("builds", [])}
        print("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            res["scene"], res.get("triangles"), f(rb.get(1)), f(rb.get(2)), f(eb.get(("medium", 1))),
            f(eb.get(("high", 1))), f(eb.get(("medium", 2))), f(bb.get(("build", 1))), f(bb.get(("build_par", 2))),
            f(r["peak_rss_bytes"] / 1e6 if r.get("peak_rss_bytes") else None, 1), f(r.get("bytes_per_triangle"), 1)))
    print()

    print("### Accuracy against Embree 3's rtcIntersect1 hits (harness)\n")
    print("| scene | pixels | primIDs differ | hit/miss differ | median rel. t diff | max rel. t diff |")
    print("|---|---|---|---|---|---|")
    for res in results:
        a = res.get("accuracy", {}).get(name)
        if a and "error" not in a:
            print("| %s | %d | %d | %d | %s | %s |" % (res["scene"], a["pixels"], a["prim_mismatch"],
                                                       a["hitmask_mismatch"], "%.2g" % (a["t_rel_err_median"] or 0),
                                                       "%.2g" % (a["t_rel_err_max"] or 0)))
    print()

    print("### Machine probe before each peer (harness)\n")
    print("| scene | peer | 1t s | 2t scaling | other CPUs during run | waited s | peer run s |")
    print("|---|---|---|---|---|---|---|")
    for res in results:
        for p, pr in res.get("probes", {}).items():
            if pr:
                print("| %s | %s | %s | %s | %s | %s | %s |" % (
                    res["scene"], p, f(pr.get("one_s"), 3), f(pr.get("scaling_2t")), f(pr.get("other_cpus_during")),
                    f(pr.get("waited_s"), 0), f(pr.get("peer_seconds"), 1)))
    print()

    own_docs = []
    for sc in SCENES + ["conference_1light"]:
        p = os.path.join(own, sc + ".json")
        if os.path.exists(p):
            own_docs.append((sc, json.load(open(p))))
    print("### Our bench per scene (in-process, `rtrt-worker bench`)\n")
    print("| scene | threads | mode | primary Mrays/s | us/primary ray shaded | shadow Mrays/s | incoherent Mrays/s"
          " | fps 512 | fps 1024 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for sc, d in own_docs:
        for m in d["modes"]:
            print("| %s | %d | %s (%s) | %s | %.4f | %s | %s | %s | %s |" % (
                sc, m["threads"], m["mode"], m["packet"], f(m["primary_mrays_per_s"]), m["us_per_primary_ray_shaded"],
                f(m["shadow_mrays_per_s"]), f(m["incoherent_mrays_per_s"]), f(m["fps_shaded_512"], 1),
                f(m["fps_shaded_1024"], 1)))
    print()
    print("### Packet speed-up over single rays (primary, our bench)\n")
    print("| scene | threads | single Mrays/s | best packet Mrays/s (mode) | speed-up | >= 3x |")
    print("|---|---|---|---|---|---|")
    for sc, d in own_docs:
        for th in sorted({m["threads"] for m in d["modes"]}):
            ms = [m for m in d["modes"] if m["threads"] == th]
            s = next((m for m in ms if m["mode"] == "single"), None)
            b = max((m for m in ms if m["mode"] != "single"), key=lambda m: m["primary_mrays_per_s"], default=None)
            if s and b:
                x = b["primary_mrays_per_s"] / s["primary_mrays_per_s"]
                print("| %s | %d | %s | %s (%s) | %.2fx | %s |" % (sc, th, f(s["primary_mrays_per_s"]),
                                                                  f(b["primary_mrays_per_s"]), b["mode"], x,
                                                                  "yes" if x >= 3 else "no"))
    print()
    print("### Memory\n")
    print("| scene | triangles kept | degenerate dropped | peak RSS MB | bytes/triangle | tree nodes | tree MB |"
          " build ms |")
    print("|---|---|---|---|---|---|---|---|")
    for sc, d in own_docs:
        print("| %s | %d | %d | %s | %.1f | %d | %.1f | %.0f |" % (
            sc, d["triangles"], d["degenerate_dropped"],
            f(d["peak_rss_bytes"] / 1e6 if d.get("peak_rss_bytes") else None, 1), d["bytes_per_triangle"],
            d["tree"]["nodes"], d["tree"]["memory_bytes"] / 1e6, d["build_ms"]))
    print()
    print("### Specialisation savings (ms per frame, forced flag minus default)\n")
    print("| scene | mode, threads | flag | applies | default ms | forced ms | saving ms | saving (of forced) | why |")
    print("|---|---|---|---|---|---|---|---|---|")
    for sc, d in own_docs:
        k = d.get("skipped")
        if not k:
            continue
        for fl in k["flags"]:
            print("| %s | %s, %d | %s | %s | %s | %s | %s | %s | %s |" % (
                sc, k["mode"], k["threads"], fl["flag"], "yes" if fl["applies"] else "no", f(fl["default_ms"]),
                f(fl["forced_ms"]), f(fl["saving_ms"]),
                "%.1f%%" % (100 * fl["saving_fraction"]) if fl["saving_fraction"] is not None else "-", fl["reason"]))
    print()


if __name__ == "__main__":
    main()
