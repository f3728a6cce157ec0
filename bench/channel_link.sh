#!/usr/bin/env bash
# The protected channel's cost over a capped link: a headless master in one
# network namespace, one-thread workers in another, joined by a veth pair
# whose two ends are capped by `tc tbf` (both directions), runs alternated
# between --channel encrypted and --channel plain (--allow-plain-channel).
# Needs root (ip netns, tc) and the release binaries:
#
#   cargo build --release -p rtrt-master -p rtrt-worker
#   sudo bench/channel_link.sh [options] > link.jsonl
#
# Options (defaults in brackets):
#   --scene SPEC       [../shared/scenes/scenes.toml:conference]
#   --size WxH         [512x512]
#   --rate RATE        [100mbit]  tc rate of each direction
#   --workers N        [2]        worker processes, --threads 1 each
#   --frames N         [150]      frames per run
#   --pairs N          [6]        encrypted/plain pairs, alternated
#   --encoding E       [lz4]      lz4 (orbiting camera, lz4 tiles) or raw
#                                 (--compression none --no-unchanged-tiles)
#   --bin DIR          [target/release]
#
# Prints one JSON object per run (channel, pair, fps_mean, fps_median,
# wire_mb_per_s, frames) and a summary per channel on stderr.
set -euo pipefail
cd "$(dirname "$0")/.."

scene=../shared/scenes/scenes.toml:conference size=512x512 rate=100mbit workers=2
frames=150 pairs=6 encoding=lz4 bin=target/release
while [ $# -gt 0 ]; do
    case "$1" in
        --scene) scene="$2" ;;
        --size) size="$2" ;;
        --rate) rate="$2" ;;
        --workers) workers="$2" ;;
        --frames) frames="$2" ;;
        --pairs) pairs="$2" ;;
        --encoding) encoding="$2" ;;
        --bin) bin="$2" ;;
        *) sed -n '2,21p' "$0" >&2; exit 2 ;;
    esac
    shift 2
done
. bench/netns_link.sh
netns_preflight channel_link "$bin"
width="${size%x*}" height="${size#*x}"
case "$encoding" in
    lz4) enc_args=() ;;
    raw) enc_args=(--compression none --no-unchanged-tiles) ;;
    *) echo "channel_link: --encoding is lz4 or raw" >&2; exit 2 ;;
esac

ns_m=rtrt-link-m ns_w=rtrt-link-w addr_m=10.231.0.1 addr_w=10.231.0.2 port=7878
work="$(mktemp -d)"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    netns_unlink "$ns_m" "$ns_w"
    rm -rf "$work"
}
trap cleanup EXIT
netns_link "$ns_m" "$ns_w" rtrt-vm rtrt-vw "$addr_m" "$addr_w" "$rate"

head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > "$work/token"
chmod 600 "$work/token"

# One run: prints its JSON line; the workers' scene cache is kept across runs.
run() { # run CHANNEL PAIR
    local ch="$1" pair="$2" plain=() wpids=()
    [ "$ch" = plain ] && plain=(--allow-plain-channel)
    rm -f "$work/stats.json"
    ip netns exec "$ns_m" "$master_bin" --headless --listen "$addr_m:$port" --scene "$scene" \
        --width "$width" --height "$height" --frames "$frames" --channel "$ch" "${enc_args[@]}" \
        --token-file "$work/token" --stats-json "$work/stats.json" > "$work/master.out" 2> "$work/master.log" &
    local mpid=$!
    pids+=("$mpid")
    for i in $(seq 1 "$workers"); do
        XDG_CACHE_HOME="$work/cache$i" ip netns exec "$ns_w" "$worker_bin" --master "$addr_m:$port" \
            --threads 1 --token-file "$work/token" --retry-for 30 "${plain[@]}" > /dev/null 2> "$work/worker$i.log" &
        wpids+=($!)
        pids+=($!)
    done
    if ! wait "$mpid"; then
        echo "channel_link: the master failed:" >&2
        tail -5 "$work/master.log" >&2
        exit 1
    fi
    for p in "${wpids[@]}"; do wait "$p" 2>/dev/null || true; done
    python3 - "$work/stats.json" "$ch" "$pair" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
print(json.dumps({"channel": sys.argv[2], "pair": int(sys.argv[3]), "fps_mean": s["fps_mean"],
                  "fps_median": s["fps_median"], "wire_mb_per_s": s["wire_mb_per_s"], "frames": s["frames"]}))
EOF
}

# A first run fills the workers' caches with the scene; not counted.
run encrypted 0 > /dev/null
for pair in $(seq 1 "$pairs"); do
    # Alternate which channel goes first, so a drift of the machine favours neither.
    if [ $((pair % 2)) = 1 ]; then order="encrypted plain"; else order="plain encrypted"; fi
    for ch in $order; do run "$ch" "$pair" | tee -a "$work/runs.jsonl"; done
done
python3 - "$work/runs.jsonl" <<'EOF' >&2
import json, statistics, sys
runs = [json.loads(l) for l in open(sys.argv[1])]
by = {c: [r for r in runs if r["channel"] == c] for c in ("encrypted", "plain")}
for c, rs in by.items():
    f = [r["fps_mean"] for r in rs]
    mb = [r["wire_mb_per_s"] for r in rs]
    print(f"{c:9} fps {' '.join(f'{x:.1f}' for x in f)}  mean {statistics.mean(f):.2f} median {statistics.median(f):.2f}"
          f"  MB/s mean {statistics.mean(mb):.2f}")
e = statistics.mean(r["fps_mean"] for r in by["encrypted"])
p = statistics.mean(r["fps_mean"] for r in by["plain"])
print(f"encrypted / plain: {e / p:.3f} (means)")
EOF
