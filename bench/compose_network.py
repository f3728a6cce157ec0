#!/usr/bin/env python3
"""Network-bound frame rates of the container cluster (the paper's Table 5, measured).

For each scene, image size, worker count, link cap and pixel encoding this brings up the
docker-compose cluster (one master, N workers), caps the master's link with
docker/shape-link.sh, renders headless until the master exits, and records what the master
measured: frames per second, wire bytes per frame, wire MB/s while frames were flowing, and
the link bound (link bytes/s divided by wire bytes per frame).

Encodings:
  raw        --compression none --no-unchanged-tiles, a panning camera: the eye stays at the
             scene's, the view swings +-8 degrees (every frame differs, and an interior view
             such as the conference room stays inside, which an orbit would leave)
  lz4        --compression lz4  --no-unchanged-tiles, the same pan
  unchanged  --compression lz4, static camera: tiles equal to the last sent cost no pixel bytes

Run on the Docker host as root (tc and nsenter), after docker/build-images.sh:
  python3 bench/compose_network.py --scenes-dir ../shared/scenes \\
      --scenes conference,bunny,sponza --sizes 640x480,512x512,1024x1024 \\
      --workers 1,2,3,4 --links 100mbit,1gbit --json target/network.json
  ... --delays 0,5,20        # also with 5 and 20 ms added each way (rtrt-relay)
  python3 bench/compose_network.py --table target/network.json     # Markdown table only
"""
import argparse
import functools
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cluster_runs import (  # noqa: E402
    PATH_FPS, ROOT, keep_rows, manifest_cameras, pan_path, parse_args, result_options, run_dir, steady_wire_mb_s,
)

PROJECT = "rtrtnet"
LINK_BITS = {"100mbit": 100e6, "1gbit": 1e9, "10mbit": 10e6, "off": None}
ENCODINGS = {
    "raw": (["--compression=none", "--no-unchanged-tiles"], False),
    "lz4": (["--compression=lz4", "--no-unchanged-tiles"], False),
    "unchanged": (["--compression=lz4"], True),
}


def sh(args, check=True, **kw):
    return subprocess.run(args, check=check, text=True, capture_output=True, cwd=ROOT, **kw)


def compose(env, override, *args, check=True):
    cmd = ["docker-compose", "-p", PROJECT, "-f", "docker-compose.yml", "-f", override, *args]
    return sh(cmd, check=check, env=env)


def override_file(scene, width, height, frames, enc, threads, camera_flags, master_addr):
    flags, static = ENCODINGS[enc]
    cmd = [
        "--listen=0.0.0.0:7878",
        "--token-file=/run/secrets/rtrt_token",
        "--headless",
        f"--scene={scene}",
        f"--width={width}",
        f"--height={height}",
        f"--frames={frames}",
        "--stats-json=/out/stats.json",
        *flags,
    ]
    cmd += ["--static-camera"] if static else camera_flags
    worker = [f"--master={master_addr}", "--token-file=/run/secrets/rtrt_token", f"--threads={threads}",
              "--scenes-dir=/scenes", "--cache-dir=/cache"]
    text = "services:\n  master:\n    command: %s\n  worker:\n    command: %s\n" % (
        json.dumps(cmd),
        json.dumps(worker),
    )
    f = tempfile.NamedTemporaryFile("w", suffix=".yml", delete=False, dir=os.path.join(ROOT, "target"))
    f.write(text)
    f.close()
    return f.name


