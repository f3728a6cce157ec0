# Sourced by the benchmarks that run programs on two hosts joined by a capped
# link (bench/channel_link.sh, bench/fresh_worker.sh); needs root.
#
#   netns_link NS_A NS_B DEV_A DEV_B ADDR_A ADDR_B RATE
#
# makes network namespaces NS_A and NS_B joined by a veth pair (DEV_A with
# ADDR_A/24 in NS_A, DEV_B with ADDR_B/24 in NS_B), both ends capped at RATE
# (100mbit, 1gbit) by `tc tbf` as docker/shape-link.sh caps a container:
# a bucket of 2 ms of the rate (at least 64 KiB) and a queue of 100 ms, on
# each end's sending side. `netns_unlink NS_A NS_B` removes them.
# `netns_preflight NAME BIN_DIR` stops NAME unless it runs as root and BIN_DIR
# holds the release rtrt-master and rtrt-worker, then sets master_bin and
# worker_bin to their absolute paths.

netns_preflight() {
    local name="$1" dir="$2" b
    [ "$(id -u)" = 0 ] || { echo "$name: needs root (ip netns, tc)" >&2; exit 1; }
    for b in rtrt-master rtrt-worker; do
        [ -x "$dir/$b" ] || { echo "$name: no $dir/$b (cargo build --release -p $b)" >&2; exit 1; }
    done
    master_bin="$(realpath "$dir/rtrt-master")" worker_bin="$(realpath "$dir/rtrt-worker")"
}

netns_unlink() {
    ip netns del "$1" 2>/dev/null || true
    ip netns del "$2" 2>/dev/null || true
}

netns_link() {
    local ns_a="$1" ns_b="$2" dev_a="$3" dev_b="$4" addr_a="$5" addr_b="$6" rate="$7" bits burst
    case "$rate" in
        *gbit) bits=$(( ${rate%gbit} * 1000000000 )) ;;
        *mbit) bits=$(( ${rate%mbit} * 1000000 )) ;;
        *) echo "the rate looks like 100mbit or 1gbit, not $rate" >&2; return 2 ;;
    esac
    burst=$(( bits / 8 / 500 ))
    [ "$burst" -lt 65536 ] && burst=65536
    netns_unlink "$ns_a" "$ns_b"
    ip netns add "$ns_a"
    ip netns add "$ns_b"
    ip link add "$dev_a" netns "$ns_a" type veth peer name "$dev_b" netns "$ns_b"
    ip -n "$ns_a" addr add "$addr_a/24" dev "$dev_a"
    ip -n "$ns_b" addr add "$addr_b/24" dev "$dev_b"
    ip -n "$ns_a" link set lo up
    ip -n "$ns_b" link set lo up
    ip -n "$ns_a" link set "$dev_a" up
    ip -n "$ns_b" link set "$dev_b" up
    ip netns exec "$ns_a" tc qdisc add dev "$dev_a" root tbf rate "$rate" burst "$burst" latency 100ms
    ip netns exec "$ns_b" tc qdisc add dev "$dev_b" root tbf rate "$rate" burst "$burst" latency 100ms
}
