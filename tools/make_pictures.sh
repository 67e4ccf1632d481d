#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Regenerates the README's pictures: docs/images/attention.png and cloud.png (the demo ACT model,
# untrained weights, model/demo_model.hpp, on the bundled sample, through the Python package's
# Policy.save_pictures, the same files adapt3r-run --ply/--png writes, and tools/docs/pictures.py)
# and docs/images/sim_episode.png (one scripted episode of the simulated task: adapt3r-sim demos,
# replay --png, tools/docs/sim_strip.py). Installs what is missing (tools/install_deps.sh docs), builds a Release
# tree in build/pictures (ADAPT3R_BUILD_DIR overrides).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install_deps.sh docs
build=${ADAPT3R_BUILD_DIR:-build/pictures}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DADAPT3R_BUILD_TESTS=OFF -DADAPT3R_BUILD_BENCHMARKS=OFF \
      -DADAPT3R_BUILD_EXAMPLES=ON -DADAPT3R_BUILD_PYTHON=ON >/dev/null
cmake --build "$build" -j"$(nproc)" --target 02_sample_pipeline adapt3r_python adapt3r_python_files adapt3r-sim >/dev/null
"$build/examples/02_sample_pipeline" --head act --threads 1 --demo-dir "$build" data/sample/observation.safetensors >/dev/null
PYTHONPATH="$build/python" /usr/bin/python3 tools/docs/pictures.py "$build/demo_act.safetensors" \
  data/sample/observation.safetensors docs/images
"$build/sim/adapt3r-sim" demos --n 1 --seed 0 --out "$build/one_demo.hdf5" 2>/dev/null
rm -rf "$build/one_demo_frames"
"$build/sim/adapt3r-sim" replay "$build/one_demo.hdf5" --episode 0 --png "$build/one_demo_frames" >/dev/null
/usr/bin/python3 tools/docs/sim_strip.py "$build/one_demo_frames" docs/images/sim_episode.png
