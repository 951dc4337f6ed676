#!/usr/bin/env bash
# The containerized integration test: PostgreSQL + PostGIS, two cairn-server
# containers on its map and a client container (deploy/containers/compose.yaml
# + compose.test.yaml, run with podman-compose). The client ingests a
# simulated session through server A, localizes against both, fetches a
# region, then this script SIGKILLs server A and the client goes on with B.
# The client's exit status decides. Exit 77 (skipped, with the reason) where
# podman cannot run containers, unless CAIRN_REQUIRE_CONTAINERS=1.
set -euo pipefail
cd "$(dirname "$0")/.."
export CONTAINERS_CONF=${CONTAINERS_CONF:-$PWD/deploy/containers/containers.conf}
LIMIT_S=${CAIRN_CONTAINER_TEST_LIMIT_S:-900}
t0=$(date +%s)
say() { echo "test-containers: [$(( $(date +%s) - t0 )) s] $*"; }
skip() {
  if [ "${CAIRN_REQUIRE_CONTAINERS:-0}" = 1 ]; then echo "test-containers: FAILED: $1" >&2; exit 1; fi
  echo "test-containers: SKIPPED: $1" >&2
  exit 77
}

if ! command -v podman > /dev/null || ! command -v podman-compose > /dev/null; then
  if [ "$(id -u)" -eq 0 ] && command -v apt-get > /dev/null; then
    say "installing podman and podman-compose"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends podman podman-compose runc \
      catatonit iptables debootstrap netavark aardvark-dns > /dev/null 2>&1 || true
  fi
  command -v podman > /dev/null && command -v podman-compose > /dev/null ||
    skip "podman or podman-compose is not installed (apt-get install podman podman-compose)"
fi
podman info > /dev/null 2>&1 || skip "podman cannot run here: $(podman info 2>&1 | tail -1)"

scripts/build-images.sh
podman run --rm localhost/cairn-base:bookworm true > /dev/null 2>&1 ||
  skip "podman cannot start a container here: $(podman run --rm localhost/cairn-base:bookworm true 2>&1 | tail -1)"

P="cairn-it-$$"
export CAIRN_DB_PASSWORD="it-$(od -An -N8 -tx8 /dev/urandom | tr -d ' ')"
export CAIRN_PORT=$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
COMPOSE=(podman-compose -p "$P" -f deploy/containers/compose.yaml -f deploy/containers/compose.test.yaml)
logs() {
  for c in postgres server-a server-b client; do
    echo "----- $c -----"
    podman logs "${P}_${c}_1" 2>&1 | tail -40
  done
}
cleanup() { "${COMPOSE[@]}" down -v -t 5 > /dev/null 2>&1 || true; }
trap cleanup EXIT

say "starting postgres, server-a, server-b and the client (project $P)"
"${COMPOSE[@]}" up -d > "/tmp/$P-up.log" 2>&1 || { cat "/tmp/$P-up.log"; logs; exit 1; }
rm -f "/tmp/$P-up.log"
CLIENT="${P}_client_1"

deadline=$((t0 + LIMIT_S))
until podman logs "$CLIENT" 2>&1 | grep -q PHASE-1-DONE; do
  state=$(podman inspect --format '{{.State.Status}}' "$CLIENT" 2>/dev/null || echo missing)
  if [ "$state" = exited ] || [ "$state" = missing ]; then
    say "the client stopped before phase 1 was done"
    logs
    exit 1
  fi
  [ "$(date +%s)" -lt "$deadline" ] || { say "phase 1 took more than $LIMIT_S s"; logs; exit 1; }
  for s in server-a server-b; do  # a server that cannot start is restarted forever: stop early
    restarts=$(podman inspect --format '{{.RestartCount}}' "${P}_${s}_1" 2>/dev/null || echo 0)
    if [ "${restarts:-0}" -ge 5 ]; then
      say "$s keeps exiting ($restarts restarts)"
      logs
      exit 1
    fi
  done
  sleep 1
done
say "phase 1 done (ingest, commit, localize on both servers, fetch); SIGKILL server-a"
podman kill --signal KILL "${P}_server-a_1" > /dev/null
podman update --restart-policy no "${P}_server-a_1" > /dev/null 2>&1 || true

remaining=$((deadline - $(date +%s)))
rc=$(timeout "$remaining" podman wait "$CLIENT" || echo timeout)
podman logs "$CLIENT" 2>&1 | grep 'client-scenario' | sed 's/^/  /'
if [ "$rc" != 0 ]; then
  say "FAILED: the client exited with $rc"
  logs
  exit 1
fi
say "PASSED: the client's scenario held against two servers and survived losing one"
