#!/usr/bin/env bash
# Carries the rtrt image to other Docker hosts without a registry: saves it
# to a gzip file, or streams it over ssh straight into each host's engine.
#
#   docker/save-image.sh                        # -> rtrt-image.tar.gz
#   docker/save-image.sh --out /media/usb/rtrt.tar.gz
#   docker/save-image.sh --ssh user@node2 user@node3   # docker load on each host
#   RTRT_IMAGE=name:tag docker/save-image.sh ...
#
# On a host that got the file: docker/load-image.sh rtrt-image.tar.gz
# The image (docker/build-images.sh) holds rtrt-master, rtrt-worker and
# rtrt-relay and the shared libraries they load, nothing else: no shell, no
# scenes, no token, no cache. It runs on any x86-64 Linux host whatever its
# libraries (it brings its own); the tracer picks its SSE4.1, AVX2 or AVX-512
# kernels at run time on each host's CPU.
set -euo pipefail
image="${RTRT_IMAGE:-rtrt:local}"
out=rtrt-image.tar.gz
hosts=()
usage() { sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
while [ $# -gt 0 ]; do
    case "$1" in
    --out) out="${2:?--out needs a file}"; shift 2 ;;
    --ssh) shift; [ $# -gt 0 ] || usage; hosts=("$@"); break ;;
    -h | --help) usage ;;
    *) usage ;;
    esac
done
docker image inspect "$image" >/dev/null 2>&1 || {
    echo "save-image: no image $image here (build it with docker/build-images.sh)" >&2
    exit 1
}
if [ ${#hosts[@]} -eq 0 ]; then
    docker save "$image" | gzip -1 >"$out.part"
    mv "$out.part" "$out"
    echo "saved $image to $out ($(du -h "$out" | cut -f1)); on the other host: docker/load-image.sh $out"
    exit 0
fi
for host in "${hosts[@]}"; do
    echo "sending $image to $host"
    # gzip on the wire; the remote side needs only docker and gunzip.
    docker save "$image" | gzip -1 | ssh "$host" 'gunzip | docker load'
done
