#!/usr/bin/env bash
# Installs the Debian 12 packages kdsm builds and tests with, skipping those present.
# Non-interactive; runs apt-get update only when something is missing.
set -euo pipefail

packages=(
  g++ cmake ninja-build pkg-config
  libeigen3-dev libtinygltf-dev libopenvdb-dev libboost-iostreams-dev libtet1.5-dev zlib1g-dev libpng-dev
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers vulkan-tools glslang-tools
  libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev libtorch-dev libopenmesh-dev libsuitesparse-dev
  python3-numpy python3-scipy python3-vtk9
  slurm-wlm munge
  clang libclang-rt-14-dev
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "deps: all ${#packages[@]} packages present"
  exit 0
fi

sudo=""
if [ "$(id -u)" != 0 ]; then
  command -v sudo >/dev/null || { echo "deps: need root (or sudo) to install: ${missing[*]}" >&2; exit 1; }
  sudo="sudo"
fi
echo "deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
