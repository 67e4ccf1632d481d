#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The main job: installs what is missing, builds (Release) and runs the committed TRAINED policy
# (data/models/lift_cube_act: Adapt3R encoder + ACT head, trained by tools/train/train_act.py on
# scripted demonstrations) closed loop in the simulated "lift the cube" task, in C++ through
# Policy::act: a few episodes on seeds it was not trained on, the success count, the policy's
# latency, and a PNG of the first episode with the points the encoder kept and their attention
# drawn over both cameras. No Python.
#   ADAPT3R_EPISODES=N     episodes (default 10)
#   ADAPT3R_THREADS=T      the policy's threads (default 2)
#   ADAPT3R_HEAD=act|baku|diffusion_policy   instead: the example pipeline with UNTRAINED demo
#                          weights of that head on the bundled sample observation (stages, chunk)
# Re-running only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install_deps.sh main
build=${ADAPT3R_BUILD_DIR:-build/release}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DADAPT3R_NATIVE=ON -DADAPT3R_BUILD_TESTS=OFF \
      -DADAPT3R_BUILD_BENCHMARKS=OFF -DADAPT3R_BUILD_EXAMPLES=ON -DADAPT3R_BUILD_PYTHON=OFF \
      -DADAPT3R_BUILD_SIM=ON >/dev/null
if [ -n "${ADAPT3R_HEAD:-}" ]; then
  cmake --build "$build" -j"$(nproc)" --target 02_sample_pipeline adapt3r-run >/dev/null
  exec "$build/examples/02_sample_pipeline" --head "$ADAPT3R_HEAD" --threads "${ADAPT3R_THREADS:-2}" \
    --demo-dir "$build" data/sample/observation.safetensors
fi
cmake --build "$build" -j"$(nproc)" --target adapt3r-sim adapt3r-run >/dev/null
model=data/models/lift_cube_act/model.safetensors
echo "adapt3r: the trained Adapt3R + ACT policy ($model, docs/training.md) lifting the cube in"
echo "adapt3r: the simulator, held-out seeds 5000.., driven by Policy::act at 20 Hz, in C++:"
"$build/sim/adapt3r-sim" eval --model "$model" --episodes "${ADAPT3R_EPISODES:-10}" --seed 5000 \
  --threads "${ADAPT3R_THREADS:-2}" --episode-png "$build/episode.png"
