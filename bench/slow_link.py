#!/usr/bin/env python3
"""Does a worker behind a slow link cost only itself? The container cluster with N fast workers
alone against the same N plus one worker whose link is capped (10 Mbit/s by default), measured
alternately in one run.

Each run starts a headless master and one-thread workers as containers of the `rtrt:local`
image on one bridge network; every worker's link is capped with docker/shape-link.sh (the fast
ones at --fast-link, the slow one at --slow-link) before it connects, so it also fetches the
scene through its link. The camera pans (every frame differs), pixels are lz4. fps is the
master's once-a-second rate after every worker is ready (on one shared machine the slow worker's
scene build takes CPU from the others, which separate hosts would not see). Target: with the
slow worker, at least 0.95x alone.

Without --worker-cpus all workers share the machine's cores, so the slow worker's renders take CPU
from the fast ones and the fast workers' own scheduling delays (several render processes per
core) hide what the link adds. With --worker-cpus each worker is capped as if it had a host of its
own (the CPU quota throttles in 100 ms periods, so compare only runs of one setting).
--slow-link 1gbit is the control: a fourth worker whose link is not slow.

Run as root on the Docker host after docker/build-images.sh:

  python3 bench/slow_link.py --scenes-dir ../shared/scenes --scenes bunny,conference \\
      --fast 3 --pairs 3 --json target/slow-link.json
  python3 bench/slow_link.py --table target/slow-link.json
"""
import argparse
import functools
import json
import os
import re
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cluster_runs import ROOT, keep_rows, manifest_cameras, pan_path, parse_args, result_options, run_dir  # noqa: E402
from overlay_network import PREFIX, cleanup, container, make_network, sh  # noqa: E402


def shape(name, rate):
    sh([os.path.join(ROOT, "docker/shape-link.sh"), name, rate])


def run_one(a, scene, camera, with_slow):
    cleanup(a)
    net = make_network("bridge")
    out_dir, token = run_dir("rtrtsl-")
    width, height = map(int, a.size.split("x"))
    spec = f"/scenes/scenes.toml:{scene}"
    path = [f"--camera-path={pan_path(camera, a.frames, out_dir)}", "--path-fps=30"] if camera else []
    master = f"{PREFIX}-master"
    try:
        container(a, None, master, net, "rtrt-master",
                  ["--listen=0.0.0.0:7878", "--token-file=/tmp/token", "--headless", f"--scene={spec}",
                   f"--width={width}", f"--height={height}", f"--frames={a.frames}",
                   "--stats-json=/out/stats.json", "--compression=lz4", "--no-unchanged-tiles", *path, *a.master_arg],
                  token, mounts=[f"{a.scenes_dir}:/scenes:ro", f"{out_dir}:/out"])
        workers = [(f"{PREFIX}-worker{i}", a.fast_link) for i in range(a.fast)]
        if with_slow:
            workers.append((f"{PREFIX}-slow", a.slow_link))
        for name, link in workers:
            # Created, capped, then started: `container` starts it, so cap right after; the
            # worker's first bytes (handshake, scene) already go through the cap's queue.
            container(a, None, name, net, "rtrt-worker",
                      [f"--master={master}:7878", "--token-file=/tmp/token", "--threads=1",
                       "--cache-dir=/tmp/cache", f"--name={name.removeprefix(PREFIX + '-')}"], token,
                      options=[f"--cpus={a.worker_cpus}"] if a.worker_cpus else ())
            shape(name, link)
        r = sh(["timeout", str(a.timeout), "docker", "wait", master], check=False)
        if r.stdout.strip() != "0":
            log = sh(["docker", "logs", master], check=False)
            raise RuntimeError(f"master did not finish cleanly: {log.stderr[-1500:]}")
        with open(os.path.join(out_dir, "stats.json")) as f:
            st = json.load(f)
        log = sh(["docker", "logs", master], check=False)
        steady = steady_fps(log.stderr + log.stdout, len(workers))
    finally:
        cleanup(a)
    slow = next((w for w in st.get("workers", []) if w.get("name") == "slow"), None)
    return {
        "scene": scene,
        "size": a.size,
        "fast": a.fast,
        "slow_link": a.slow_link if with_slow else None,
        "worker_cpus": a.worker_cpus,
        "frames": st["frames"],
        "fps_mean": st["fps_mean"],
        "fps_steady": steady,
        "slow_tiles": slow and slow.get("tiles"),
        "tiles": st.get("tiles"),
    }


