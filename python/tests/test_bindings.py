# SPDX-License-Identifier: MIT
"""The Python package against adapt3r-run (the C++ executable), bit for bit, and its own claims:
zero-copy views, the GIL released, errors and statuses, the pictures."""
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from PIL import Image

import adapt3r
from conftest import st_io


def run_cpp(adapt3r_run, case, tmp_path, *extra):
    out = str(tmp_path / "out.safetensors")
    subprocess.run([adapt3r_run, "--model", case.model, "--obs", case.obs, "--out", out, "--stages", *extra],
                   check=True, capture_output=True, text=True)
    tensors, meta = st_io.load(out)
    tensors["status"] = meta["status"]
    return tensors


@pytest.mark.parametrize("head", ["act", "baku", "diffusion_policy"])
def test_chunk_and_stages_equal_adapt3r_run_bit_for_bit(models, adapt3r_run, tmp_path, head):
    case = models[head]
    cpp = run_cpp(adapt3r_run, case, tmp_path)
    policy = adapt3r.Policy.load(case.model)
    assert policy.head_type == head
    obs = adapt3r.load_observation(case.obs, policy)
    chunk, status = policy.predict_chunk(obs)
    assert status.name == cpp["status"] and status.usable  # (DP's cloud has too_few_points)
    assert chunk.dtype == np.float32 and chunk.shape == (policy.chunk_size, policy.action_dim)
    assert np.array_equal(chunk, cpp["actions"])
    stages = policy.encode(obs)
    assert stages["status"] == status
    assert np.array_equal(stages["z"], cpp["z"])
    assert np.array_equal(stages["points_world"], cpp["points"])
    assert np.array_equal(stages["mask"], cpp["mask"])
    assert np.array_equal(stages["fps_indices"], cpp["fps_indices"])
    assert np.array_equal(stages["attention"], cpp["attention"])
    assert stages["kept_points"] == int(cpp["mask"].sum())
    # From a dict of the same arrays: the same bits.
    chunk2, _ = policy.predict_chunk(adapt3r.Observation(case.obs_tensors))
    assert np.array_equal(chunk2, chunk)


def test_act_aggregates_like_cpp_and_reset_starts_an_episode(models):
    case = models["act"]
    policy = adapt3r.Policy.load(case.model)
    assert policy.temporal_agg
    obs = adapt3r.load_observation(case.obs, policy)
    chunk, _ = policy.predict_chunk(obs)
    policy.reset()
    first, status = policy.act(obs)
    assert status == adapt3r.Status.ok
    # The first step after a reset averages one prediction: row 0 of the chunk.
    assert np.array_equal(first, chunk[0])
    second, _ = policy.act(obs)
    assert not np.array_equal(second, first)
    policy.reset()
    again, _ = policy.act(obs)
    assert np.array_equal(again, first)


def test_arrays_of_the_right_dtype_are_viewed_not_copied(models):
    t = models["act"].obs_tensors
    obs = adapt3r.Observation(t)
    for name, arr in t.items():
        if name == "task_id":
            assert not obs.is_view(name)  # held by value
            continue
        assert obs.is_view(name), name
        assert obs[name].__array_interface__["data"][0] == arr.__array_interface__["data"][0], name


def test_other_dtypes_and_layouts_are_copied_and_give_the_same_actions(models):
    case = models["act"]
    policy = adapt3r.Policy.load(case.model)
    ref, _ = policy.predict_chunk(adapt3r.Observation(case.obs_tensors))
    t = dict(case.obs_tensors)
    t["intrinsics"] = t["intrinsics"].astype(np.float64)  # float64: converted
    t["rgb"] = np.asfortranarray(t["rgb"])                 # not C order: copied
    obs = adapt3r.Observation(t)
    assert not obs.is_view("intrinsics") and obs["intrinsics"].dtype == np.float32
    assert not obs.is_view("rgb")
    assert obs.is_view("extrinsics")
    chunk, status = policy.predict_chunk(obs)
    assert status == adapt3r.Status.ok and np.array_equal(chunk, ref)


def test_a_loaded_observation_views_the_file_read_only(models):
    obs = adapt3r.load_observation(models["act"].obs)
    assert all(obs.is_view(k) for k in obs.keys() if k != "task_id")
    with pytest.raises(ValueError):
        obs["rgb"][0, 0, 0, 0] = 1


