#!/usr/bin/env bash
# Installs the Debian packages rasr needs; does nothing when all are present.
#   install-deps.sh          the torch-free library and tools and the demo (scripts/demo.sh):
#                            configuring the build also needs catch2 and python3, as the tests are
#                            configured. OpenCV is just its core, imgproc and imgcodecs modules
#                            (cmake/rasrFindOpenCV.cmake finds them without libopencv-dev).
#   install-deps.sh --torch  also LibTorch and oneDNN: the backbone, the navigator, head training
#   install-deps.sh --tests  --torch plus what only the tests use (scripts/test.sh): Slurm + munge
#                            for the cluster test, clang for the sanitizer pass, the Python
#                            bindings, and the --models set (the fetch-models test)
#   install-deps.sh --models just curl, CA certificates and git (scripts/fetch-models.sh:
#                            downloads, and the heads' git blob ids)
# scripts/check-bare-machine.sh proves these lists on a bare Debian 12 root.
set -euo pipefail
packages=(
  build-essential cmake pkg-config ccache ninja-build
  libeigen3-dev libxtensor-dev libxtensor-blas-dev libopenblas0-pthread libopenblas-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev
  libfmt-dev catch2 nlohmann-json3-dev libcli11-dev libzip-dev zlib1g-dev zip unzip python3
  libnlopt-cxx-dev libglpk-dev
)
# Debian's dnnl CMake config asks for OpenCL, which libdnnl-dev only recommends.
torch_packages=(libtorch-dev libdnnl-dev ocl-icd-opencl-dev)
model_packages=(curl ca-certificates git)
test_packages=(
  "${torch_packages[@]}" "${model_packages[@]}"
  slurm-wlm munge
  clang-14 libclang-rt-14-dev
  pybind11-dev python3-dev python3-numpy python3-pytest  # the Python module (python/) and its pytest suite
)
case "${1:-}" in
  "") ;;
  --torch) packages+=("${torch_packages[@]}") ;;
  --tests) packages+=("${test_packages[@]}") ;;
  --models) packages=("${model_packages[@]}") ;;
  *) echo "usage: install-deps.sh [--torch | --tests | --models]" >&2; exit 2 ;;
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
