#!/usr/bin/env bash
# Our own `rtrt-worker bench --json` on every scene of a manifest and on the terrain series
# (the paper's Figure 5). Usage, from the repository root:
#   bench/own_bench.sh [MANIFEST] [OUT_DIR]
# MANIFEST defaults to ../shared/scenes/scenes.toml, OUT_DIR to target/bench-results.
# Environment: BIN (the rtrt-worker binary; default: $CARGO_TARGET_DIR or target, release),
# SCENES (manifest scene names, default all eight), TERRAIN (terrain sizes, empty for none),
# ONE_LIGHT (0 skips the one-light conference run),
# ARGS (extra bench options for every run), TERRAIN_ARGS (for the terrain runs; default --runs 3 --min-time 0.3).
set -euo pipefail
MANIFEST="${1:-../shared/scenes/scenes.toml}"
OUT="${2:-target/bench-results}"
BIN="${BIN:-${CARGO_TARGET_DIR:-target}/release/rtrt-worker}"
SCENES="${SCENES:-cornell teapot bunny sponza conference faerie dragon hawaii}"
TERRAIN="${TERRAIN:-10k 30k 100k 300k 1M 2M 4M}"
ARGS="${ARGS:-}"
TERRAIN_ARGS="${TERRAIN_ARGS:---runs 3 --min-time 0.3}"
mkdir -p "$OUT"
say() { echo "[own_bench] $*" >&2; }
# Each run's wall time goes to OUT/wall_s.txt (the default bench should stay under ~2 minutes).
timed() {
  local name="$1"; shift
  local t0=$SECONDS
  "$@"
  echo "$name $((SECONDS - t0))" >>"$OUT/wall_s.txt"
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
