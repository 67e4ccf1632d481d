#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""tools/train/train_act.py end to end on a tiny run: demonstrations from adapt3r-sim, a few
training steps, the checkpoint in the authors' layout, its export loaded by adapt3r-run, and the
C++ actions on the tool's parity observation within 1e-5 of what the tool's torch modules
computed (the same check the committed model passes, here on a model trained seconds ago).

  /usr/bin/python3 sim/tests/test_train_act.py ADAPT3R_SIM ADAPT3R_RUN
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
from reference import st_io  # noqa: E402


def main():
    sim, run = sys.argv[1], sys.argv[2]
    with tempfile.TemporaryDirectory() as tmp:
        demos = os.path.join(tmp, "demos.hdf5")
        subprocess.run([sim, "demos", "--n", "2", "--seed", "0", "--out", demos], check=True, capture_output=True)
        out = os.path.join(tmp, "run")
        r = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "train", "train_act.py"), "--demos", demos,
                            "--out", out, "--epochs", "2", "--batch-size", "8", "--warmup", "2", "--workers", "1"],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        ckpt = torch.load(os.path.join(out, "policy.pth"))
        assert set(ckpt) >= {"model", "config", "norm_stats"}, sorted(ckpt)
        names = ckpt["model"].keys()
        for prefix in ("encoder.backbone.", "encoder.feature_pyramid.", "encoder.pointcloud_extractor.",
                       "encoder.lowdim_encoder.", "act_model.transformer.", "act_model.encoder."):
            assert any(k.startswith(prefix) for k in names), prefix
        pol = ckpt["config"]["algo"]["policy"]
        assert pol["_target_"] == "adapt3r.algos.act.ACT"
        # The execution the tool chooses for this task travels in the authors' keys to the model file.
        assert (pol["temporal_agg"], pol["action_horizon"]) == (False, 1), (pol["temporal_agg"], pol["action_horizon"])
        # The tool re-exports with the unchanged exporter; the exporter run by hand gives the same file.
        again = os.path.join(tmp, "again.safetensors")
        subprocess.run([sys.executable, os.path.join(ROOT, "tools", "export_checkpoint.py"),
                        os.path.join(out, "policy.pth"), again], check=True, capture_output=True)
        with open(again, "rb") as a, open(os.path.join(out, "model.safetensors"), "rb") as b:
            assert a.read() == b.read(), "the exporter's output differs from the tool's model.safetensors"
        res = os.path.join(tmp, "res.safetensors")
        subprocess.run([run, "--model", again, "--obs", os.path.join(out, "parity_observation.safetensors"),
                        "--out", res, "--stages"], check=True, capture_output=True)
        got, _ = st_io.load(res)
        _, meta = st_io.load(again)
        exported = json.loads(meta["adapt3r.config"])["policy"]
        assert (exported["temporal_agg"], exported["action_horizon"]) == (False, 1), exported
        want, _ = st_io.load(os.path.join(out, "parity_expected.safetensors"))
        assert np.array_equal(got["fps_indices"], want["fps_indices"])
        err = np.abs(got["actions"].astype(np.float64) - want["actions"]).max() / np.abs(want["actions"]).max()
        assert err <= 1e-5, f"relative error of the actions {err:.3g} > 1e-5"
        print(f"train_act: 2 demos, 2 epochs; C++ vs the tool's torch modules: actions {err:.2e} relative, "
              f"FPS identical")


if __name__ == "__main__":
    main()
