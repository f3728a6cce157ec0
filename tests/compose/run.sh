#!/usr/bin/env bash
# End-to-end test of the container cluster: builds the image, brings up a
# master and 3 workers with docker-compose, renders a fixed number of frames
# headless, and on the way
#   1. kills one worker container mid-run: every frame must still complete;
#   2. cuts another worker off the network for a few seconds: its unanswered
#      jobs must be counted as abandoned (re-queued, or finished by tail
#      copies) and it must rejoin (a reconnect);
#   3. compares the final frame with `rtrt-worker render` of the same view,
#      pixel for pixel.
# Everything is torn down at the end, also on failure. Needs a Docker engine
# with Compose; the master's link is capped with docker/shape-link.sh (root,
# tc) so the run lasts long enough for the faults whatever the CPU: where that
# is not possible the test renders more frames instead.
#
#   tests/compose/run.sh            # exit status 0 = passed
set -euo pipefail
cd "$(dirname "$0")/../.."
root="$PWD"

project="rtrtci$$"
work="$(mktemp -d)"
# The token reaches the containers as a secret file, as in production.
export RTRT_TOKEN_FILE="$work/token"
# Strong: the master refuses a weak token on an address other machines reach.
(umask 077 && od -An -N32 -tx1 /dev/urandom | tr -d ' \n' >"$RTRT_TOKEN_FILE")
export RTRT_OUT_DIR="$work/out"
export RTRT_IMAGE="rtrt:ci"
mkdir -p "$RTRT_OUT_DIR"
width=512 height=384
override="$work/override.yml"

say() { printf 'compose test: %s\n' "$*"; }
fail() {
    say "FAILED: $*"
    exit 1
}
dc() { docker-compose -p "$project" -f docker-compose.yml -f "$override" "$@"; }
cleanup() {
    status=$?
    if [ "$status" -ne 0 ] && [ -f "$override" ]; then
        say "logs of the failed run:"
        cat "$work/compose.log" 2>/dev/null || true
        dc logs --no-color --tail=40 2>/dev/null || true
    fi
    [ -f "$override" ] && dc down -v --remove-orphans >/dev/null 2>&1 || true
    rm -rf "$work"
    exit "$status"
}
trap cleanup EXIT

if ! command -v docker-compose >/dev/null; then
    # The Compose plugin (`docker compose`) where the standalone tool is absent.
    docker-compose() { docker compose "$@"; }
fi

say "building the image"
RTRT_IMAGE="$RTRT_IMAGE" docker/build-images.sh >"$work/build.log" 2>&1 || { cat "$work/build.log"; fail "image build"; }
target="${CARGO_TARGET_DIR:-target}"

say "reference frame from rtrt-worker render"
"$target/release/rtrt-worker" render --scene builtin:default --width "$width" --height "$height" \
    --out "$work/reference.png" >/dev/null

# Capping the master's link at 20 Mbit/s paces the raw frames (590 KB each)
# at about 4 a second, so 120 frames give ~30 s for the faults below.
frames=120
can_shape=yes
if [ "$(id -u)" != 0 ] || ! command -v tc >/dev/null || ! command -v nsenter >/dev/null; then
    can_shape=no
    frames=1500
fi

# Short timeouts, so a partition of a few seconds is noticed on both sides.
cat >"$override" <<EOF
services:
  master:
    command: ["--listen=0.0.0.0:7878", "--token-file=/run/secrets/rtrt_token",
              "--headless", "--scene=builtin:default",
              "--width=$width", "--height=$height", "--frames=$frames", "--static-camera",
              "--compression=none", "--no-unchanged-tiles",
              "--lease-ms=1500", "--worker-timeout-ms=3000",
              "--stats-json=/out/stats.json", "--out=/out/last.png"]
  worker:
    command: ["--master=master:7878", "--token-file=/run/secrets/rtrt_token",
              "--threads=1", "--cache-dir=/cache",
              "--master-timeout=3", "--retry-for=60"]
EOF

