#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Installs the Debian packages adapt3r needs for a job, only those that are missing.
#   tools/install_deps.sh main    build and run the example pipeline and the trained policy in
#                                 the simulator (MuJoCo, HDF5, stb for PNG)
#   tools/install_deps.sh test    everything the test suite runs (compilers, fuzzers, PyTorch,
#                                 the Python package's pybind11 and pytest, stb for PNG, the
#                                 simulator's MuJoCo and HDF5)
#   tools/install_deps.sh bench   the test set plus the benchmark peers (Open3D, PCL) and matplotlib
#                                 (bench/scaling.py's plot)
#   tools/install_deps.sh docs    the test set plus matplotlib (tools/make_pictures.sh)
# Idempotent and quiet when everything is present; needs root (or sudo) only to install.
set -euo pipefail

job=${1:-test}
main_pkgs=(cmake make g++ libeigen3-dev libnanoflann-dev libmujoco-dev libhdf5-dev libstb-dev)
test_pkgs=("${main_pkgs[@]}" clang clang-format libclang-rt-14-dev doctest-dev libbenchmark-dev libopenblas-dev qemu-user g++-s390x-linux-gnu
           g++-aarch64-linux-gnu g++-arm-linux-gnueabihf
           python3 python3-numpy python3-torch python3-torchvision
           python3-dev pybind11-dev python3-pytest python3-pil python3-h5py)
case "$job" in
  main) pkgs=("${main_pkgs[@]}") ;;
  test) pkgs=("${test_pkgs[@]}") ;;
  bench) pkgs=("${test_pkgs[@]}" python3-open3d libpcl-dev python3-matplotlib) ;;
  docs) pkgs=("${test_pkgs[@]}" python3-matplotlib) ;;
  *) echo "usage: $0 main|test|bench|docs" >&2; exit 2 ;;
esac

missing=()
for p in "${pkgs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "adapt3r: installing missing Debian packages: ${missing[*]}"
as_root=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "adapt3r: run as root (or install sudo) to install ${missing[*]}" >&2; exit 1; }
  as_root=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
