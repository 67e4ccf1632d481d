# SPDX-License-Identifier: MIT
"""python3 -m adapt3r.check: PASS on each head's generated checkpoint, FAIL naming the stage when
the exported model was corrupted after export, exit 2 on a missing file."""
import subprocess
import sys

import numpy as np
import pytest

from adapt3r import check
from conftest import HEADS, cases, st_io


def weights_of(case):
    return cases.CASES[case.name].get("weights") or "raw"


@pytest.mark.parametrize("head", list(HEADS))
def test_a_generated_checkpoint_passes_every_stage(models, capsys, head):
    case = models[head]
    assert check.main(["--ckpt", case.pth, "--obs", case.obs, "--weights", weights_of(case)]) == 0
    out = capsys.readouterr().out
    assert out.rstrip().endswith("PASS")
    for stage in ("points (world frame)", "mask", "FPS selected set", "attention", "z (perception token)",
                  "normalised actions", "| actions |"):
        assert stage in out, stage
    assert "DIVERGES" not in out


def test_a_model_corrupted_after_export_fails_at_the_first_stage_it_changes(models, capsys, tmp_path):
    case = models["act"]
    tensors, meta = st_io.load(case.model)
    name = "encoder.pointcloud_extractor.K_mlp.0.weight"  # the pooling's keys: attention first
    tensors[name] = (tensors[name] * np.float32(1.5)).astype(tensors[name].dtype)
    bad = str(tmp_path / "corrupted.safetensors")
    st_io.save(bad, tensors, meta)
    assert check.main(["--ckpt", case.pth, "--obs", case.obs, "--model", bad]) == 1
    out = capsys.readouterr().out
    assert "FAIL: first divergent stage: attention" in out
    assert "| mask | 0 |" in out  # the stages before it still agree


def test_the_command_line_reports_a_missing_file_with_exit_2(models, tmp_path):
    r = subprocess.run([sys.executable, "-m", "adapt3r.check", "--ckpt", str(tmp_path / "none.pth"),
                        "--obs", models["act"].obs], capture_output=True, text=True)
    assert r.returncode == 2 and "none.pth: no such file" in r.stderr
