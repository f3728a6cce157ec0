#!/usr/bin/env python3
"""Churn soak: a headless master renders --frames frames while its workers are killed,
restarted, stopped and continued at random every few seconds. Passes when every frame arrived
(the master stops only at the count), the master's tile verification found no wrong pixels,
and the master's resident memory at the end is within 10 % of its value after the first 500
frames. A benchmark, not a test: 10,000 frames take several minutes.

The camera is the headless default (it moves, so every frame differs) and --verify re-renders
one accepted tile in --verify-every on a second worker and compares pixel hashes: a tile of
the wrong frame or a torn one shows as a mismatch. Run from the repository root after
`cargo build --release -p rtrt-master -p rtrt-worker`:

  bench/churn_soak.py --scene ../shared/scenes/scenes.toml:bunny --frames 10000 --workers 4
"""
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from slow_workers import ANSI, TOKEN, free_port, parser, worker  # noqa: E402


def rss_kb(pid):
    """The process's resident set in KiB, or None once it has gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        pass
    return None


def main():
    ap = parser(__doc__)
    ap.add_argument("--scene", default="builtin:default")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=4)
    ap.add_argument("--every", type=float, default=3.0, help="mean seconds between faults")
    ap.add_argument("--verify-every", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    out = tempfile.mkdtemp(prefix="rtrt-soak-")
    stats_path = os.path.join(out, "stats.json")
    port = free_port()
    env = dict(os.environ, RTRT_TOKEN=TOKEN, RUST_LOG="info", NO_COLOR="1")
    master = subprocess.Popen(
        [a.master_bin, "--headless", "--listen", f"127.0.0.1:{port}", "--scene", a.scene,
         "--width", str(a.size), "--height", str(a.size), "--frames", str(a.frames),
         "--verify", "--verify-every", str(a.verify_every), "--stats-json", stats_path],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    frames = [0]
    errors = []

    def read():
        for line in master.stderr:
            line = ANSI.sub("", line)
            m = re.search(r" frames=(\d+)", line)
            if m:
                frames[0] = int(m.group(1))
            if " ERROR " in line or "mismatch" in line:
                errors.append(line.strip())

    threading.Thread(target=read, daemon=True).start()
    time.sleep(0.3)
    procs = {i: worker(a.worker_bin, port, f"w{i}") for i in range(a.workers)}
    faults = {"kill": 0, "restart": 0, "stop": 0}
    rss_500 = rss_last = None
    t0 = time.monotonic()
    next_fault = t0 + rng.expovariate(1 / a.every)
    stopped = {}  # worker -> time to continue it
    while master.poll() is None:
        now = time.monotonic()
        rss = rss_kb(master.pid)
        if rss is not None and frames[0] >= 500:
            rss_500 = rss_500 or rss
            rss_last = rss
        for i, until in list(stopped.items()):
            if now >= until:
                os.kill(procs[i].pid, signal.SIGCONT)
                del stopped[i]
        if now >= next_fault:
            i = rng.randrange(a.workers)
            what = rng.choice(["kill", "restart", "stop"])
            if i in stopped:
                os.kill(procs[i].pid, signal.SIGCONT)
                del stopped[i]
            if what == "stop":
                os.kill(procs[i].pid, signal.SIGSTOP)
                stopped[i] = now + rng.uniform(0.5, 4.0)
            else:
                procs[i].send_signal(signal.SIGKILL if what == "kill" else signal.SIGTERM)
                procs[i].wait()
                if what == "kill":
                    time.sleep(rng.uniform(0.2, 2.0))
                procs[i] = worker(a.worker_bin, port, f"w{i}")
            faults[what] += 1
            next_fault = now + rng.expovariate(1 / a.every)
        time.sleep(0.05)
    seconds = time.monotonic() - t0
    for p in procs.values():
        try:
            os.kill(p.pid, signal.SIGCONT)
        except ProcessLookupError:
            pass
        p.kill()
        p.wait()
    status = master.wait()
    with open(stats_path) as f:
        st = json.load(f)
    result = {
        "scene": a.scene, "size": a.size, "frames_requested": a.frames, "frames": st["frames"],
        "exit_status": status, "seconds": seconds, "faults": faults,
        "verify_checked": st["verify_checked"], "verify_mismatches": st["verify_mismatches"],
        "lost_jobs": st["lost_jobs"], "reconnects": st["reconnects"],
        "rss_kb_after_500": rss_500, "rss_kb_end": rss_last,
        "rss_end_over_500": rss_last / rss_500 if rss_500 and rss_last else None, "errors": errors[:10],
    }
    print(json.dumps(result, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)
    ok = (status == 0 and st["frames"] == a.frames and st["verify_mismatches"] == 0
          and result["rss_end_over_500"] is not None and result["rss_end_over_500"] <= 1.10)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
