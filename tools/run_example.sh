#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The main job: installs what is missing, builds the example pipeline (Release) and runs it on
# the bundled sample observation (deprojection, frames, crops, Fourier encoding; later issues
# extend it to the whole policy). Re-running only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install_deps.sh main
build=${ADAPT3R_BUILD_DIR:-build/release}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DADAPT3R_BUILD_TESTS=OFF \
      -DADAPT3R_BUILD_BENCHMARKS=OFF -DADAPT3R_BUILD_EXAMPLES=ON >/dev/null
cmake --build "$build" -j"$(nproc)" --target 02_sample_pipeline >/dev/null
"$build/examples/02_sample_pipeline" data/sample/observation.safetensors
