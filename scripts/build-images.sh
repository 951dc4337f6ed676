#!/usr/bin/env bash
# Builds Cairn's container images with podman, with no registry:
#   localhost/cairn-base:bookworm   Debian 12 minbase from the Debian mirror (debootstrap), with security sources
#   localhost/cairn-server:latest   cairn-server + cairn CLI, runtime libraries only, user 10001
#   localhost/cairn-postgres:15     PostgreSQL 15 + PostGIS 3
#   localhost/cairn-client:latest   the integration test's client (CLI, simulator, scenario)
# The binaries come from the build folder (scripts/build.sh; BUILD_DIR,
# default build/). The base is made once (remove it with
# `podman rmi localhost/cairn-base:bookworm` to refresh it); layers are
# cached, so a second run with nothing changed takes seconds.
# Usage: scripts/build-images.sh [--no-client]
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BUILD_DIR=${BUILD_DIR:-build}
CLIENT=1
[ "${1:-}" = --no-client ] && CLIENT=0
export CONTAINERS_CONF=${CONTAINERS_CONF:-$ROOT/deploy/containers/containers.conf}
MIRROR=${CAIRN_DEBIAN_MIRROR:-http://deb.debian.org/debian}
SECURITY=${CAIRN_DEBIAN_SECURITY:-http://deb.debian.org/debian-security}
BASE=localhost/cairn-base:bookworm
t0=$(date +%s)
say() { echo "build-images: [$(( $(date +%s) - t0 )) s] $*"; }

need=()
for tool in podman:podman debootstrap:debootstrap runc:runc catatonit:catatonit iptables:iptables strip:binutils; do
  command -v "${tool%%:*}" > /dev/null 2>&1 || [ -x "/usr/libexec/podman/${tool%%:*}" ] || need+=("${tool##*:}")
done
if [ ${#need[@]} -gt 0 ]; then
  [ "$(id -u)" -eq 0 ] || { echo "build-images: install ${need[*]} (needs root)" >&2; exit 1; }
  say "installing ${need[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q --no-install-recommends "${need[@]}" > /dev/null 2>&1 ||
    { apt-get update -q > /dev/null && apt-get install -y -q --no-install-recommends "${need[@]}" > /dev/null; }
fi
for bin in server/cairn-server client/cli/cairn tools/cairn-sim; do
  [ -x "$BUILD_DIR/$bin" ] || { echo "build-images: $BUILD_DIR/$bin is missing: run scripts/build.sh first" >&2; exit 1; }
done

if ! podman image exists "$BASE"; then
  say "making $BASE with debootstrap from $MIRROR (once; about a minute)"
  rootfs=$(mktemp -d /var/tmp/cairn-base.XXXXXX)
  trap 'rm -rf "$rootfs"' EXIT
  debootstrap --variant=minbase bookworm "$rootfs" "$MIRROR" > "$rootfs.log" 2>&1 ||
    { tail -20 "$rootfs.log" >&2; exit 1; }
  rm -f "$rootfs.log" "$rootfs/etc/apt/sources.list"
  cat > "$rootfs/etc/apt/sources.list.d/debian.sources" <<SOURCES
Types: deb
URIs: $MIRROR
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: $SECURITY
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SOURCES
  # Images stay small: no downloaded package files, no recommends.
  printf 'APT::Install-Recommends "false";\nAPT::Install-Suggests "false";\n' > "$rootfs/etc/apt/apt.conf.d/90cairn"
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
  tar -C "$rootfs" -c . | podman import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["/bin/bash"]' --quiet - "$BASE" > /dev/null
  rm -rf "$rootfs"
  trap - EXIT
else
  say "$BASE exists (debootstrapped $(podman image inspect --format '{{.Created}}' "$BASE" | cut -c1-10))"
fi

# The build context: stripped binaries, config and scripts. Identical
# inputs give identical files, so podman's layer cache holds.
CTX="$BUILD_DIR/containers/context"
mkdir -p "$CTX/bin" "$CTX/config" "$CTX/scripts"
for bin in server/cairn-server client/cli/cairn tools/cairn-sim; do
  strip --strip-debug -o "$CTX/bin/$(basename "$bin").new" "$BUILD_DIR/$bin"
  if cmp -s "$CTX/bin/$(basename "$bin").new" "$CTX/bin/$(basename "$bin")"; then
    rm "$CTX/bin/$(basename "$bin").new"
  else
    mv "$CTX/bin/$(basename "$bin").new" "$CTX/bin/$(basename "$bin")"
  fi
done
cp deploy/containers/cairn-server.yaml "$CTX/config/"
cp deploy/containers/scripts/*.sh "$CTX/scripts/"

build() {  # build NAME CONTAINERFILE [ARGS...]
  local name=$1 file=$2; shift 2
  say "building $name"
  podman build --quiet --network=host --format docker --layers --build-arg BASE="$BASE" "$@" \
    -f "deploy/containers/$file" -t "$name" "$CTX" > /dev/null
}
build localhost/cairn-server:latest server.Containerfile
# A library the binaries need but the image lacks fails here, by name, not
# at the first container start.
missing=$(podman run --rm --network=none --entrypoint /usr/bin/ldd localhost/cairn-server:latest \
  /usr/local/bin/cairn-server /usr/local/bin/cairn | grep 'not found' | sort -u || true)
if [ -n "$missing" ]; then
  echo "build-images: the server image lacks libraries (add their packages to server.Containerfile):" >&2
  echo "$missing" >&2
  exit 1
fi
build localhost/cairn-postgres:15 postgres.Containerfile
if [ "$CLIENT" = 1 ]; then
  build localhost/cairn-client:latest client.Containerfile --build-arg SERVER_IMAGE=localhost/cairn-server:latest
  missing=$(podman run --rm --network=none --entrypoint /usr/bin/ldd localhost/cairn-client:latest \
    /usr/local/bin/cairn-sim | grep 'not found' | sort -u || true)
  [ -z "$missing" ] || { echo "build-images: the client image lacks: $missing" >&2; exit 1; }
fi
podman images --format '{{.Repository}}:{{.Tag}} {{.Size}}' | grep '/cairn-' | sed 's/^/build-images: /'
say "done"
