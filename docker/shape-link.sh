#!/usr/bin/env bash
# Caps a running container's network link in both directions, as a slower
# network between hosts would: its sending side on the container's eth0 and
# its receiving side on the host end of its veth pair. Run on the Docker
# host as root (it enters the container's network namespace with nsenter
# and needs iproute2's `tc`; the image itself carries no tools).
#
#   docker/shape-link.sh CONTAINER 100mbit [DELAY]   # e.g. 1gbit 0.5ms
#   docker/shape-link.sh CONTAINER off               # remove the cap
#
# The bucket counts whole packets (headers included), so TCP payload tops out
# a few per cent below RATE; BENCHMARKS.md reports what the master saw.
# DELAY needs the kernel's netem qdisc; without it the script says so and fails.
set -euo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,12p' "$0" >&2
    exit 2
fi
container="$1" rate="$2" delay="${3:-}"
pid="$(docker inspect -f '{{.State.Pid}}' "$container")"
if [ -z "$pid" ] || [ "$pid" = 0 ]; then
    echo "shape-link: container $container is not running" >&2
    exit 1
fi
in_ns() { nsenter -t "$pid" -n "$@"; }
# "15: eth0@if16: ..." -> 16, the host-side peer's interface index.
peer_index="$(in_ns ip -o link show eth0 | sed -n 's/^[0-9]*: eth0@if\([0-9]*\):.*/\1/p')"
host_if="$(ip -o link | awk -F': ' -v i="$peer_index" '$1 == i { sub(/@.*/, "", $2); print $2 }')"
if [ -z "$host_if" ]; then
    echo "shape-link: cannot find the host end of $container's eth0" >&2
    exit 1
fi

if [ "$rate" = off ]; then
    in_ns tc qdisc del dev eth0 root 2>/dev/null || true
    tc qdisc del dev "$host_if" root 2>/dev/null || true
    echo "shape-link: $container unshaped"
    exit 0
fi
# tbf: the token bucket holds 2 ms of the rate (at least 64 KiB, so a
# segmentation-offloaded burst is not dropped whole), and the queue 100 ms.
case "$rate" in
    *gbit) bits=$(( ${rate%gbit} * 1000000000 )) ;;
    *mbit) bits=$(( ${rate%mbit} * 1000000 )) ;;
    *kbit) bits=$(( ${rate%kbit} * 1000 )) ;;
    *) echo "shape-link: rate must look like 100mbit, 1gbit or 500kbit" >&2; exit 2 ;;
esac
burst=$(( bits / 8 / 500 ))
[ "$burst" -lt 65536 ] && burst=65536
shape() { # shape RUNNER... DEV
    local dev="${*: -1}" run=("${@:1:$#-1}")
    "${run[@]}" tc qdisc del dev "$dev" root 2>/dev/null || true
    if [ -n "$delay" ]; then
        # Latency needs netem, a kernel module not every host has.
        if ! "${run[@]}" tc qdisc add dev "$dev" root handle 1: netem delay "$delay" limit 100000; then
            echo "shape-link: this kernel has no netem qdisc: cannot add latency here" >&2
            echo "shape-link: (the compose file's relay profile adds it: RTRT_DELAY_MS)" >&2
            exit 1
        fi
        "${run[@]}" tc qdisc add dev "$dev" parent 1:1 handle 10: tbf rate "$rate" burst "$burst" latency 100ms
    else
        "${run[@]}" tc qdisc add dev "$dev" root tbf rate "$rate" burst "$burst" latency 100ms
    fi
}
shape in_ns eth0
shape env "$host_if"
echo "shape-link: $container ($host_if) capped at $rate${delay:+, +$delay each way}"
