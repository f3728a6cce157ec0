#!/usr/bin/env bash
# Our own `rtrt-bench bench --json` on every scene of a manifest and on the terrain series
# (the paper's Figure 5). Usage, from the repository root:
#   bench/own_bench.sh [MANIFEST] [OUT_DIR]
# MANIFEST defaults to ../shared/scenes/scenes.toml, OUT_DIR to target/bench-results.
# Environment: BIN (the rtrt-bench binary, or rtrt-worker, whose `bench` is the same; default: $CARGO_TARGET_DIR or target, release),
# SCENES (manifest scene names, default all eight), TERRAIN (terrain sizes, empty for none),
# ONE_LIGHT (0 skips the one-light conference run),
# WAIT_IDLE (seconds to wait for an idle machine before each run, default 60), RETRY (reruns of a disturbed run, default 1), ARGS (extra bench options for every run), TERRAIN_ARGS (for the terrain runs; default --runs 3 --min-time 0.3).
set -euo pipefail
MANIFEST="${1:-../shared/scenes/scenes.toml}"
OUT="${2:-target/bench-results}"
BIN="${BIN:-${CARGO_TARGET_DIR:-target}/release/rtrt-bench}"
SCENES="${SCENES:-cornell teapot bunny sponza conference faerie dragon hawaii}"
TERRAIN="${TERRAIN:-10k 30k 100k 300k 1M 2M 4M 8M}"
ARGS="${ARGS:-}"
TERRAIN_ARGS="${TERRAIN_ARGS:---runs 3 --min-time 0.3}"
mkdir -p "$OUT"
say() { echo "[own_bench] $*" >&2; }
# Each run waits for an idle machine and is repeated once if other processes used more than 0.25 CPUs
# meanwhile (bench/probe_run.py); OUT/probe.txt gets "name wall_s other_cpus waited_s attempt" per run.
WAIT_IDLE="${WAIT_IDLE:-60}"
RETRY="${RETRY:-1}"
timed() {
  local name="$1"; shift
  python3 "$(dirname "$0")/probe_run.py" --wait-idle "$WAIT_IDLE" --retry "$RETRY" --out "$OUT/$name.json" --log "$OUT/probe.txt" \
    --name "$name" -- "$@"
}
for s in $SCENES; do
  say "scene $s"
  # shellcheck disable=SC2086
  timed "$s" "$BIN" bench --scene "$MANIFEST:$s" --json "$OUT/$s.json" $ARGS
done
# Conference with its first light only: the frame-rate target (Phong + one shadowed light).
if [ "${ONE_LIGHT:-1}" != 0 ]; then
  say "scene conference, first light only"
  # shellcheck disable=SC2086
  timed conference_1light "$BIN" bench --scene "$MANIFEST:conference" --max-lights 1 --no-specialisations --json "$OUT/conference_1light.json" $ARGS
fi
# Terrain series: everything but the 1024x1024 frame rate and the specialisation savings.
for n in $TERRAIN; do
  say "terrain $n"
  # shellcheck disable=SC2086
  timed "terrain_$n" "$BIN" bench --scene "builtin:terrain:$n" --no-1024 --no-specialisations --json "$OUT/terrain_$n.json" $TERRAIN_ARGS $ARGS
done
say "done: $OUT"
