#!/usr/bin/env bash
# A Docker engine for the compose test (tests/test_compose.py), on a Debian machine like CI's.
#   tools/docker-engine.sh start   # install docker.io, docker-compose and debootstrap if missing (root),
#                                  # start dockerd in the background unless an engine already answers;
#                                  # prints the pid file of the dockerd it started
#   tools/docker-engine.sh stop    # stop the dockerd that `start` started (by its pid), nothing else
# `start` always exits 0: where no engine can run it says why in one line, and the compose test then
# skips, saying the same.
set -uo pipefail
STATE=${AGM_DOCKERD_DIR:-/tmp/agm-dockerd}
PIDFILE=$STATE/dockerd.pid
say() { echo "docker-engine: $*"; }

start() {
    missing=()
    command -v docker >/dev/null && command -v dockerd >/dev/null || missing+=(docker.io)
    command -v docker-compose >/dev/null || docker compose version >/dev/null 2>&1 || missing+=(docker-compose)
    command -v debootstrap >/dev/null || missing+=(debootstrap)      # tools/docker-build.sh's base image
    if [ ${#missing[@]} -gt 0 ]; then
        if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
            say "cannot install ${missing[*]} (needs root and apt-get): Docker cannot start, the compose test will skip"
            return 0
        fi
        say "installing ${missing[*]}"
        export DEBIAN_FRONTEND=noninteractive
        if ! { apt-get update -qq && apt-get install -y -qq "${missing[@]}"; } >/tmp/agm-docker-apt.log 2>&1; then
            say "apt-get install ${missing[*]} failed: Docker cannot start, the compose test will skip; the log's tail:"
            tail -5 /tmp/agm-docker-apt.log
            return 0
        fi
    fi
    if docker info >/dev/null 2>&1; then
        say "an engine already answers ($(docker info --format '{{.ServerVersion}}' 2>/dev/null)); not starting one"
        return 0
    fi
    if [ "$(id -u)" -ne 0 ]; then
        say "dockerd needs root: Docker cannot start, the compose test will skip"
        return 0
    fi
    mkdir -p "$STATE"
    dockerd >"$STATE/dockerd.log" 2>&1 &
    echo $! >"$PIDFILE"
    for _ in $(seq 60); do
        if docker info >/dev/null 2>&1; then
            say "dockerd $(cat "$PIDFILE") started ($(docker info --format '{{.ServerVersion}}, {{.Driver}}')); pid file $PIDFILE"
            return 0
        fi
        kill -0 "$(cat "$PIDFILE")" 2>/dev/null || break
        sleep 1
    done
    say "dockerd did not come up: Docker cannot start, the compose test will skip; its log's tail:"
    tail -5 "$STATE/dockerd.log"
    stop >/dev/null
    return 0
}

stop() {
    [ -f "$PIDFILE" ] || { say "no dockerd of ours to stop"; return 0; }
    pid=$(cat "$PIDFILE")
    if kill -0 "$pid" 2>/dev/null; then
        kill "$pid"
        for _ in $(seq 30); do kill -0 "$pid" 2>/dev/null || break; sleep 1; done
        kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
        say "dockerd $pid stopped"
    fi
    rm -f "$PIDFILE"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *) echo "usage: $0 start|stop" >&2; exit 2 ;;
esac
