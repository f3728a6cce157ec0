#!/usr/bin/env bash
# End-to-end test of the Docker Swarm stack (deploy/stack.yml) on this one
# machine: makes a single-node swarm unless the engine is in one already,
# deploys the stack with the token as a Docker secret, and while the master
# renders a fixed view
#   1. scales the workers up (3) and down (1) and kills one worker task:
#      the swarm replaces it and rendering goes on;
#   2. checks the health checks of the master and the workers turn healthy;
#   3. checks workers that start after the first ones find the scene in the
#      node's cache volume (no second upload);
# then stops the master (SIGTERM, as `docker service scale rtrt_master=0`
# does) and checks every frame was shown, in order, and the last one equals
# `rtrt-worker render` of the same view, pixel for pixel. Everything it made
# (stack, volumes, secret, node label, the swarm itself) is removed at the
# end, also on failure; a swarm it did not make is left as it was.
#
#   tests/swarm/run.sh            # exit status 0 = passed
set -euo pipefail
cd "$(dirname "$0")/../.."
root="$PWD"

stack="rtrtswarm$$"
work="$(mktemp -d)"
image="${RTRT_IMAGE:-rtrt:ci}"
secret="${stack}_token"
width=256 height=192
made_swarm=no labelled=no deployed=no node="" had_gwbridge=yes
out="$work/out"
mkdir -p "$out"

say() { printf 'swarm test: %s\n' "$*"; }
fail() {
    say "FAILED: $*"
    exit 1
}
in_stack() { docker ps -aq --filter "label=com.docker.stack.namespace=$stack" "$@"; }
service_containers() { docker ps -q --filter "label=com.docker.swarm.service.name=${stack}_$1"; }
cleanup() {
    status=$?
    set +e
    if [ "$status" -ne 0 ] && [ "$deployed" = yes ]; then
        say "state of the failed run:"
        docker service ps --no-trunc "${stack}_master" "${stack}_worker" 2>&1 | head -30
        for c in $(in_stack); do
            echo "--- $(docker inspect -f '{{.Name}}' "$c")"
            docker logs --tail 25 "$c" 2>&1
        done
    fi
    if [ "$deployed" = yes ]; then
        docker stack rm "$stack" >/dev/null 2>&1
        # Volumes and the network go only once the containers are gone.
        for _ in $(seq 60); do
            [ -z "$(in_stack)" ] && [ -z "$(docker network ls -q --filter "label=com.docker.stack.namespace=$stack")" ] && break
            sleep 1
        done
        docker volume ls -q --filter "label=com.docker.stack.namespace=$stack" | xargs -r docker volume rm >/dev/null
    fi
    docker secret rm "$secret" >/dev/null 2>&1
    [ "$labelled" = yes ] && docker node update --label-rm rtrt.master "$node" >/dev/null
    if [ "$made_swarm" = yes ]; then
        docker swarm leave --force >/dev/null
        # Made by `docker swarm init`, and left behind by `leave`.
        [ "$had_gwbridge" = no ] && docker network rm docker_gwbridge >/dev/null 2>&1
    fi
    rm -rf "$work"
    exit "$status"
}
trap cleanup EXIT

had_gwbridge=no
docker network inspect docker_gwbridge >/dev/null 2>&1 && had_gwbridge=yes
case "$(docker info -f '{{.Swarm.LocalNodeState}}')" in
inactive)
    say "making a single-node swarm (left again at the end)"
    docker swarm init --advertise-addr 127.0.0.1 >/dev/null 2>"$work/init.log" ||
        { cat "$work/init.log"; fail "docker swarm init"; }
    made_swarm=yes
    ;;
active)
    [ "$(docker info -f '{{.Swarm.ControlAvailable}}')" = true ] ||
        fail "this engine is in a swarm but not a manager: cannot deploy a stack"
    say "using the swarm this engine is in"
    ;;
*) fail "the engine's swarm state is $(docker info -f '{{.Swarm.LocalNodeState}}')" ;;
esac
node="$(docker info -f '{{.Swarm.NodeID}}')"
if [ -z "$(docker node inspect -f '{{index .Spec.Labels "rtrt.master"}}' "$node")" ]; then
    docker node update --label-add rtrt.master=true "$node" >/dev/null
    labelled=yes
fi

# The compose test builds the same image just before: cargo and the image
# build then have nothing left to do.
say "building the image $image"
RTRT_IMAGE="$image" docker/build-images.sh >"$work/build.log" 2>&1 || { cat "$work/build.log"; fail "image build"; }
target="${CARGO_TARGET_DIR:-target}"
"$target/release/rtrt-worker" render --scene scenes/assets/default/scenes.toml:default \
    --width "$width" --height "$height" --out "$work/reference.png" >/dev/null

head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' | docker secret create "$secret" - >/dev/null
port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])')"

