#!/usr/bin/env python3
"""Does the cluster keep the pace of its fast workers? Frame rates of N normal
workers alone against the same N plus one slowed worker, measured in pairs,
alternately, in one run.

Cases, for each scene and each N:
  duty   one more worker stopped 180 ms in every 200 ms (SIGSTOP/SIGCONT): a
         loaded, throttled or swapping host. Target: fps >= 0.95x alone.
  hold   one more worker stopped 8 s at a time and continued for 20 ms: it
         stays connected, returns a result now and then and sits on its
         jobs. Target: the per-second frame rate never stays below half of
         the alone rate for more than one second.
  alone  only the N normal workers (e.g. to count false stalls: the
         stderr line of each run gives its unanswered liveness probes and
         the share of tiles copied).

Every run starts a headless master on loopback (static camera, 512x512 by
default) and real rtrt-worker processes with --threads 1; the frame rate is
the mean of the master's once-a-second figures once every worker is ready
(the first second dropped). Usage, from the repository root, after
`cargo build --release -p rtrt-master -p rtrt-worker`:

  bench/slow_workers.py [--manifest ../shared/scenes/scenes.toml]
      [--scenes bunny,conference] [--n 1,2] [--pairs 2] [--seconds 6]
      [--cases duty,hold] [--json out.json]

Prints a markdown table; --json writes every run's figures.
"""
import argparse
import json
import os
import re
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

