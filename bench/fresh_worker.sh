#!/usr/bin/env bash
# How long a fresh worker (empty scene and tree caches) takes to deliver its
# first frame over a capped link: the master's scene upload, the worker's
# load and build (or the built scene's transfer and read), one frame. A
# headless master in one network namespace,
# one worker in another, joined by a veth pair capped by `tc tbf` both ways
# (as docker/shape-link.sh). Runs alternate between the arms below, so a
# drift of the machine favours neither. Needs root and the release binaries:
#
#   cargo build --release -p rtrt-master -p rtrt-worker
#   sudo bench/fresh_worker.sh [options] > fresh.jsonl
#
# Options (defaults in brackets):
#   --scene SPEC       [../shared/scenes/scenes.toml:dragon]
#   --rate RATE        [100mbit]  tc rate of each direction
#   --runs N           [3]        runs per arm
#   --threads N        [1]        the worker's --threads
#   --arms LIST        [lz4,tree] comma-separated; an arm is the master's
#                                 --compression (scene files and tiles: lz4
#                                 or none) with --no-tree-cache, or `tree`:
#                                 lz4 and a tree cache holding the scene as
#                                 `rtrt-worker render` built it beforehand,
#                                 which the master sends instead of the files
#   --bin DIR          [target/release]
#
# Prints one JSON object per run (arm, run, seconds; sent: `files` or `tree`,
# upload_mb and upload_s: what the master sent, as it sent it; build_s: as
# the worker reported, 0 for a tree sent)
# and a summary per arm on stderr. 64x64 pixels: the frame itself is noise.
set -euo pipefail
cd "$(dirname "$0")/.."

scene=../shared/scenes/scenes.toml:dragon rate=100mbit runs=3 threads=1 arms=lz4,tree bin=target/release
while [ $# -gt 0 ]; do
    case "$1" in
        --scene) scene="$2" ;;
        --rate) rate="$2" ;;
        --runs) runs="$2" ;;
        --threads) threads="$2" ;;
        --arms) arms="$2" ;;
        --bin) bin="$2" ;;
        *) sed -n '2,28p' "$0" >&2; exit 2 ;;
    esac
    shift 2
done
. bench/netns_link.sh
netns_preflight fresh_worker "$bin"

ns_m=rtrt-fresh-m ns_w=rtrt-fresh-w addr_m=10.232.0.1 addr_w=10.232.0.2 port=7878
work="$(mktemp -d)"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    netns_unlink "$ns_m" "$ns_w"
    rm -rf "$work"
}
trap cleanup EXIT
netns_link "$ns_m" "$ns_w" rtrt-fm rtrt-fw "$addr_m" "$addr_w" "$rate"

head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > "$work/token"
chmod 600 "$work/token"
# The master's tree cache for the `tree` arm: the scene as this worker build
# builds it, written once before the runs.
case ",$arms," in
    *,tree,*) "$worker_bin" render --scene "$scene" --width 16 --height 16 --out "$work/tree.png" \
        --tree-cache "$work/trees" > /dev/null ;;
esac

run() { # run ARM RUN: prints its JSON line
    local arm="$1" n="$2" how
    rm -rf "$work/cache" "$work/stats.json"
    case "$arm" in
        tree) how=(--compression lz4 --tree-cache "$work/trees") ;;
        *) how=(--compression "$arm" --no-tree-cache) ;;
    esac
    ip netns exec "$ns_m" "$master_bin" --headless --listen "$addr_m:$port" --scene "$scene" \
        --width 64 --height 64 --frames 1 "${how[@]}" --token-file "$work/token" \
        --stats-json "$work/stats.json" > /dev/null 2> "$work/master.log" &
    local mpid=$!
    pids+=("$mpid")
    # The clock starts once the master has its scene and listens.
    for _ in $(seq 1 600); do
        grep -q 'listening for workers' "$work/master.log" && break
        sleep 0.05
    done
    local t0
    t0=$(date +%s.%N)
    XDG_CACHE_HOME="$work/cache" ip netns exec "$ns_w" "$worker_bin" --master "$addr_m:$port" \
        --threads "$threads" --token-file "$work/token" --retry-for 30 > /dev/null 2> "$work/worker.log" &
    local wpid=$!
    pids+=("$wpid")
    if ! wait "$mpid"; then
        echo "fresh_worker: the master failed:" >&2
        tail -5 "$work/master.log" >&2
        exit 1
    fi
    local t1
    t1=$(date +%s.%N)
    wait "$wpid" 2>/dev/null || true
    python3 - "$work/master.log" "$arm" "$n" "$t0" "$t1" <<'EOF'
import json, re, sys
log = open(sys.argv[1]).read()
sent = re.search(r"scene (files|tree) sent.*?wire_bytes=(\d+).*?ms=(\d+)", log)
ready = re.search(r"worker ready.*?build_ms=(\d+)", log)
print(json.dumps({"arm": sys.argv[2], "run": int(sys.argv[3]),
                  "seconds": round(float(sys.argv[5]) - float(sys.argv[4]), 3),
                  "sent": sent.group(1) if sent else None,
                  "upload_mb": round(int(sent.group(2)) / 1e6, 2) if sent else None,
                  "upload_s": round(int(sent.group(3)) / 1e3, 2) if sent else None,
                  "build_s": round(int(ready.group(1)) / 1e3, 2) if ready else None}))
EOF
}

IFS=, read -r -a arm_list <<< "$arms"
for n in $(seq 1 "$runs"); do
    # Alternate the order of the arms from run to run.
    if [ $((n % 2)) = 1 ]; then order=("${arm_list[@]}"); else order=($(printf '%s\n' "${arm_list[@]}" | tac)); fi
    for arm in "${order[@]}"; do run "$arm" "$n" | tee -a "$work/runs.jsonl"; done
done
python3 - "$work/runs.jsonl" <<'EOF' >&2
import json, statistics, sys
runs = [json.loads(l) for l in open(sys.argv[1])]
for arm in dict.fromkeys(r["arm"] for r in runs):
    s = [r["seconds"] for r in runs if r["arm"] == arm]
    print(f"{arm:6} first frame after {' '.join(f'{x:.2f}' for x in s)} s  median {statistics.median(s):.2f} s")
EOF
