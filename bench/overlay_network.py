#!/usr/bin/env python3
"""What a Docker network costs the cluster: the same master and workers on a bridge network,
on a Swarm overlay network (plain, and encrypted where the kernel can), and on the hosts' own
network, in alternated runs.

Each run starts one headless master and N workers as plain containers (`docker create`, the
token copied in with `docker cp`, so it is in no environment listing), renders a panning camera
(every frame differs: --compression, lz4 by default, and no unchanged-tile skipping) until the master has shown --frames
frames, and reads the master's stats: frames per second while frames flowed, wire bytes per
frame, and wire MB/s.

Networks (--networks, in the order given, repeated --pairs times):
  bridge     master and workers on the master's engine, a user-defined bridge network
             (what docker-compose.yml gives on one host)
  overlay    an attachable overlay network; the workers on --worker-engine (another swarm
             node: the traffic crosses nodes in VXLAN), or beside the master when unset
  encrypted  the same with `--opt encrypted` (IPsec ESP between nodes; refused, and reported,
             where the kernel has no ESP)
  host       no Docker network: the master publishes its port on its node, the workers use
             their node's network (`--network host`) and connect to --master-node-addr; the
             link itself, for comparison with the overlay across nodes

Run as root on a swarm manager after docker/build-images.sh (the worker engine gets the image
by `docker save | docker load` when it lacks it). To see the overlay's cost at a limited link,
cap the link between the nodes first (e.g. `tc qdisc add dev eth0 root tbf rate 100mbit
burst 64kb latency 50ms` on both nodes) and pass --link 100mbit for the table.

  python3 bench/overlay_network.py --scenes-dir ../shared/scenes --scene conference \\
      --size 512x512 --workers 3 --networks bridge,overlay,encrypted,host \\
      --worker-engine ssh://root@node2 --master-node-addr 192.168.1.10 --json target/overlay.json
  python3 bench/overlay_network.py --table target/overlay.json
"""
import argparse
import functools
import json
import os
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cluster_runs import (  # noqa: E402
    ROOT, keep_rows, manifest_cameras, pan_path, parse_args, result_options, run_dir, steady_wire_mb_s,
)

PREFIX = "rtrtov"


def sh(args, check=True, engine=None, **kw):
    cmd = list(args)
    if cmd[0] == "docker" and engine:
        cmd = ["docker", "-H", engine, *cmd[1:]]
    return subprocess.run(cmd, check=check, text=True, capture_output=True, **kw)


def ensure_image(a):
    if not a.worker_engine:
        return
    if sh(["docker", "image", "inspect", a.image], check=False, engine=a.worker_engine).returncode == 0:
        return
    print(f"loading {a.image} into {a.worker_engine}", file=sys.stderr)
    save = subprocess.Popen(["docker", "save", a.image], stdout=subprocess.PIPE)
    subprocess.run(["docker", "-H", a.worker_engine, "load"], stdin=save.stdout, check=True,
                   capture_output=True)
    save.wait()


def make_network(kind):
    """Creates the run's network, one name per kind (an overlay's removal reaches the other
    nodes late); returns None when the engine refuses it."""
    if kind == "host":
        return "host"
    net = f"{PREFIX}-{kind}"
    sh(["docker", "network", "rm", net], check=False)
    if kind == "bridge":
        sh(["docker", "network", "create", "--driver", "bridge", net])
        return net
    opts = ["--opt", "encrypted"] if kind == "encrypted" else []
    r = sh(["docker", "network", "create", "--driver", "overlay", "--attachable", *opts, net], check=False)
    return net if r.returncode == 0 else None


def container(a, engine, name, network, entry, args, token, mounts=(), ports=(), options=()):
    """Creates, gives the token file to, and starts one container; `options` go to
    `docker create` as they are (e.g. `--cpus=0.45`)."""
    cmd = ["docker", "create", "--name", name, "--network", network, "--entrypoint", entry, *options]
    for m in mounts:
        cmd += ["-v", m]
    for p in ports:
        cmd += ["-p", p]
    sh([*cmd, a.image, *args], engine=engine)
    sh(["docker", "cp", token, f"{name}:/tmp/token"], engine=engine)
    sh(["docker", "start", name], engine=engine)


def cleanup(a):
    for engine in {None, a.worker_engine}:
        names = sh(["docker", "ps", "-aq", "--filter", f"name={PREFIX}-"], check=False, engine=engine).stdout.split()
        if names:
            sh(["docker", "rm", "-f", *names], check=False, engine=engine)
    for kind in ("bridge", "overlay", "encrypted"):
        sh(["docker", "network", "rm", f"{PREFIX}-{kind}"], check=False)


