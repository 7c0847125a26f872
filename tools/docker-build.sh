#!/usr/bin/env bash
# Builds the image compose.yaml runs (agm:latest) on a machine with no image registry, like CI's:
#   1. the base image agm-base:bookworm: Debian 12 from debootstrap (minbase) with the apt sources of
#      debian:bookworm-slim, made once per machine (~30 s; needs root and debootstrap);
#   2. build/wheelhouse/: wheels of every dependency of agm-robotics[runtime,sim] (tools/requirements.py),
#      built by this machine's pip (its index settings), redone only when that list changes;
#   3. the Dockerfile with BASE=agm-base:bookworm: its system and dependency layers come from Docker's
#      cache unless the Dockerfile or the dependency list changed, so a code change rebuilds only the
#      thin code layer (seconds).
# On a machine with a registry none of this is needed: `docker compose build` (the same Dockerfile,
# debian:bookworm-slim pulled, pip from PyPI).
#
#   tools/docker-build.sh            # AGM_IMAGE (default agm:latest), AGM_BASE_IMAGE (agm-base:bookworm),
#                                    # PYTHON: the Python 3.11 whose pip builds the wheelhouse (default .venv's)
# Exit 0 built; 1 a step failed (its log's tail is printed); 2 something it needs is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

TAG=${AGM_IMAGE:-agm:latest}
BASE=${AGM_BASE_IMAGE:-agm-base:bookworm}
PY=${PYTHON:-}
if [ -z "$PY" ]; then
    if [ -x .venv/bin/python ]; then PY=.venv/bin/python; else PY=python3; fi
fi
say() { echo "docker-build: $*"; }
die() { echo "docker-build: $2" >&2; exit "$1"; }

docker info >/dev/null 2>&1 || die 2 "no Docker engine answers (docker info); start dockerd first (tools/docker-engine.sh start)"
"$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null \
    || die 2 "$PY is not Python 3.11: the image's Python is Debian 12's 3.11, the wheelhouse must match (set PYTHON)"

# -- 1. the base image ------------------------------------------------------------------------
if docker image inspect "$BASE" >/dev/null 2>&1; then
    say "base image $BASE: present"
else
    command -v debootstrap >/dev/null || die 2 "debootstrap is missing: apt-get install debootstrap"
    [ "$(id -u)" -eq 0 ] || die 2 "debootstrap needs root"
    root=$(mktemp -d /tmp/agm-rootfs.XXXXXX)
    trap 'rm -rf "$root" "$root.log"' EXIT
    say "base image $BASE: debootstrap --variant=minbase bookworm (about 30 s)"
    if ! debootstrap --variant=minbase bookworm "$root" http://deb.debian.org/debian >"$root.log" 2>&1; then
        tail -20 "$root.log" >&2
        die 1 "debootstrap failed"
    fi
    rm -f "$root/etc/apt/sources.list"
    cat >"$root/etc/apt/sources.list.d/debian.sources" <<'EOF'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: http://deb.debian.org/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
    rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/*
    tar -C "$root" -c . | docker import --change 'CMD ["bash"]' - "$BASE" >/dev/null
    say "base image $BASE: imported"
fi

# -- 2. the wheelhouse ------------------------------------------------------------------------
wh=build/wheelhouse
want=$("$PY" tools/requirements.py pyproject.toml runtime sim; echo "setuptools>=77")
if [ -f "$wh/wheelhouse.in" ] && [ "$(cat "$wh/wheelhouse.in")" = "$want" ] && ls "$wh"/*.whl >/dev/null 2>&1; then
    say "wheelhouse $wh: up to date ($(ls "$wh"/*.whl | wc -l) wheels)"
else
    say "wheelhouse $wh: pip wheel of agm-robotics[runtime,sim]'s dependencies (a few minutes the first time)"
    rm -rf "$wh.new"
    mkdir -p "$wh.new"
    printf '%s\n' "$want" >"$wh.new/wheelhouse.in"
    if ! "$PY" -m pip wheel --quiet --wheel-dir "$wh.new" -r "$wh.new/wheelhouse.in" >"$wh.new.log" 2>&1; then
        tail -20 "$wh.new.log" >&2
        die 1 "pip wheel failed (log: $wh.new.log)"
    fi
    rm -rf "$wh" "$wh.new.log"
    mv "$wh.new" "$wh"
    say "wheelhouse $wh: $(ls "$wh"/*.whl | wc -l) wheels, $(du -sh "$wh" | cut -f1)"
fi

# -- 3. the image -----------------------------------------------------------------------------
# The deps stage is tagged too (${TAG%%:*}-deps): an untagged stage is a dangling image, which
# `docker image prune` removes, and with it the cache of the slowest layer.
say "image $TAG: docker build --build-arg BASE=$BASE ."
log=build/docker-build.log
if ! { docker build --build-arg BASE="$BASE" --target deps -t "${TAG%%:*}-deps:latest" . \
       && docker build --build-arg BASE="$BASE" -t "$TAG" .; } >"$log" 2>&1; then
    tail -30 "$log" >&2
    die 1 "docker build failed (log: $log)"
fi
say "image $TAG: built ($(docker image inspect -f '{{.Size}}' "$TAG" | awk '{printf "%.2f GB", $1 / 1e9}'); log: $log)"
