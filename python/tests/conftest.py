# SPDX-License-Identifier: MIT
"""Fixtures of the Python package's tests: seeded authors'-format checkpoints (the configurations
of tests/policy/test_policy_e2e.py, one per head at 64x64), exported with
tools/export_checkpoint.py, and an observation file for each. Run by CTest (test_python) with
PYTHONPATH=<build>/python, ADAPT3R_RUN=<adapt3r-run> and ADAPT3R_SOURCE_DIR."""
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

ROOT = os.environ.get("ADAPT3R_SOURCE_DIR") or os.path.dirname(
    os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, os.path.join(ROOT, "tests", "policy"))

import test_policy_e2e as cases  # noqa: E402
from reference import st_io  # noqa: E402

# One small configuration per head (64x64 images, so each test runs in milliseconds).
HEADS = {"act": "act_mimicgen_pos_ln", "baku": "baku_mimicgen_none", "diffusion_policy": "dp_mimicgen_c16_ema",
         # the configurations beyond the defaults (configs.md): absolute 6-D actions in the hand
         # frame; three non-square cameras with per-point RGB and real lenses
         "baku_abs_rot6d_eecf": "baku_mimicgen_abs_rot6d_eecf", "act_three_cam_lens": "act_libero_three_cam_rgb_lens"}


class Case:
    def __init__(self, name, pth, model, obs, obs_tensors):
        self.name, self.pth, self.model, self.obs, self.obs_tensors = name, pth, model, obs, obs_tensors


@pytest.fixture(scope="session")
def adapt3r_run():
    path = os.environ.get("ADAPT3R_RUN")
    if not path:
        pytest.fail("ADAPT3R_RUN must name the adapt3r-run executable (CTest sets it)")
    return path


@pytest.fixture(scope="session")
def models(tmp_path_factory):
    torch.set_num_threads(1)
    out = {}
    d = tmp_path_factory.mktemp("models")
    for k, (head, name) in enumerate(HEADS.items()):
        c = cases.CASES[name]
        seed = 2000 + k
        _, _, _, ckpt = cases.build_checkpoint(name, c, seed)
        pth = str(d / f"{name}.pth")
        model = str(d / f"{name}.safetensors")
        torch.save(ckpt, pth)
        cmd = [sys.executable, os.path.join(ROOT, "tools", "export_checkpoint.py"), pth, model]
        if c.get("weights"):
            cmd += ["--weights", c["weights"]]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        loaded = st_io.load(model)
        pol = __import__("json").loads(loaded[1]["adapt3r.config"])["policy"]
        tensors, _ = cases.observation(c, loaded, pol["chunk_size"], pol["action_dim"], seed)
        obs = str(d / f"{name}.obs.safetensors")
        st_io.save(obs, tensors, {"description": f"python tests {name}"})
        out[head] = Case(name, pth, model, obs, {k2: np.asarray(v) for k2, v in tensors.items()})
    return out
