#!/usr/bin/env bash
# Installs every Debian 12 package that ivm builds, tests and benchmarks with.
# Idempotent and non-interactive: when everything is present it only runs dpkg-query and exits.
# Usage (as root, or with sudo available): scripts/setup.sh
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ca-certificates
  clang libclang-rt-14-dev llvm          # libFuzzer and the sanitizers
  # mesh IO and exact predicates
  libopenmesh-dev libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libdraco-dev draco libtinygltf-dev nlohmann-json3-dev libstb-dev
  # volumes, threads, command line, images
  libopenvdb-dev libimath-dev libtbb-dev libcli11-dev libpng-dev
  # tests and benchmarks
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  # the peer tracer and the GPU backend (lavapipe runs Vulkan on the CPU)
  libembree-dev libvulkan-dev glslc mesa-vulkan-drivers vulkan-tools
  # real third-party test models (valid and deliberately broken)
  assimp-testmodels
)

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null || true)
  [ "$status" = "installed" ] || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
# A fresh machine has no package lists yet; refresh them once before the first install.
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup: done"
