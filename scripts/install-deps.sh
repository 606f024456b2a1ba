#!/usr/bin/env bash
# Installs the Debian packages rasr needs; does nothing when all are present.
set -euo pipefail
packages=(
  build-essential cmake pkg-config ccache
  libeigen3-dev libxtensor-dev libxtensor-blas-dev libopencv-dev
  libtorch-dev libdnnl-dev ocl-icd-opencl-dev libopenblas0-pthread libopenblas-dev
  libfmt-dev catch2 nlohmann-json3-dev libcli11-dev libzip-dev zlib1g-dev zip unzip python3
  libnlopt-cxx-dev libglpk-dev ninja-build
  slurm-wlm munge
  clang-14 libclang-rt-14-dev
  pybind11-dev python3-dev python3-numpy python3-pytest  # the Python module (python/) and its pytest suite
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "rasr: installing missing Debian packages: ${missing[*]}" >&2
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
