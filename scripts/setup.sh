#!/usr/bin/env bash
# Installs every Debian package Cairn needs. Idempotent and non-interactive:
# packages already present are skipped; `apt-get update` runs only when
# something is missing. Safe to run on every build.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libdraco-dev draco libeigen3-dev
  libpcl-dev libspdlog-dev libfmt-dev libhnswlib-dev libsqlite3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev
  libyaml-cpp-dev libembree-dev libnanoflann-dev libzstd-dev libtbb-dev
  python3-numpy python3-grpcio python3-protobuf python3-matplotlib
  python3-torch libopenblas0-pthread
  libpqxx-dev postgresql-15 postgresql-15-postgis-3 procps
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup: done"