def steady_fps(log, workers):
    """Mean of the master's once-a-second fps after the last of `workers` said it was ready
    (its scene loaded and its tree built: on a shared machine that build takes CPU from the
    others), the first such second dropped. None when fewer than three seconds remain."""
    lines = log.splitlines()
    ready = [i for i, line in enumerate(lines) if "worker ready" in line]
    if len(ready) < workers:
        return None
    fps = [float(m.group(1)) for line in lines[ready[workers - 1]:]
           if (m := re.search(r" stats fps=([0-9.]+)", line))][1:]
    return statistics.mean(fps) if len(fps) >= 3 else None


def table(rows):
    """fps is the steady rate once every worker is ready (fps_mean over the whole run, the slow
    worker's loading included, in brackets)."""
    out = ["| scene | workers | CPUs per worker | alone fps | with the slow worker fps | ratio (whole runs) "
           "| slow worker's tiles |",
           "|---|---|---|---|---|---|---|"]
    keys = []
    for r in rows:
        k = (r["scene"], r["fast"], r.get("worker_cpus"))
        if k not in keys:
            keys.append(k)
    for scene, fast, cpus in keys:
        mine = [r for r in rows if (r["scene"], r["fast"], r.get("worker_cpus")) == (scene, fast, cpus)
                and r.get("fps_steady")]
        alone = [r for r in mine if not r["slow_link"]]
        slow = [r for r in mine if r["slow_link"]]
        if not alone or not slow:
            continue
        ratio = statistics.mean(r["fps_steady"] for r in slow) / statistics.mean(r["fps_steady"] for r in alone)
        whole = statistics.mean(r["fps_mean"] for r in slow) / statistics.mean(r["fps_mean"] for r in alone)
        share = [f"{r['slow_tiles']}/{r['tiles']}" for r in slow if r.get("slow_tiles") is not None]
        out.append(f"| {scene} | {fast} (+1 at {slow[0]['slow_link']}) | {cpus or 'shared'} | "
                   f"{' '.join(format(r['fps_steady'], '.1f') for r in alone)} | "
                   f"{' '.join(format(r['fps_steady'], '.1f') for r in slow)} | "
                   f"**{ratio:.2f}x** ({whole:.2f}x) | {' '.join(share) or '-'} |")
    return "\n".join(out)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes-dir", required=False, default=os.path.join(ROOT, "../shared/scenes"))
    p.add_argument("--scenes", default="bunny,conference")
    p.add_argument("--size", default="512x512")
    p.add_argument("--fast", type=int, default=3)
    p.add_argument("--fast-link", default="1gbit")
    p.add_argument("--slow-link", default="10mbit")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--pairs", type=int, default=3)
    p.add_argument("--image", default=os.environ.get("RTRT_IMAGE", "rtrt:local"))
    p.add_argument("--timeout", type=int, default=600)
    p.add_argument("--master-arg", action="append", default=[],
                   help="one more option for the master (repeatable), e.g. --master-arg=--pipeline=3")
    p.add_argument("--worker-cpus", type=float, default=None,
                   help="cap each worker container at this many CPUs (docker --cpus), as if each had a host "
                        "of its own: the slow worker then brings its own CPU instead of taking the fast "
                        "workers'. The quota throttles in 100 ms periods, which a real host does not. Keep "
                        "the sum under the machine's cores, leaving room for the master")
    result_options(p)
    a = parse_args(p, table)
    a.worker_engine = None  # for overlay_network.cleanup: one engine here
    cameras = manifest_cameras(a.scenes_dir)
    runs = ((scene, functools.partial(run_one, a, scene, cameras.get(scene), with_slow))
            for scene in a.scenes.split(",") for _ in range(a.pairs) for with_slow in (False, True))
    rows = keep_rows(runs, a.json)
    print(table(rows))


if __name__ == "__main__":
    main()
