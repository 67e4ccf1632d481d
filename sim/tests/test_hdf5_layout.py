#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""adapt3r-sim's demonstrations read back with h5py in robomimic's layout (the datasets, dtypes
and shapes the authors' loaders read, docs/sim.md), `replay` writes each stored frame as a PNG
of the stored pixels, and `obs` writes an observation file.

    /usr/bin/python3 sim/tests/test_hdf5_layout.py path/to/adapt3r-sim
"""
import json
import os
import subprocess
import sys
import tempfile

import h5py
import numpy as np
from PIL import Image


def main():
    sim = sys.argv[1]
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "demos.hdf5")
        r = subprocess.run([sim, "demos", "--n", "3", "--seed", "7", "--out", path], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert "expert success" in r.stdout and "episode 3/3" in r.stderr, (r.stdout, r.stderr)
        with h5py.File(path, "r") as f:
            data = f["data"]
            demos = sorted(data.keys(), key=lambda k: int(k.split("_")[1]))
            assert demos and demos == [f"demo_{i}" for i in range(len(demos))], demos
            assert json.loads(data.attrs["env_args"])["env_name"] == "adapt3r_lift_cube"
            total = 0
            for name in demos:
                g = data[name]
                T = int(g.attrs["num_samples"])
                total += T
                assert g["actions"].shape == (T, 4) and g["actions"].dtype == np.float64
                assert np.all(np.abs(g["actions"][()]) <= 1.0)
                assert g["dones"].shape == (T,) and g["dones"][-1] == 1 and g["dones"][:-1].sum() == 0
                assert g["rewards"][-1] == 1.0
                assert g["states"].shape[0] == T
                obs = g["obs"]
                for cam in ("agentview", "robot0_eye_in_hand"):
                    assert obs[f"{cam}_image"].shape == (T, 128, 128, 3) and obs[f"{cam}_image"].dtype == np.uint8
                    assert obs[f"{cam}_depth"].shape == (T, 128, 128, 1) and obs[f"{cam}_depth"].dtype == np.uint16
                    K = obs[f"{cam}_intrinsic"][()]
                    assert K.shape == (T, 3, 3) and K.dtype == np.float64
                    assert np.all(K[:, 0, 2] == 64) and np.all(K[:, 1, 2] == 64)
                    E = obs[f"{cam}_extrinsic"][()]
                    assert E.shape == (T, 4, 4) and np.allclose(E[:, :3, :3] @ E[:, :3, :3].transpose(0, 2, 1),
                                                                np.eye(3), atol=1e-9)
                    assert (obs[f"{cam}_depth"][()] > 0).mean() > 0.9  # the table fills the views
                assert obs["robot0_eef_pos"].shape == (T, 3) and obs["robot0_gripper_qpos"].shape == (T, 2)
                hand, inv = obs["hand_mat"][()], obs["hand_mat_inv"][()]
                assert hand.dtype == np.float32 and inv.dtype == np.float32
                assert np.allclose(hand[:, :3, 3], obs["robot0_eef_pos"][()], atol=1e-6)
                assert np.allclose(np.einsum("tij,tjk->tik", hand.astype(np.float64), inv.astype(np.float64)),
                                   np.eye(4), atol=1e-5)
            assert int(data.attrs["total"]) == total
            first = data["demo_0"]["obs"]["agentview_image"][()]

        pngs = os.path.join(tmp, "png")
        r = subprocess.run([sim, "replay", path, "--episode", "0", "--png", pngs], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        files = sorted(os.listdir(pngs))
        assert len(files) == 2 * first.shape[0], files
        assert np.array_equal(np.asarray(Image.open(os.path.join(pngs, "agentview_0000.png"))), first[0])

        r = subprocess.run([sim, "replay", path, "--episode", "99", "--png", pngs], capture_output=True, text=True)
        assert r.returncode == 1 and "no dataset /data/demo_99/obs/agentview_image" in r.stderr, r.stderr
        r = subprocess.run([sim, "replay", os.path.join(tmp, "missing.hdf5"), "--episode", "0", "--png", pngs],
                           capture_output=True, text=True)
        assert r.returncode == 1 and "missing.hdf5" in r.stderr, r.stderr

        o = os.path.join(tmp, "obs.safetensors")
        r = subprocess.run([sim, "obs", "--seed", "3", "--out", o], capture_output=True, text=True)
        assert r.returncode == 0 and os.path.getsize(o) > 100000, r.stderr
    print("hdf5 layout, replay and obs: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
