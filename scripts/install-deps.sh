#!/usr/bin/env bash
# Installs the Debian packages rasr needs; does nothing when all are present.
#   install-deps.sh          the library, the tools and the demo (scripts/demo.sh); configuring
#                            the build also needs catch2 and python3, as the tests are configured
#   install-deps.sh --tests  also what only the tests use (scripts/test.sh): Slurm + munge for
#                            the cluster test, clang for the sanitizer pass, the Python bindings,
#                            and the --models set (the fetch-models test)
#   install-deps.sh --models just curl and CA certificates (scripts/fetch-models.sh)
# scripts/check-bare-machine.sh proves these lists on a bare Debian 12 root.
set -euo pipefail
packages=(
  build-essential cmake pkg-config ccache ninja-build
  libeigen3-dev libxtensor-dev libxtensor-blas-dev libopencv-dev
  libtorch-dev libdnnl-dev ocl-icd-opencl-dev libopenblas0-pthread libopenblas-dev
  libfmt-dev catch2 nlohmann-json3-dev libcli11-dev libzip-dev zlib1g-dev zip unzip python3
  libnlopt-cxx-dev libglpk-dev
)
model_packages=(curl ca-certificates)
test_packages=(
  "${model_packages[@]}"
  slurm-wlm munge
  clang-14 libclang-rt-14-dev
  pybind11-dev python3-dev python3-numpy python3-pytest  # the Python module (python/) and its pytest suite
)
case "${1:-}" in
  "") ;;
  --tests) packages+=("${test_packages[@]}") ;;
  --models) packages=("${model_packages[@]}") ;;
  *) echo "usage: install-deps.sh [--tests | --models]" >&2; exit 2 ;;
esac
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
