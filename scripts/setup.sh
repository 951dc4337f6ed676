#!/usr/bin/env bash
# Installs every Debian package Cairn needs. Idempotent and non-interactive:
# packages already present are skipped; `apt-get update` runs only when
# something is missing. Safe to run on every build. Also, best effort, the
# npm packages of the Kubernetes manifest check (deploy/k8s/validate).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)

# deploy/k8s/validate/node_modules for tests/k8s_validate.sh, when npm is
# here and they are missing or not the locked versions. A failure (offline)
# only warns: the test then tries once more and is skipped.
k8s_validate_packages() {
  local dir=$ROOT/deploy/k8s/validate
  [ -f "$dir/package-lock.json" ] || return 0
  if ! command -v npm >/dev/null 2>&1; then
    echo "setup: npm not found; tests/k8s_validate.sh will be skipped"
    return 0
  fi
  npm ls --prefix "$dir" --depth=0 >/dev/null 2>&1 && return 0
  echo "setup: npm ci --prefix deploy/k8s/validate"
  if npm ci --prefix "$dir" --no-audit --no-fund --loglevel=error \
      --fetch-retries=1 --fetch-retry-mintimeout=2000 --fetch-retry-maxtimeout=10000; then
    echo "setup: deploy/k8s/validate packages installed"
  else
    echo "setup: warning: npm ci in deploy/k8s/validate failed; tests/k8s_validate.sh will retry or skip" >&2
  fi
}

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libdraco-dev draco libeigen3-dev
  libpcl-dev libspdlog-dev libfmt-dev libhnswlib-dev libsqlite3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev
  libyaml-cpp-dev libembree-dev libnanoflann-dev libzstd-dev libtbb-dev
  python3-numpy python3-grpcio python3-protobuf python3-matplotlib python3-zstandard
  python3-torch libopenblas0-pthread
  libpqxx-dev postgresql-15 postgresql-15-postgis-3 procps
  libjwt-dev openssl faketime libcpp-httplib-dev prometheus clang
  sqlite3 iproute2 iptables
  libopencv-dev opencv-doc
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  k8s_validate_packages
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
k8s_validate_packages
echo "setup: done"
