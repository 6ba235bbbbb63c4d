#!/usr/bin/env bash
# Installs the Debian 12 packages packtree needs, only those that are missing (idempotent),
# then configures and builds into ${PACKTREE_BUILD_DIR:-build}. Run as root (or with sudo).
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(build-essential cmake git pkg-config
          libeigen3-dev libtbb-dev libhdf5-dev libopencv-dev
          libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev libbullet-dev
          libssl-dev libopenmpi-dev openmpi-bin
          python3-dev pybind11-dev python3-pybind11 python3-numpy python3-pytest python3-h5py
          clang libclang-rt-14-dev)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

build_dir=${PACKTREE_BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build "$build_dir" -j"$(nproc)"
