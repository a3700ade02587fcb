#!/usr/bin/env bash
# Installs every Debian package the build, tests, benchmarks and peer scripts need.
# Idempotent: does nothing (and needs no network) when everything is already present.
# Usage: scripts/install-deps.sh [--with-peers]   (--with-peers adds the Python peer baselines)
set -euo pipefail

build_pkgs=(
  build-essential cmake pkg-config
  libeigen3-dev libnanoflann-dev libceres-dev libcereal-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libopenblas-dev libstb-dev nlohmann-json3-dev libcli11-dev
)
peer_pkgs=(python3-numpy python3-scipy python3-open3d python3-pot python3-torch libopenblas0-pthread)

want=("${build_pkgs[@]}")
if [[ "${1:-}" == "--with-peers" ]]; then want+=("${peer_pkgs[@]}"); fi

missing=()
for p in "${want[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