ANSI = re.compile(r"\x1b\[[0-9;]*m")
TOKEN = "slow-workers-bench-token-0123456789"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Master:
    """A headless master; its log is read on a thread."""

    def __init__(self, bin_, scene, size, port, stats_json):
        env = dict(os.environ, RTRT_TOKEN=TOKEN, RUST_LOG="info", NO_COLOR="1")
        self.p = subprocess.Popen(
            [bin_, "--headless", "--listen", f"127.0.0.1:{port}", "--scene", scene,
             "--width", str(size), "--height", str(size), "--static-camera", "--frames", "10000000",
             "--stats-json", stats_json],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        self.ready = 0
        self.fps = []  # (time, fps) of each once-a-second line
        self.holding = []
        self.lines = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stderr:
            line = ANSI.sub("", line)
            self.lines.append(line)
            if "worker ready" in line:
                self.ready += 1
            m = re.search(r" stats fps=([0-9.]+)", line)
            if m:
                self.fps.append((time.monotonic(), float(m.group(1))))
                h = re.search(r"holding_back=(\S+)", line)
                self.holding.append(h.group(1) if h else "-")

    def stop(self):
        self.p.send_signal(signal.SIGINT)
        try:
            self.p.wait(10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()


def worker(bin_, port, name):
    env = dict(os.environ, RTRT_TOKEN=TOKEN, NO_COLOR="1")
    return subprocess.Popen([bin_, "--master", f"127.0.0.1:{port}", "--threads", "1", "--name", name],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def cycle(p, stop_s, run_s, done):
    """Stops `p` for stop_s, continues it for run_s, until `done` is set."""
    while not done.is_set():
        os.kill(p.pid, signal.SIGSTOP)
        done.wait(stop_s)
        os.kill(p.pid, signal.SIGCONT)
        time.sleep(run_s)
    os.kill(p.pid, signal.SIGCONT)


def run(args, scene, n, case):
    """One run: n normal workers, plus one slowed worker unless case is 'alone'."""
    port = free_port()
    stats_json = os.path.join(tempfile.mkdtemp(prefix="rtrt-slow-"), "stats.json")
    m = Master(args.master_bin, scene, args.size, port, stats_json)
    time.sleep(0.3)
    procs = [worker(args.worker_bin, port, f"normal{i}") for i in range(n)]
    slow = None
    if case != "alone":
        slow = worker(args.worker_bin, port, "slow")
        procs.append(slow)
    deadline = time.monotonic() + 60
    while m.ready < len(procs):
        if time.monotonic() > deadline:
            raise SystemExit(f"workers not ready in time:\n{''.join(m.lines[-20:])}")
        time.sleep(0.05)
    done = threading.Event()
    if slow is not None:
        stop_s, run_s = (0.18, 0.02) if case == "duty" else (8.0, 0.02)
        threading.Thread(target=cycle, args=(slow, stop_s, run_s, done), daemon=True).start()
    t0 = time.monotonic()
    time.sleep(args.seconds + 1.2)
    done.set()
    time.sleep(0.05)
    m.stop()
    for p in procs:
        p.kill()
        p.wait()
    # The first second after the start is dropped: windows are still growing.
    fps = [f for t, f in m.fps if t > t0 + 1.0]
    holding = [h for (t, _), h in zip(m.fps, m.holding) if t > t0 + 1.0]
    if not fps:
        raise SystemExit(f"no frame-rate lines:\n{''.join(m.lines[-20:])}")
    faults = {}
    try:
        with open(stats_json) as f:
            st = json.load(f)
        # Unanswered liveness probes and the speculative copies they cause, over the whole run.
        faults = {k: st.get(k) for k in ("tiles", "stalls", "duplicates_sent", "copies_won", "copies_lost")}
        faults["stalls_per_worker"] = {w["name"]: w.get("stalls") for w in st.get("workers", [])}
    except (OSError, ValueError):
        pass
    shutil.rmtree(os.path.dirname(stats_json), ignore_errors=True)
    return {"scene": scene, "n": n, "case": case, "fps_per_s": fps, "fps": statistics.mean(fps),
            "holding_back": holding, "seconds": time.monotonic() - t0, **faults}


def longest_low(fps, limit):
    """Longest run of consecutive per-second figures below `limit`, seconds."""
    best = cur = 0
    for f in fps:
        cur = cur + 1 if f < limit else 0
        best = max(best, cur)
    return best


def parser(doc):
    """The command line of a loopback cluster script: its doc, and the two binaries it starts."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    target = os.environ.get("CARGO_TARGET_DIR", "target")
    ap.add_argument("--master-bin", default=f"{target}/release/rtrt-master")
    ap.add_argument("--worker-bin", default=f"{target}/release/rtrt-worker")
    return ap


def main():
    ap = parser(__doc__)
    ap.add_argument("--manifest", default="../shared/scenes/scenes.toml")
    ap.add_argument("--scenes", default="bunny,conference")
    ap.add_argument("--n", default="1,2")
    ap.add_argument("--cases", default="duty,hold")
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--json")
    args = ap.parse_args()
    runs = []
    rows = []
    for scene_name in args.scenes.split(","):
        scene = f"{args.manifest}:{scene_name}"
        for n in [int(x) for x in args.n.split(",")]:
            for case in args.cases.split(","):
                alone, slowed = [], []
                for i in range(args.pairs):
                    # Alternate which of the pair goes first ("alone": the N workers only).
                    order = ["alone", case] if i % 2 == 0 else [case, "alone"]
                    if case == "alone":
                        order = ["alone"]
                    for c in order:
                        r = run(args, scene, n, c)
                        runs.append(r)
                        (alone if c == "alone" else slowed).append(r)
                        copied = (r.get("duplicates_sent") or 0) / max(r.get("tiles") or 1, 1)
                        print(f"[slow_workers] {scene_name} n={n} {c}: {r['fps']:.1f} fps, {r.get('stalls')} stalls "
                              f"{r.get('stalls_per_worker')}, {copied:.1%} of tiles copied "
                              f"(won {r.get('copies_won')}, lost {r.get('copies_lost')})", file=sys.stderr)
                a = statistics.mean(r["fps"] for r in alone)
                if not slowed:
                    continue
                s = statistics.mean(r["fps"] for r in slowed)
                low = max(longest_low(r["fps_per_s"], a / 2) for r in slowed)
                rows.append((scene_name, n, case, a, s, s / a, low))
    print("| scene | N | slowed worker | N alone fps | N + slowed fps | ratio | longest run below half (s) |")
    print("|---|---|---|---|---|---|---|")
    for scene_name, n, case, a, s, ratio, low in rows:
        what = "10 % duty" if case == "duty" else "holds its jobs"
        print(f"| {scene_name} | {n} | {what} | {a:.1f} | {s:.1f} | {ratio:.2f} | {low} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"runs": runs, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
