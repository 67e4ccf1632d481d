#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The main job: installs what is missing, builds the example pipeline (Release) and runs a whole
# Adapt3R policy (encoder + ACT head; ADAPT3R_HEAD=baku|diffusion_policy for the others) on the
# bundled sample observation with UNTRAINED demo weights, which the example writes into the build
# folder on first run. Prints the encoder's stages, the action chunk and the latency. No Python.
# Re-running only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install_deps.sh main
build=${ADAPT3R_BUILD_DIR:-build/release}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DADAPT3R_NATIVE=ON -DADAPT3R_BUILD_TESTS=OFF \
      -DADAPT3R_BUILD_BENCHMARKS=OFF -DADAPT3R_BUILD_EXAMPLES=ON >/dev/null
cmake --build "$build" -j"$(nproc)" --target 02_sample_pipeline adapt3r-run >/dev/null
"$build/examples/02_sample_pipeline" --head "${ADAPT3R_HEAD:-act}" --threads "${ADAPT3R_THREADS:-2}" \
  --demo-dir "$build" data/sample/observation.safetensors