# The test's master: a fixed view (every frame the same picture), rendered
# until stopped, short timeouts so a killed worker's jobs move on quickly,
# and one log line per frame shown.
cat >"$work/override.yml" <<YAML
version: "3.8"
services:
  master:
    command: ["--listen=0.0.0.0:7878", "--token-file=/run/secrets/rtrt_token", "--headless",
              "--scene=/scenes/default/scenes.toml:default", "--width=$width", "--height=$height",
              "--static-camera", "--compression=none", "--no-unchanged-tiles",
              "--lease-ms=1500", "--worker-timeout-ms=3000",
              "--stats-json=/out/stats.json", "--out=/out/last.png", "--health-file=/tmp/healthy"]
    environment:
      RUST_LOG: info,rtrt_master::hub=debug
  worker:
    command: ["--master=master:7878", "--token-file=/run/secrets/rtrt_token", "--threads=1",
              "--cache-dir=/cache", "--health-file=/tmp/healthy", "--master-timeout=3", "--retry-for=120"]
YAML

say "deploying stack $stack (2 workers)"
deployed=yes
RTRT_IMAGE="$image" RTRT_TOKEN_SECRET="$secret" RTRT_SCENES_DIR="$root/scenes/assets" RTRT_OUT_DIR="$out" \
    RTRT_PORT="$port" docker stack deploy --resolve-image never -c deploy/stack.yml -c "$work/override.yml" \
    "$stack" >"$work/deploy.log" 2>&1 || { cat "$work/deploy.log"; fail "docker stack deploy"; }

master=""
deadline=$((SECONDS + 120))
until [ -n "$master" ]; do
    [ "$SECONDS" -lt "$deadline" ] || fail "the master task did not start"
    sleep 1
    master="$(service_containers master)"
done

frames_shown() { docker logs "$master" 2>&1 | grep -c 'frame shown' || true; }
wait_frames() { # wait_frames N SECONDS
    local deadline=$((SECONDS + $2))
    while [ "$(frames_shown)" -lt "$1" ]; do
        [ "$(docker inspect -f '{{.State.Running}}' "$master")" = true ] || fail "the master ended early"
        [ "$SECONDS" -lt "$deadline" ] || fail "fewer than $1 frames after $2 s"
        sleep 0.5
    done
}
workers_running() { service_containers worker | wc -l; }
wait_workers() { # wait_workers N: that many worker containers run
    local deadline=$((SECONDS + 90))
    until [ "$(workers_running)" -eq "$1" ]; do
        [ "$SECONDS" -lt "$deadline" ] || fail "$(workers_running) worker containers run, not $1"
        sleep 0.5
    done
}
healthy() { [ "$(docker inspect -f '{{if .State.Health}}{{.State.Health.Status}}{{end}}' "$1")" = healthy ]; }

wait_frames 10 180
say "master on port $port rendering: $(frames_shown) frames"

wait_workers 2
docker service scale --detach "${stack}_worker=3" >/dev/null
wait_workers 3
wait_frames $(($(frames_shown) + 10)) 120
say "scaled to 3 workers: $(frames_shown) frames"

victim="$(service_containers worker | head -1)"
docker kill "$victim" >/dev/null
say "killed worker task ${victim:0:12}"
deadline=$((SECONDS + 90))
until [ "$(workers_running)" -eq 3 ] && ! service_containers worker | grep -q "^$victim"; do
    [ "$SECONDS" -lt "$deadline" ] || fail "the swarm did not replace the killed worker"
    sleep 0.5
done
wait_frames $(($(frames_shown) + 10)) 120
say "the swarm replaced it: $(frames_shown) frames"

deadline=$((SECONDS + 90))
until healthy "$master" && healthy "$(service_containers worker | head -1)"; do
    [ "$SECONDS" -lt "$deadline" ] || fail "the health checks did not report healthy"
    sleep 1
done
say "master and workers report healthy"

docker service scale --detach "${stack}_worker=1" >/dev/null
wait_workers 1
wait_frames $(($(frames_shown) + 10)) 120
say "scaled down to 1 worker: $(frames_shown) frames"

docker kill --signal TERM "$master" >/dev/null
code="$(timeout 60 docker wait "$master")" || fail "the master did not stop on SIGTERM"
[ "$code" = 0 ] || fail "the master exited with status $code"
docker logs "$master" >"$work/master.log" 2>&1

python3 - "$work/master.log" "$out/stats.json" <<'PY' || fail "frames or statistics"
import json, re, sys
log = open(sys.argv[1]).read()
shown = [int(m) for m in re.findall(r"frame shown frame=(\d+)", log)]
st = json.load(open(sys.argv[2]))
assert shown, "no frame was shown"
assert shown == list(range(shown[0], shown[0] + len(shown))), "frames were not shown one after another"
assert st["frames"] == len(shown), f"stats count {st['frames']} frames, the log {len(shown)}"
uploads = log.count("sending scene files")
ready = log.count("worker ready")
# 2 workers at the start, a 3rd, and the replacement of the killed one:
# the later ones found the files the first ones received in the node's cache.
assert ready >= 4, f"only {ready} workers got ready"
assert 1 <= uploads <= 2, f"{uploads} scene uploads for {ready} workers: the cache volume was not used"
print(f"swarm test: {len(shown)} frames shown in order, {ready} workers ready after "
      f"{uploads} scene uploads, {st['abandoned_jobs']} jobs abandoned, {st['fps_median']:.1f} fps")
PY

python3 tests/compare_png.py "$work/reference.png" "$out/last.png" ||
    fail "the final frame differs from rtrt-worker render"
say "passed"