def run_one(a, scene, size, workers, link, enc, delay_ms=0.0):
    width, height = map(int, size.split("x"))
    frames = a.frames_for(size, link, enc)
    out_dir, token = run_dir("rtrtnet-")
    env = dict(os.environ, RTRT_TOKEN_FILE=token, RTRT_SCENES_DIR=a.scenes_dir, RTRT_OUT_DIR=out_dir,
               RTRT_DELAY_MS=str(delay_ms))
    # Added latency: workers reach the master through rtrt-relay (each way delay_ms).
    relay = delay_ms > 0
    camera = a.cameras.get(scene)
    camera_flags = [f"--camera-path={pan_path(camera, frames, out_dir)}", f"--path-fps={PATH_FPS}"] if camera else []
    override = override_file(scene, width, height, frames, enc, a.threads, camera_flags,
                             "relay:7878" if relay else "master:7878")
    profile = ["--profile", "relay"] if relay else []
    try:
        compose(env, override, *profile, "up", "-d", "master", *(["relay"] if relay else []))
        master = compose(env, override, "ps", "-q", "master").stdout.strip()
        if LINK_BITS[link] is not None:
            sh([os.path.join(ROOT, "docker/shape-link.sh"), master, link])
        compose(env, override, "up", "-d", "--no-recreate", "--scale", f"worker={workers}", "worker")
        sh(["timeout", str(a.timeout), "docker", "wait", master])
        log = sh(["docker", "logs", master]).stderr + sh(["docker", "logs", master]).stdout
        with open(os.path.join(out_dir, "stats.json")) as f:
            st = json.load(f)
    finally:
        compose(env, override, *profile, "down", "-v", "--remove-orphans", check=False)
        os.unlink(override)
    per_frame = st["wire_bytes"] / max(st["frames"], 1)
    bits = LINK_BITS[link]
    bound = bits / 8 / per_frame if bits else None
    steady = steady_wire_mb_s(log)
    row = {
        "scene": scene.split(":")[-1],
        "size": size,
        "workers": workers,
        "link": link,
        "encoding": enc,
        "delay_ms": delay_ms,
        "frames": st["frames"],
        "fps": st["fps_median"],
        "fps_mean": st["fps_mean"],
        "duplicates_sent": st.get("duplicates_sent"),
        "lost_jobs": st.get("lost_jobs"),
        "wire_bytes_per_frame": per_frame,
        "raw_bytes_per_frame": st["raw_bytes"] / max(st["frames"], 1),
        "compression_ratio": st["compression_ratio"],
        "wire_mb_per_s": steady,
        "link_share": steady * 1e6 * 8 / bits if bits and steady else None,
        "bound_fps": bound,
        # Frames over time against a bound from the mean bytes per frame: the
        # consistent pair (a median of per-frame rates is not, when frames
        # arrive unevenly).
        "fps_over_bound": st["fps_mean"] / bound if bound else None,
    }
    return row


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def table(rows):
    """Markdown. "fps" is the master's fps_mean (frames over time; older rows without it: the
    median), "wire MB/s" that times its wire bytes per frame (the rate while frames flow; the
    once-a-second log figure is in the JSON as wire_mb_per_s)."""
    for r in rows:
        r["fps_shown"] = r.get("fps_mean", r["fps"])
        r["wire_mb_per_s"] = r["fps_shown"] * r["wire_bytes_per_frame"] / 1e6
        bits = LINK_BITS.get(r["link"])
        r["link_share"] = r["wire_mb_per_s"] * 8e6 / bits if bits else None
    out = [
        "| scene | size | workers | link | delay ms | pixels | fps | wire KB/frame | ratio | wire MB/s | link used | bound fps | fps / bound |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            "| %s | %s | %d | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |"
            % (
                r["scene"],
                r["size"],
                r["workers"],
                r["link"],
                fmt(r.get("delay_ms", 0.0), "g"),
                r["encoding"],
                fmt(r["fps_shown"], ".1f"),
                fmt(r["wire_bytes_per_frame"] / 1e3, ".0f"),
                fmt(r["compression_ratio"], ".2f"),
                fmt(r["wire_mb_per_s"], ".3g"),
                fmt(r["link_share"] and r["link_share"] * 100, ".0f") + ("%" if r["link_share"] else ""),
                fmt(r["bound_fps"], ".1f"),
                fmt(r["fps_over_bound"], ".2f"),
            )
        )
    return "\n".join(out)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes-dir", default=os.path.join(ROOT, "scenes/assets"))
    p.add_argument("--scenes", default="conference,bunny,sponza",
                   help="manifest entries of SCENES_DIR/scenes.toml, or specs with ':' (builtin:default)")
    p.add_argument("--sizes", default="640x480,512x512,1024x1024")
    p.add_argument("--workers", default="1,2,3,4")
    p.add_argument("--links", default="100mbit,1gbit")
    p.add_argument("--encodings", default="raw,lz4,unchanged")
    p.add_argument("--delays", default="0", help="added latency each way, ms (through rtrt-relay)")
    p.add_argument("--threads", type=int, default=1, help="render threads per worker container")
    p.add_argument("--seconds", type=float, default=6.0, help="rough length of each run")
    p.add_argument("--timeout", type=int, default=300)
    result_options(p)
    a = parse_args(p, table)

    def frames_for(size, link, enc):
        # Enough frames for about `seconds` of steady state: the raw link bound at a capped
        # link, a generous compute estimate otherwise (the master stops at the count).
        w, h = map(int, size.split("x"))
        bits = LINK_BITS[link]
        fps = 40.0 * (512 * 512) / (w * h)
        if bits and enc == "raw":
            fps = min(fps, bits / 8 / (w * h * 3))
        return max(10, int(fps * a.seconds))

    a.frames_for = frames_for
    # Scene cameras, for the panning path (builtins without one orbit instead).
    a.cameras = {f"/scenes/scenes.toml:{name}": c for name, c in manifest_cameras(a.scenes_dir).items()}

    def runs():
        for scene in a.scenes.split(","):
            spec = scene if ":" in scene else f"/scenes/scenes.toml:{scene}"
            for size in a.sizes.split(","):
                for workers in map(int, a.workers.split(",")):
                    for link in a.links.split(","):
                        for enc, delay in [(e, float(d)) for d in a.delays.split(",") for e in a.encodings.split(",")]:
                            label = f"{spec} {size} {workers} {link} {enc} {delay:g} ms"
                            yield label, functools.partial(run_one, a, spec, size, workers, link, enc, delay)

    rows = keep_rows(runs(), a.json)
    print(table(rows))


if __name__ == "__main__":
    main()