def test_observation_save_round_trips(models, tmp_path):
    t = models["baku"].obs_tensors
    path = str(tmp_path / "o.safetensors")
    adapt3r.Observation(t).save(path)
    back = adapt3r.load_observation(path)
    assert sorted(back.keys()) == sorted(t.keys())
    for k, v in t.items():
        assert np.array_equal(back[k], v), k


def test_the_gil_is_released_while_cpp_runs(models):
    """Two threads share one Policy. Each records the perf_counter interval of its calls: had a
    call held the GIL, the other thread could not have run Python code inside it, so no two
    intervals could overlap. Each thread has its own workspace, so both get the same bits."""
    case = models["act"]
    policy = adapt3r.Policy.load(case.model)
    obs = adapt3r.load_observation(case.obs, policy)
    expected, _ = policy.predict_chunk(obs)
    intervals = {0: [], 1: []}
    results = {0: [], 1: []}

    def worker(k):
        for _ in range(20):
            t0 = time.perf_counter()
            chunk, status = policy.predict_chunk(obs)
            intervals[k].append((t0, time.perf_counter()))
            results[k].append((chunk, status))

    threads = [threading.Thread(target=worker, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    overlaps = sum(1 for a0, a1 in intervals[0] for b0, b1 in intervals[1] if a0 < b1 and b0 < a1)
    assert overlaps > 0
    for k in (0, 1):
        for chunk, status in results[k]:
            assert status == adapt3r.Status.ok and np.array_equal(chunk, expected)


def test_load_errors_raise_adapt3r_error_with_the_message(models, tmp_path):
    with pytest.raises(adapt3r.Error) as e:
        adapt3r.Policy.load(str(tmp_path / "missing.safetensors"))
    assert e.value.code == "io_error" and "missing.safetensors" in str(e.value)
    data = open(models["act"].model, "rb").read()
    bad = tmp_path / "truncated.safetensors"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(adapt3r.Error) as e:
        adapt3r.Policy.load(str(bad))
    assert "truncated.safetensors" in str(e.value)
    with pytest.raises(adapt3r.Error):
        adapt3r.load_observation(models["act"].model)  # a model is not an observation
    assert issubclass(adapt3r.Error, RuntimeError)


def test_malformed_observations_raise_naming_the_tensor(models):
    t = dict(models["act"].obs_tensors)
    with pytest.raises(TypeError, match="rgb: expected dtype uint8, got float32"):
        adapt3r.Observation({**t, "rgb": t["rgb"].astype(np.float32)})
    with pytest.raises(ValueError, match=r"intrinsics: expected shape \[n_cam, 3, 3\]"):
        adapt3r.Observation({**t, "intrinsics": t["intrinsics"][:, :2]})
    with pytest.raises(KeyError, match="hand_mat_inv"):
        adapt3r.Observation({k: v for k, v in t.items() if k != "hand_mat_inv"})
    with pytest.raises(ValueError, match="task_id: must be >= 0"):
        adapt3r.Observation({**t, "task_id": np.array([-1])})


def test_bad_observations_return_a_status_and_zeros(models):
    case = models["act"]
    policy = adapt3r.Policy.load(case.model)
    t = case.obs_tensors
    key = next(k for k in t if k.startswith("robot0_"))
    nan = {**t, key: np.full_like(t[key], np.nan)}
    action, status = policy.act(adapt3r.Observation(nan))
    assert status == adapt3r.Status.non_finite_input and not status.usable
    assert np.array_equal(action, np.zeros_like(action))
    small = {**t, "rgb": t["rgb"][:, :32, :32], "depth": t["depth"][:, :32, :32]}
    assert policy.act(adapt3r.Observation(small))[1] == adapt3r.Status.observation_mismatch
    pose = {**t, "hand_mat_inv": 2 * t["hand_mat_inv"]}
    assert policy.act(adapt3r.Observation(pose))[1] == adapt3r.Status.invalid_pose
    assert policy.act(adapt3r.Observation({**t, "task_id": np.array([99])}))[1] == \
        adapt3r.Status.task_id_out_of_range
    assert [s.name for s in adapt3r.Status.__members__.values()][0] == "ok"


def read_ply(path):
    with open(path) as f:
        lines = f.read().splitlines()
    end = lines.index("end_header")
    header = lines[:end]
    props = [l.split()[-1] for l in header if l.startswith("property")]
    count = int(next(l for l in header if l.startswith("element vertex")).split()[-1])
    rows = np.array([[float(x) for x in l.split()] for l in lines[end + 1:]])
    assert rows.shape == (count, len(props))
    return {p: rows[:, i] for i, p in enumerate(props)}


def test_pictures_are_the_kept_cloud_and_the_attention_overlay(models, adapt3r_run, tmp_path):
    case = models["act"]
    policy = adapt3r.Policy.load(case.model)
    obs = adapt3r.load_observation(case.obs, policy)
    files = policy.save_pictures(obs, ply=str(tmp_path / "py.ply"), png=str(tmp_path / "py.png"))
    n_cam = obs["rgb"].shape[0]
    assert files == [str(tmp_path / "py.ply")] + [str(tmp_path / f"py_cam{c}.png") for c in range(n_cam)]
    stages = policy.encode(obs)

    ply = read_ply(str(tmp_path / "py.ply"))
    kept = stages["mask"].astype(bool)
    assert len(ply["x"]) == kept.sum()
    xyz = np.stack([ply["x"], ply["y"], ply["z"]], 1)
    assert np.array_equal(xyz.astype(np.float32), stages["points_hand"][kept])
    sel = np.zeros(len(kept), bool)
    sel[stages["fps_indices"]] = True
    assert np.array_equal(ply["selected"].astype(bool), sel[kept])
    att = np.zeros(len(kept), np.float64)
    att[stages["fps_indices"]] = stages["attention"].astype(np.float64).mean(0)
    np.testing.assert_allclose(ply["attention"], att[kept], rtol=1e-6, atol=1e-12)

    # adapt3r-run writes the same files, byte for byte.
    run_cpp(adapt3r_run, case, tmp_path, "--ply", str(tmp_path / "cpp.ply"), "--png", str(tmp_path / "cpp.png"))
    assert open(tmp_path / "cpp.ply", "rb").read() == open(tmp_path / "py.ply", "rb").read()
    for c in range(n_cam):
        assert open(tmp_path / f"cpp_cam{c}.png", "rb").read() == open(tmp_path / f"py_cam{c}.png", "rb").read()

    # The PNG: the image size; the most attended point's pixel is viridis' top colour; a pixel
    # whose point the crops removed is the image dimmed.
    img = np.asarray(Image.open(tmp_path / "py_cam0.png"))
    rgb = obs["rgb"][0]
    H, W = rgb.shape[:2]
    assert img.shape == (H, W, 3)
    gh, gw = H // 4, W // 4
    top = int(stages["fps_indices"][np.argmax(stages["attention"].mean(0))])
    if top < gh * gw:  # on camera 0
        r, c = (top // gw) * 4, (top % gw) * 4  # the nearest resize's source pixel (floor rule)
        assert tuple(img[r, c]) == (253, 231, 37)
    removed = np.argwhere(~kept[: gh * gw].reshape(gh, gw))
    if len(removed):
        gr, gc = removed[len(removed) // 2]
        y, x = gr * 4 + 1, gc * 4 + 1
        covered = any(abs(y - (i // gw) * 4) <= 1 and abs(x - (i % gw) * 4) <= 1
                      for i in stages["fps_indices"] if i < gh * gw)
        if not covered:
            assert np.array_equal(img[y, x], (rgb[y, x].astype(np.float32) * np.float32(0.35)).astype(np.uint8))


def test_the_installed_package_imports_and_acts_like_the_build_tree(models, tmp_path):
    """cmake --install puts the package under <prefix>/ADAPT3R_PYTHON_INSTALL_DIR; imported from
    there (and not from the build tree) it gives the same actions and runs adapt3r.check."""
    build = os.environ.get("ADAPT3R_BUILD_DIR")
    site_rel = os.environ.get("ADAPT3R_PYTHON_INSTALL_DIR")
    if not build or not site_rel:
        pytest.fail("ADAPT3R_BUILD_DIR and ADAPT3R_PYTHON_INSTALL_DIR must be set (CTest sets them)")
    prefix = tmp_path / "prefix"
    subprocess.run(["cmake", "--install", build, "--prefix", str(prefix)], check=True, capture_output=True)
    site = prefix / site_rel
    assert (site / "adapt3r" / "__init__.py").is_file() and (site / "adapt3r" / "_tools" / "export_checkpoint.py").is_file()
    case = models["act"]
    code = ("import adapt3r, numpy, sys; p = adapt3r.Policy.load(sys.argv[1]); "
            "c, s = p.predict_chunk(adapt3r.load_observation(sys.argv[2], p)); "
            "numpy.save(sys.argv[3], c); print(adapt3r.__file__)")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    r = subprocess.run([sys.executable, "-c", code, case.model, case.obs, str(tmp_path / "c.npy")],
                       capture_output=True, text=True, env=env, cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().startswith(str(site))
    policy = adapt3r.Policy.load(case.model)
    chunk, _ = policy.predict_chunk(adapt3r.load_observation(case.obs, policy))
    assert np.array_equal(np.load(tmp_path / "c.npy"), chunk)
    r = subprocess.run([sys.executable, "-m", "adapt3r.check", "--ckpt", case.pth, "--obs", case.obs],
                       capture_output=True, text=True, env=env, cwd=str(tmp_path))
    assert r.returncode == 0 and r.stdout.rstrip().endswith("PASS"), r.stdout + r.stderr


def test_integer_conversions_that_would_change_values_are_refused(models):
    t = dict(models["act"].obs_tensors)
    with pytest.raises(TypeError, match=r"depth: expected dtype uint16, got uint32 \(converting would change"):
        adapt3r.Observation({**t, "depth": t["depth"].astype(np.uint32)})
    with pytest.raises(TypeError, match="depth: expected dtype uint16 .millimetres. or float32 .metres., got int16"):
        adapt3r.Observation({**t, "depth": t["depth"].astype(np.int16)})
    obs = adapt3r.Observation({**t, "depth": t["depth"].astype(np.uint8)})  # every uint8 fits
    assert not obs.is_view("depth") and obs["depth"].dtype == np.uint16


def test_cuda_arithmetic_is_one_switch_shared_with_adapt3r_run(models, adapt3r_run, tmp_path):
    case = models["act"]
    cpp = run_cpp(adapt3r_run, case, tmp_path, "--arithmetic", "cuda")
    cuda = adapt3r.Policy.load(case.model, arithmetic="cuda")
    chunk, _ = cuda.predict_chunk(adapt3r.load_observation(case.obs, cuda))
    assert np.array_equal(chunk, cpp["actions"])
    cpu = adapt3r.Policy.load(case.model)
    assert not np.array_equal(cuda.encode(adapt3r.load_observation(case.obs))["z"],
                              cpu.encode(adapt3r.load_observation(case.obs))["z"])
    with pytest.raises(ValueError, match="arithmetic: expected 'cpu' or 'cuda', got 'gpu'"):
        adapt3r.Policy.load(case.model, arithmetic="gpu")


def test_depth_in_other_units_gives_the_millimetre_bits(models, tmp_path):
    case = models["act"]
    policy = adapt3r.Policy.load(case.model)
    t = case.obs_tensors
    ref, _ = policy.predict_chunk(adapt3r.Observation(t))
    assert int(t["depth"].max()) <= 6553
    tenths = {**t, "depth": (t["depth"].astype(np.uint32) * 10).astype(np.uint16), "depth_units_per_metre": 10000.0}
    obs = adapt3r.Observation(tenths)
    chunk, status = policy.predict_chunk(obs)
    assert status.usable and np.array_equal(chunk, ref)
    path = str(tmp_path / "tenths.safetensors")
    obs.save(path)
    back = adapt3r.load_observation(path)
    assert back["depth_units_per_metre"][0] == 10000.0
    assert np.array_equal(policy.predict_chunk(back)[0], ref)
    assert policy.act(adapt3r.Observation({**tenths, "depth_units_per_metre": 0.0}))[1] == \
        adapt3r.Status.observation_mismatch
