#!/usr/bin/env bash
# Loads an rtrt image file written by docker/save-image.sh into this host's
# Docker engine (no registry involved), and says which image it was.
#
#   docker/load-image.sh rtrt-image.tar.gz
#   docker/load-image.sh - <rtrt-image.tar.gz
set -euo pipefail
file="${1:?usage: docker/load-image.sh FILE.tar.gz (or - for standard input)}"
if [ "$file" != - ] && [ ! -f "$file" ]; then
    echo "load-image: no file $file" >&2
    exit 1
fi
if [ "$file" = - ]; then
    gunzip | docker load
else
    gunzip <"$file" | docker load
fi
