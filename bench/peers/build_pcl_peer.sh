#!/bin/sh
# SPDX-License-Identifier: MIT
# Builds bench/peers/fps_pcl against Debian's PCL 1.13 (apt-get install -y libpcl-dev).
# Called by bench/compare_fps.py; never part of the library build.
# Usage: build_pcl_peer.sh <output binary>
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-"$here/fps_pcl"}
# pcl_filters' .pc file pulls in PCL's other modules and their flags (Eigen, Boost, FLANN).
flags=$(pkg-config --cflags --libs pcl_filters pcl_common)
# shellcheck disable=SC2086
${CXX:-g++} -std=c++17 -O2 "$here/fps_pcl.cpp" -o "$out" $flags
echo "$out"
