#!/usr/bin/env bash
# Our own `rtrt-worker bench --json` on every scene of a manifest and on the terrain series
# (the paper's Figure 5). Usage, from the repository root:
#   bench/own_bench.sh [MANIFEST] [OUT_DIR]
# MANIFEST defaults to ../shared/scenes/scenes.toml, OUT_DIR to target/bench-results.
# Environment: BIN (the rtrt-worker binary; default: $CARGO_TARGET_DIR or target, release),
# SCENES (manifest scene names, default all but hawaii), TERRAIN (terrain sizes),
# ARGS (extra bench options for every run).
set -euo pipefail
MANIFEST="${1:-../shared/scenes/scenes.toml}"
OUT="${2:-target/bench-results}"
BIN="${BIN:-${CARGO_TARGET_DIR:-target}/release/rtrt-worker}"
SCENES="${SCENES:-cornell teapot bunny sponza conference faerie dragon}"
TERRAIN="${TERRAIN:-10k 30k 100k 300k 1M 2M 4M}"
ARGS="${ARGS:-}"
mkdir -p "$OUT"
say() { echo "[own_bench] $*" >&2; }
for s in $SCENES; do
  say "scene $s"
  # shellcheck disable=SC2086
  "$BIN" bench --scene "$MANIFEST:$s" --json "$OUT/$s.json" $ARGS
done
# Conference with its first light only: the frame-rate target (Phong + one shadowed light).
say "scene conference, first light only"
# shellcheck disable=SC2086
"$BIN" bench --scene "$MANIFEST:conference" --max-lights 1 --no-specialisations --json "$OUT/conference_1light.json" $ARGS
# Terrain series: everything but the 1024x1024 frame rate and the specialisation savings.
for n in $TERRAIN; do
  say "terrain $n"
  # shellcheck disable=SC2086
  "$BIN" bench --scene "builtin:terrain:$n" --no-1024 --no-specialisations --json "$OUT/terrain_$n.json" $ARGS
done
say "done: $OUT"
