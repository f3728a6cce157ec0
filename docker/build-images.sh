#!/usr/bin/env bash
# Builds the `rtrt:local` container image from this checkout, pulling nothing:
# the image is `FROM scratch` with the release binaries and exactly the shared
# libraries `ldd` says they load, so it needs no base image or registry.
#
#   docker/build-images.sh            # cargo build --release, then the image
#   RTRT_IMAGE=name:tag docker/build-images.sh
#
# The one image holds all three programs (master, worker, and the latency
# relay); docker-compose.yml picks the entry point.
set -euo pipefail
cd "$(dirname "$0")/.."
image="${RTRT_IMAGE:-rtrt:local}"

cargo build --release -p rtrt-master -p rtrt-worker -p rtrt-relay
target="${CARGO_TARGET_DIR:-target}"

ctx="$(mktemp -d)"
trap 'rm -rf "$ctx"' EXIT
root="$ctx/rootfs"
mkdir -p "$root/usr/local/bin" "$root/tmp" "$root/cache" "$root/out" "$root/etc"
install -m 0755 "$target/release/rtrt-master" "$target/release/rtrt-worker" "$target/release/rtrt-relay" "$root/usr/local/bin/"
# Debug info stays in the build tree; the image carries only code.
strip --strip-debug "$root"/usr/local/bin/*

# Every library the binaries load, at the path the loader expects (the
# dynamic loader itself included: it is the line with no "=>").
for bin in "$root"/usr/local/bin/*; do
    ldd "$bin" | awk '$2 == "=>" && $3 ~ /^\// { print $3 } $1 ~ /^\// { print $1 }'
done | sort -u | while read -r lib; do
    mkdir -p "$root$(dirname "$lib")"
    cp -L "$lib" "$root$lib"
done
# Names for the node's default `HOST-PID` worker name and for tokio's resolver.
echo 'root:x:0:0:root:/:/nonexistent' >"$root/etc/passwd"
printf 'hosts: files dns\n' >"$root/etc/nsswitch.conf"
chmod 1777 "$root/tmp"

cat >"$ctx/Dockerfile" <<'DOCKERFILE'
FROM scratch
COPY rootfs/ /
ENV PATH=/usr/local/bin XDG_CACHE_HOME=/cache
WORKDIR /out
ENTRYPOINT ["/usr/local/bin/rtrt-worker"]
DOCKERFILE

docker build --quiet -t "$image" "$ctx"
echo "built image $image"