say "starting the master"
dc up -d master >>"$work/compose.log" 2>&1
master="$(dc ps -q master)"
if [ "$can_shape" = yes ]; then
    if ! docker/shape-link.sh "$master" 20mbit >/dev/null; then
        say "could not cap the master's link; rendering more frames instead"
        dc down -v >/dev/null 2>&1
        sed -i "s/--frames=$frames/--frames=1500/" "$override"
        frames=1500
        dc up -d master >>"$work/compose.log" 2>&1
        master="$(dc ps -q master)"
    fi
fi
say "starting 3 workers ($frames frames to render)"
dc up -d --no-recreate --scale worker=3 worker >>"$work/compose.log" 2>&1
mapfile -t workers < <(dc ps -q worker)
[ "${#workers[@]}" -eq 3 ] || fail "expected 3 worker containers, got ${#workers[@]}"

# The frame count the master last logged (its once-a-second stats line).
frames_shown() {
    docker logs "$master" 2>&1 | sed -n 's/.*stats fps=.* frames=\([0-9]*\) .*/\1/p' | tail -1
}
wait_frames() { # wait_frames N SECONDS
    local deadline=$((SECONDS + $2)) n
    while :; do
        n="$(frames_shown)"
        [ "${n:-0}" -ge "$1" ] && return 0
        [ "$(docker inspect -f '{{.State.Running}}' "$master")" = true ] || return 1
        [ "$SECONDS" -lt "$deadline" ] || return 1
        sleep 0.5
    done
}

wait_frames 10 120 || fail "the cluster did not render 10 frames"
say "killing worker ${workers[0]:0:12} at frame $(frames_shown)"
docker kill "${workers[0]}" >/dev/null
start="$(frames_shown)"
wait_frames $((start + 10)) 60 || fail "no progress after a worker was killed"

network="$(docker inspect -f '{{range $k, $v := .NetworkSettings.Networks}}{{$k}}{{end}}' "${workers[1]}")"
say "cutting worker ${workers[1]:0:12} off $network for 6 s at frame $(frames_shown)"
docker network disconnect "$network" "${workers[1]}"
sleep 6
docker network connect "$network" "${workers[1]}"
name="$(docker inspect -f '{{.Config.Hostname}}' "${workers[1]}")-1"
deadline=$((SECONDS + 60))
until [ "$(docker logs "$master" 2>&1 | grep -c "worker joined.*name=$name ")" -ge 2 ]; do
    [ "$SECONDS" -lt "$deadline" ] || fail "the cut-off worker ($name) did not rejoin"
    [ "$(docker inspect -f '{{.State.Running}}' "$master")" = true ] || fail "the master ended before the worker rejoined"
    sleep 0.5
done
say "worker $name rejoined at frame $(frames_shown)"

code="$(timeout 600 docker wait "$master")" || fail "the master did not finish"
[ "$code" = 0 ] || fail "the master exited with status $code"

python3 - "$RTRT_OUT_DIR/stats.json" "$frames" "$name" <<'EOF' || fail "statistics"
import json, sys
st = json.load(open(sys.argv[1]))
frames, name = int(sys.argv[2]), sys.argv[3]
assert st["frames"] == frames, f"{st['frames']} frames shown, {frames} requested"
# Their unanswered jobs went back to the queue (lost_jobs) or were finished
# by tail copies first (then nothing is re-queued): both count as abandoned.
assert st["abandoned_jobs"] >= 1, "the killed and cut-off workers left no job unanswered"
assert st["reconnects"] >= 1, "no worker reconnected"
mine = [w for w in st["workers"] if w["name"] == name]
assert mine and mine[0]["tiles"] > 0, f"the cut-off worker {name} rendered nothing"
print(f"compose test: {st['frames']} frames, {st['abandoned_jobs']} jobs abandoned, "
      f"{st['lost_jobs']} re-queued, {st['duplicates_sent']} tail copies, "
      f"{st['reconnects']} reconnects, {st['fps_median']:.1f} fps, {st['wire_mb_per_s']:.2f} MB/s")
EOF

python3 tests/compare_png.py "$work/reference.png" "$RTRT_OUT_DIR/last.png" ||
    fail "the final frame differs from rtrt-worker render"

say "passed"