def run_one(a, kind, camera):
    cleanup(a)
    net = make_network(kind)
    if net is None:
        why = sh(["docker", "network", "create", "--driver", "overlay", "--attachable", "--opt", "encrypted",
                  f"{PREFIX}-probe"], check=False)
        sh(["docker", "network", "rm", f"{PREFIX}-probe"], check=False)
        return {"network": kind, "error": (why.stderr or "refused").strip().splitlines()[-1]}
    width, height = map(int, a.size.split("x"))
    out_dir, token = run_dir("rtrtov-")
    spec = a.scene if ":" in a.scene else f"/scenes/scenes.toml:{a.scene}"
    camera_flags = ([f"--camera-path={pan_path(camera, a.frames, out_dir)}", "--path-fps=30"]
                    if camera else [])
    master_args = ["--listen=0.0.0.0:7878", "--token-file=/tmp/token", "--headless", f"--scene={spec}",
                   f"--width={width}", f"--height={height}", f"--frames={a.frames}",
                   "--stats-json=/out/stats.json", f"--compression={a.compression}", "--no-unchanged-tiles", *camera_flags]
    master = f"{PREFIX}-master"
    try:
        ports = ["7878:7878"] if kind == "host" else []
        container(a, None, master, "bridge" if kind == "host" else net, "rtrt-master", master_args, token,
                  mounts=[f"{a.scenes_dir}:/scenes:ro", f"{out_dir}:/out"], ports=ports)
        engine = a.worker_engine if kind in ("overlay", "encrypted", "host") else None
        addr = f"{a.master_node_addr}:7878" if kind == "host" else f"{master}:7878"
        for i in range(a.workers):
            container(a, engine, f"{PREFIX}-worker{i}", net, "rtrt-worker",
                      [f"--master={addr}", "--token-file=/tmp/token", f"--threads={a.threads}",
                       "--cache-dir=/tmp/cache", f"--name=w{i}"], token)
        if not joined(master, a.join_timeout):
            why = "no worker reached the master in %d s" % a.join_timeout
            if kind == "encrypted":
                why += " (the network was created, but no ESP traffic passes: a kernel without ESP?)"
            return {"network": kind, "error": why}
        r = sh(["timeout", str(a.timeout), "docker", "wait", master], check=False)
        log = sh(["docker", "logs", master], check=False)
        if r.returncode != 0 or r.stdout.strip() != "0":
            raise RuntimeError(f"master did not finish cleanly ({r.stdout.strip()}): {log.stderr[-2000:]}")
        with open(os.path.join(out_dir, "stats.json")) as f:
            st = json.load(f)
    finally:
        cleanup(a)
    per_frame = st["wire_bytes"] / max(st["frames"], 1)
    return {
        "network": kind,
        "scene": spec.split(":")[-1],
        "size": a.size,
        "workers": a.workers,
        "link": a.link,
        "compression": a.compression,
        "frames": st["frames"],
        "fps_mean": st["fps_mean"],
        "wire_bytes_per_frame": per_frame,
        "wire_mb_per_s": st["fps_mean"] * per_frame / 1e6,
        "wire_mb_per_s_log": steady_wire_mb_s(log.stderr + log.stdout),
        "lost_jobs": st.get("lost_jobs"),
    }


def joined(master, seconds):
    """Whether the master's once-a-second stats line counted a worker within `seconds`."""
    import re
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        log = sh(["docker", "logs", master], check=False)
        if re.search(r"\bworkers=[1-9]", log.stderr + log.stdout):
            return True
        if sh(["docker", "inspect", "-f", "{{.State.Running}}", master], check=False).stdout.strip() != "true":
            return True  # finished (or failed): the caller reads its status
        time.sleep(1)
    return False


def table(rows):
    """Markdown: per link, pixel encoding and network the median over its runs, and its ratio
    to the first network's of the same link and encoding."""
    groups, errors = {}, {}
    for r in rows:
        if "error" in r:
            errors[r["network"]] = r["error"]
        else:
            key = (r.get("link", "uncapped"), r.get("compression", "lz4"))
            groups.setdefault(key, {}).setdefault(r["network"], []).append(r)
    out = ["| link | pixels | network | runs | fps (median) | fps range | wire MB/s | wire KB/frame | fps vs first |",
           "|---|---|---|---|---|---|---|---|---|"]
    for (link, comp), by in groups.items():
        base = None
        for kind, rs in by.items():
            fps = [r["fps_mean"] for r in rs]
            med = statistics.median(fps)
            base = base or med
            mb = statistics.median(r["wire_mb_per_s"] for r in rs)
            kb = statistics.median(r["wire_bytes_per_frame"] for r in rs) / 1e3
            out.append(f"| {link} | {comp} | {kind} | {len(rs)} | {med:.1f} | {min(fps):.1f}-{max(fps):.1f} | "
                       f"{mb:.1f} | {kb:.0f} | {med / base:.2f}x |")
    for kind, why in errors.items():
        out.append(f"| | | {kind} | 0 | refused: {why} | | | | |")
    return "\n".join(out)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes-dir", default=os.path.join(ROOT, "scenes/assets"))
    p.add_argument("--scene", default="conference", help="manifest entry, or a spec with ':'")
    p.add_argument("--size", default="512x512")
    p.add_argument("--workers", type=int, default=3)
    p.add_argument("--threads", type=int, default=1, help="render threads per worker")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--networks", default="bridge,overlay,encrypted,host")
    p.add_argument("--compression", default="lz4", choices=["lz4", "none"])
    p.add_argument("--join-timeout", type=int, default=60, help="seconds for the first worker to join")
    p.add_argument("--pairs", type=int, default=2, help="rounds over all networks")
    p.add_argument("--worker-engine", help="DOCKER_HOST of another swarm node for the workers")
    p.add_argument("--master-node-addr", help="the master node's address, for --networks host")
    p.add_argument("--link", default="uncapped", help="label of the link between the nodes, for the table")
    p.add_argument("--image", default=os.environ.get("RTRT_IMAGE", "rtrt:local"))
    p.add_argument("--timeout", type=int, default=300)
    result_options(p)
    a = parse_args(p, table)
    kinds = a.networks.split(",")
    if "host" in kinds and not (a.master_node_addr and a.worker_engine):
        sys.exit("--networks host needs --worker-engine and --master-node-addr")
    camera = None if ":" in a.scene else manifest_cameras(a.scenes_dir).get(a.scene)
    ensure_image(a)
    refused = set()

    def on(kind):
        row = run_one(a, kind, camera)
        if "error" in row:
            refused.add(kind)  # not tried again
        return row

    runs = ((f"on {kind}", functools.partial(on, kind)) for _ in range(a.pairs) for kind in kinds if kind not in refused)
    rows = keep_rows(runs, a.json)
    print(table(rows))


if __name__ == "__main__":
    main()
