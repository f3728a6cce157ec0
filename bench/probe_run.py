#!/usr/bin/env python3
"""Run one benchmark command on a shared machine the way the peer harness does: wait (up to
--wait-idle s) until other processes leave the CPUs, run it, measure how many CPUs other processes
kept busy meanwhile (/proc/stat minus the command's own CPU time), and run it once more when that
exceeds --busy-threshold, keeping the less disturbed run's output.

Usage: python3 bench/probe_run.py [--wait-idle S] [--busy-threshold C] [--retry N] --out FILE
           --log PROBE_LOG --name NAME -- COMMAND...
COMMAND must write FILE (e.g. `rtrt-worker bench ... --json FILE`); the kept run's FILE stays and a line
`NAME wall_s other_cpus waited_s attempt` is appended to PROBE_LOG.
"""
import argparse
import os
import shutil
import subprocess
import sys
import time


def cpu_busy():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + (v[4] if len(v) > 4 else 0)
    return (sum(v[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def wait_idle(limit):
    t0 = time.time()
    while True:
        b0, w0 = cpu_busy(), time.time()
        time.sleep(1.0)
        busy = (cpu_busy() - b0) / (time.time() - w0)
        if busy < 0.15 or time.time() - t0 >= limit:
            return busy, time.time() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--wait-idle", type=float, default=60)
    ap.add_argument("--busy-threshold", type=float, default=0.25)
    ap.add_argument("--retry", type=int, default=1)
    ap.add_argument("--out", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--name", required=True)
    ap.add_argument("cmd", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    cmd = a.cmd[1:] if a.cmd and a.cmd[0] == "--" else a.cmd
    best = None
    for attempt in range(1, a.retry + 2):
        _, waited = wait_idle(a.wait_idle)
        b0, w0 = cpu_busy(), time.time()
        p = subprocess.Popen(cmd)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.time() - w0
        own = ru.ru_utime + ru.ru_stime
        other = max(0.0, (cpu_busy() - b0 - own) / wall)
        if os.waitstatus_to_exitcode(status) != 0:
            sys.exit("command failed: %s" % " ".join(cmd))
        print("[probe_run] %s attempt %d: %.0f s, other CPUs %.2f, waited %.0f s" % (a.name, attempt, wall, other,
                                                                                   waited), file=sys.stderr)
        if best is None or other < best[1]:
            best = (attempt, other, wall, waited)
            shutil.copyfile(a.out, a.out + ".kept")
        if other <= a.busy_threshold:
            break
    shutil.move(a.out + ".kept", a.out)
    with open(a.log, "a") as f:
        f.write("%s %.1f %.2f %.0f %d\n" % (a.name, best[2], best[1], best[3], best[0]))


if __name__ == "__main__":
    main()
