#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Self-checks of tools/reference/reference_encoder.py, the PyTorch oracle of the end-to-end encoder
fixtures: each stage against an independent computation (numpy float16/float32 emulation, a
scalar DGL loop, float64 maths), never against the reference itself. Needs Debian's python3-torch
and python3-torchvision. Run: /usr/bin/python3 tests/encoder/test_reference_encoder.py"""
import math
import os
import sys
import unittest

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TOOLS = os.path.join(ROOT, "tools")
DATA = os.path.join(ROOT, "tests", "data", "encoder")
sys.path.insert(0, TOOLS)

from fixtures import fixtures_geometry as fg  # noqa: E402
from reference import authors_format as af  # noqa: E402
from reference import reference_encoder as ref  # noqa: E402
from reference import st_io  # noqa: E402

f32 = np.float32
CONFIGS = ("reference", "h120_pos_ln", "mimicgen_none", "native_fp32")
_cache = {}


def fixture(name):
    """(model, obs, stages) for a committed configuration, stages recomputed by the reference."""
    if name not in _cache:
        model = st_io.load(os.path.join(DATA, f"e2e_{name}.model.safetensors"))
        obs = st_io.load(os.path.join(DATA, f"e2e_{name}.obs.safetensors"))
        loaded = ref.LoadedEncoder(model)
        _cache[name] = (model, obs, loaded, ref.encode(model, obs, loaded=loaded))
    return _cache[name]


def dgl_fps_scalar(pos, m):
    """DGL's CPU kernel transcribed loop for loop (encoder.md §6.2), numpy float32 scalars."""
    pos = np.asarray(pos, dtype=f32)
    n, dims = pos.shape
    dist = np.zeros(n, dtype=f32)
    idx = [0]
    for i in range(m - 1):
        s = idx[-1]
        best_j, best_d = 0, f32(-1.0)
        for j in range(n):
            d = f32(0.0)
            for k in range(dims):
                t = f32(pos[j, k] - pos[s, k])
                d = f32(d + f32(t * t))
            if i == 0 or dist[j] > d:
                dist[j] = d
            if dist[j] > best_d:
                best_d, best_j = dist[j], j
        idx.append(best_j)
    return np.array(idx, dtype=np.int64)


def dgl_fps_numpy(pos, m):
    """The same semantics vectorised over j in numpy (columns summed in ascending order)."""
    pos = np.asarray(pos, dtype=f32)
    dist = None
    idx = [0]
    for _ in range(m - 1):
        t = pos - pos[idx[-1]]
        d = t[:, 0] * t[:, 0]
        for k in range(1, pos.shape[1]):
            d = d + t[:, k] * t[:, k]
        dist = d if dist is None else np.where(dist > d, d, dist)
        idx.append(int(np.argmax(dist)))   # numpy: the first maximum
    return np.array(idx, dtype=np.int64)


def fp16_world(d, K, E):
    """encoder.md §2.2-2.3 with correction 2, in numpy: float32 camera point, binary16 store,
    binary16 pose, float32 accumulation ((x*E0 + y*E1) + z*E2) + E3, one binary16 rounding."""
    u = np.arange(d.shape[1], dtype=f32)[None, :]
    v = np.arange(d.shape[0], dtype=f32)[:, None]
    p = np.stack([((u - K[0, 2]) * d) / K[0, 0], ((v - K[1, 2]) * d) / K[1, 1], d], -1).astype(np.float16).astype(f32)
    E16 = E.astype(np.float16).astype(f32)
    rows = [((p[..., 0] * E16[i, 0] + p[..., 1] * E16[i, 1]) + p[..., 2] * E16[i, 2]) + E16[i, 3] for i in range(3)]
    return np.stack(rows, -1).astype(np.float16)


class Deprojection(unittest.TestCase):
    def test_fp16_world_points_match_the_numpy_emulation_bit_for_bit(self):
        for name in ("reference", "h120_pos_ln", "mimicgen_none"):
            model, obs, _, st = fixture(name)
            o = obs[0]
            depth_m = o["depth"].astype(f32) / f32(1000)
            want = []
            for c in range(depth_m.shape[0]):
                # tools/fixtures/fixtures_geometry.py's emulation (128 x 128 only)
                if depth_m.shape[1] == fg.H:
                    w16, _ = fg.world_points(fg.camera_points(depth_m[c], o["intrinsics"][c]), o["extrinsics"][c])
                else:
                    w16 = fp16_world(depth_m[c], o["intrinsics"][c], o["extrinsics"][c])
                want.append(w16.astype(f32)[::4, ::4].reshape(-1, 3))
            got = st["points_world"].numpy()
            self.assertEqual(got.tobytes(), np.concatenate(want).tobytes(), name)

    def test_native_source_deprojects_in_float32_in_the_documented_order(self):
        model, obs, loaded, st = fixture("native_fp32")
        self.assertFalse(loaded.fp16_geometry)
        o = obs[0]
        want = []
        for c in range(o["depth"].shape[0]):
            d = (o["depth"][c].astype(f32) / f32(1000))[::4, ::4]
            K, E = o["intrinsics"][c], o["extrinsics"][c]
            u = (np.arange(d.shape[1], dtype=f32) * 4)[None, :]
            v = (np.arange(d.shape[0], dtype=f32) * 4)[:, None]
            x, y = ((u - K[0, 2]) * d) / K[0, 0], ((v - K[1, 2]) * d) / K[1, 1]
            rows = [((x * E[i, 0] + y * E[i, 1]) + d * E[i, 2]) + E[i, 3] for i in range(3)]
            want.append(np.stack(rows, -1).reshape(-1, 3))
        self.assertEqual(st["points_world"].numpy().tobytes(), np.concatenate(want).astype(f32).tobytes())
        self.assertTrue(np.any(st["points_world"].numpy().astype(np.float16).astype(f32) != st["points_world"].numpy()),
                        "float32 points are not all on the binary16 lattice")


class CropsAndHandFrame(unittest.TestCase):
    def test_mask_is_the_strict_world_box_and_the_strict_hand_box(self):
        for name in CONFIGS:
            model, obs, loaded, st = fixture(name)
            e = loaded.cfg["encoder"]
            P = st["points_world"].numpy()
            keep = np.ones(P.shape[0], dtype=bool)
            if e["do_crop"]:
                lo, hi = model[0]["encoder.boundaries"][int(obs[0]["task_id"][0])]
                keep &= np.all((P > lo) & (P < hi), axis=1)
            if e["do_hand_crop"]:
                T = obs[0]["hand_mat_inv"]
                q = np.stack([((P[:, 0] * T[i, 0] + P[:, 1] * T[i, 1]) + P[:, 2] * T[i, 2]) + T[i, 3]
                              for i in range(3)], -1)
                keep &= np.all((q > f32(-1)) & (q < f32(1)), axis=1) & (q[:, 2] > 0)
            np.testing.assert_array_equal(st["mask"].numpy().astype(bool), keep, name)
            self.assertLess(keep.sum(), keep.size, f"{name}: the crops remove nothing")
            self.assertGreater(keep.sum(), e["num_points"] // 2, f"{name}: too few points survive")

    def test_cropped_points_sit_at_the_hand_frame_image_of_the_world_origin(self):
        for name in ("reference", "h120_pos_ln", "native_fp32"):
            _, obs, _, st = fixture(name)
            off = ~st["mask"].numpy().astype(bool)
            t_inv = obs[0]["hand_mat_inv"][:3, 3]
            self.assertTrue(off.any())
            np.testing.assert_array_equal(st["points_hand"].numpy()[off], np.broadcast_to(t_inv, (off.sum(), 3)))

    def test_hand_transform_is_the_pinned_float32_order(self):
        _, obs, _, st = fixture("reference")
        P = st["points_world"].numpy() * st["mask"].numpy()[:, None].astype(f32)
        T = obs[0]["hand_mat_inv"]
        want = np.stack([((P[:, 0] * T[i, 0] + P[:, 1] * T[i, 1]) + P[:, 2] * T[i, 2]) + T[i, 3] for i in range(3)], -1)
        self.assertEqual(st["points_hand"].numpy().tobytes(), want.astype(f32).tobytes())


class FarthestPointSampling(unittest.TestCase):
    def test_hand_checked_cloud_lowest_index_wins_ties_and_index_0_repeats_when_exhausted(self):
        pos = torch.tensor([[0.0], [1.0], [5.0], [9.0], [9.0], [3.0]])
        idx, margin, ties = ref.farthest_point_sample(pos, 7)
        # 81 at j = 3 and 4 (identical points: 3 wins), then 16 at 2, 4 at 5, 1 at 1, then all 0.
        self.assertEqual(idx.tolist(), [0, 3, 2, 5, 1, 0, 0])
        self.assertAlmostEqual(margin, (16 - 9) / 16)   # iteration 2's runner-up (point 5, 9)
        self.assertEqual(ties, 0)

    def test_a_tie_between_different_points_counts_and_has_margin_zero(self):
        idx, margin, ties = ref.farthest_point_sample(torch.tensor([[0.0], [2.0], [-2.0]]), 3)
        self.assertEqual(idx.tolist(), [0, 1, 2])
        self.assertEqual((margin, ties), (0.0, 1))

    def test_matches_the_scalar_dgl_loop_on_a_cloud_with_duplicates_and_zero_rows(self):
        g = np.random.default_rng(3)
        pos = g.normal(size=(120, 30)).astype(f32)
        pos[g.random(120) < 0.3] = 0          # cropped rows: one shared zero vector
        pos[7] = pos[8]                        # a duplicated valid point
        want = dgl_fps_scalar(pos, 60)
        got, _, _ = ref.farthest_point_sample(torch.from_numpy(pos), 60)
        np.testing.assert_array_equal(got.numpy(), want)

    def test_fixture_indices_match_an_independent_numpy_sampler(self):
        for name, mode in (("reference", "feat"), ("h120_pos_ln", "pos"), ("native_fp32", "feat")):
            _, _, loaded, st = fixture(name)
            self.assertEqual(loaded.cfg["encoder"]["downsample_mode"], mode)
            mask = st["mask"].numpy().astype(f32)[:, None]
            src = (st["features"].numpy() * mask)[:, :30] if mode == "feat" else st["points_hand"].numpy()
            want = dgl_fps_numpy(src, loaded.cfg["encoder"]["num_points"])
            np.testing.assert_array_equal(st["fps_indices"].numpy(), want, name)


class PerPointFeatures(unittest.TestCase):
    def test_concatenation_is_nerf_then_masked_image_features_then_language(self):
        for name in CONFIGS:
            _, _, loaded, st = fixture(name)
            D = loaded.cfg["encoder"]["hidden_dim"]
            idx = st["fps_indices"]
            mk = st["mask"][idx].bool()
            X = st["point_features"]
            self.assertEqual(X.shape[1], 3 * D)
            torch.testing.assert_close(X[:, :D], st["nerf"], rtol=0, atol=0)
            torch.testing.assert_close(X[:, D:2 * D], st["features"][idx] * mk[:, None], rtol=0, atol=0)
            torch.testing.assert_close(X[:, 2 * D:], st["lang"].expand(len(idx), D), rtol=0, atol=0)
            if (~mk).any():
                self.assertTrue(torch.all(X[~mk, D:2 * D] == 0), f"{name}: a masked point keeps image features")

    def test_nerf_is_sin_cos_of_power_of_two_multiples_without_pi(self):
        for name in ("reference", "h120_pos_ln"):
            _, _, loaded, st = fixture(name)
            D = loaded.cfg["encoder"]["hidden_dim"]
            L = D // 6
            p = st["points_hand"][st["fps_indices"]].numpy().astype(np.float64)
            a = p[:, :, None] * (2.0 ** np.arange(L))[None, None, :]
            want = np.concatenate([np.sin(a), np.cos(a)], axis=-1).reshape(p.shape[0], D)
            np.testing.assert_allclose(st["nerf"].numpy(), want, rtol=0, atol=2e-6)
            freqs = torch.pow(2, torch.linspace(0, L - 1, L))
            np.testing.assert_array_equal(freqs.numpy(), 2.0 ** np.arange(L))

    def test_language_and_task_token_are_the_two_affine_maps(self):
        for name in ("reference", "h120_pos_ln", "mimicgen_none"):
            model, obs, _, st = fixture(name)
            t = model[0]
            if "encoder.task_encoder.bias" in t:
                token = t["encoder.task_encoder.weight"].astype(np.float64) @ obs[0]["task_emb"] + \
                    t["encoder.task_encoder.bias"]
            else:
                token = t["encoder.task_encoder.weight"][int(obs[0]["task_id"][0])].astype(np.float64)
            lang = t["encoder.lang_proj.weight"].astype(np.float64) @ token + t["encoder.lang_proj.bias"]
            np.testing.assert_allclose(st["task_token"].numpy(), token, rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(st["lang"].numpy(), lang, rtol=1e-5, atol=1e-5)


class Pooling(unittest.TestCase):
    def test_attention_and_z_equal_the_authors_module_forward(self):
        for name in CONFIGS:
            _, _, loaded, st = fixture(name)
            mk = st["mask"][st["fps_indices"]].bool()
            with torch.no_grad():
                z = loaded.enc.pointcloud_extractor(st["point_features"][None, None], mk[None, None])[0, 0]
            self.assertTrue(torch.equal(z, st["z"]), name)

    def test_attention_matches_a_float64_masked_softmax(self):
        for name in CONFIGS:
            model, _, loaded, st = fixture(name)
            t = {k[len("encoder.pointcloud_extractor."):]: v.astype(np.float64) for k, v in model[0].items()
                 if k.startswith("encoder.pointcloud_extractor.")}
            x = st["point_features"].numpy().astype(np.float64)
            mk = st["mask"][st["fps_indices"]].numpy().astype(bool)
            ln = loaded.cfg["encoder"]["extractor"]["use_layernorm"]

            def mlp(p):
                h = x
                for i in (0, 3, 6, 9):
                    h = h @ t[f"{p}.{i}.weight"].T + t[f"{p}.{i}.bias"]
                    if i < 9:
                        if ln:
                            mu, var = h.mean(-1, keepdims=True), h.var(-1, keepdims=True)
                            h = (h - mu) / np.sqrt(var + 1e-5) * t[f"{p}.{i + 1}.weight"] + t[f"{p}.{i + 1}.bias"]
                        h = np.maximum(h, 0)
                return h

            K, V = mlp("K_mlp"), mlp("V_mlp")
            s = t["queries"] @ K.T / math.sqrt(K.shape[1])
            s[:, ~mk] = -np.inf
            p = np.exp(s - s.max(1, keepdims=True))
            p /= p.sum(1, keepdims=True)
            np.testing.assert_allclose(st["attention"].numpy(), p, rtol=1e-4, atol=1e-6, err_msg=name)
            self.assertTrue(np.all(st["attention"].numpy()[:, ~mk] == 0), name)
            o = (p @ V).reshape(-1)                       # heads concatenated head-major
            if "final_projection.weight" in t:
                z = t["final_projection.weight"] @ o + t["final_projection.bias"]
            else:
                z = t["final_projection.0.weight"] @ o + t["final_projection.0.bias"]
                z = (z - z.mean()) / np.sqrt(z.var() + 1e-5) * t["final_projection.1.weight"] + \
                    t["final_projection.1.bias"]
            np.testing.assert_allclose(st["z"].numpy(), z, rtol=0, atol=1e-5 * np.abs(z).max(), err_msg=name)

    def test_injected_permutation_changes_nothing_but_the_order(self):
        model, obs, loaded, st = fixture("reference")
        perm = torch.from_numpy(np.random.default_rng(1).permutation(len(st["fps_indices"])))
        alt = ref.encode(model, obs, inject_fps=st["fps_indices"][perm].numpy(), loaded=loaded)
        self.assertNotIn("fps_margin", alt)
        torch.testing.assert_close(alt["attention"], st["attention"][:, perm], rtol=1e-5, atol=1e-7)
        torch.testing.assert_close(alt["z"], st["z"], rtol=1e-5, atol=1e-5)


class LowdimAndLoading(unittest.TestCase):
    def test_limits_normalisation_in_float32_with_zero_where_the_range_is_empty(self):
        for name in ("reference", "mimicgen_none"):
            model, obs, loaded, st = fixture(name)
            parts = []
            for l in loaded.cfg["encoder"]["lowdim"]:
                lo = model[0][f"normalizer.{l['key']}.min"].reshape(-1)
                hi = model[0][f"normalizer.{l['key']}.max"].reshape(-1)
                with np.errstate(divide="ignore", invalid="ignore"):
                    y = ((obs[0][l["key"]] - lo) * f32(2)) / (hi - lo) + f32(-1)
                parts.append(np.where(hi == lo, f32(0), y).astype(f32))
            want = np.concatenate(parts)
            self.assertEqual(st["lowdim_normalized"].numpy().tobytes(), want.tobytes(), name)
            self.assertIn(0.0, want.tolist())   # af.norm_stats makes one dimension constant

    def test_missing_or_extra_tensors_are_refused_with_their_name(self):
        model, _, _, _ = fixture("mimicgen_none")
        tensors, meta = dict(model[0]), model[1]
        del tensors["encoder.pointcloud_extractor.queries"]
        with self.assertRaises(ValueError) as cm:
            ref.LoadedEncoder((tensors, meta))
        self.assertIn("pointcloud_extractor.queries", str(cm.exception))
        tensors = dict(model[0])
        tensors["encoder.backbone.extra"] = np.zeros(3, dtype=f32)
        with self.assertRaises(ValueError) as cm:
            ref.LoadedEncoder((tensors, meta))
        self.assertIn("backbone.extra", str(cm.exception))

    def test_only_the_authors_source_selects_fp16_geometry(self):
        self.assertTrue(fixture("reference")[2].fp16_geometry)
        self.assertEqual(fixture("reference")[2].cfg["source"], af.SOURCE)
        self.assertFalse(fixture("native_fp32")[2].fp16_geometry)


class OtherOptions(unittest.TestCase):
    def test_world_frame_raw_xyz_no_world_crop_identity_normaliser_and_identity_lang_proj(self):
        import export_checkpoint as ex
        config = af.resolved_config("baku", "libero", hidden_dim=12, embed_dim=12, num_points=64, n_tasks=1,
                                    xyz_proj_type="none", hand_frame=False, do_crop=False,
                                    extractor=dict(hidden_dim=16, num_heads=2))
        policy = af.randomize_(af.Policy(config), 5)
        tensors, meta = ex.export(af.checkpoint(config, policy, None), "raw")
        self.assertNotIn("encoder.lang_proj.weight", tensors)          # lang_embed_dim == hidden_dim
        _, obs, _, _ = fixture("reference")
        st = ref.encode((tensors, meta), obs)
        P = st["points_world"].numpy()
        T = obs[0]["hand_mat_inv"]
        q = np.stack([((P[:, 0] * T[i, 0] + P[:, 1] * T[i, 1]) + P[:, 2] * T[i, 2]) + T[i, 3] for i in range(3)], -1)
        hand_only = np.all((q > f32(-1)) & (q < f32(1)), axis=1) & (q[:, 2] > 0)
        np.testing.assert_array_equal(st["mask"].numpy().astype(bool), hand_only)
        mk = st["mask"].numpy().astype(f32)[:, None]
        self.assertEqual(st["points_hand"].numpy().tobytes(), (P * mk).tobytes())   # world frame, zeroed
        idx = st["fps_indices"]
        self.assertEqual(st["point_features"].shape[1], 3 + 2 * 12)
        torch.testing.assert_close(st["point_features"][:, :3], st["points_hand"][idx], rtol=0, atol=0)
        torch.testing.assert_close(st["lang"], st["task_token"], rtol=0, atol=0)
        raw = np.concatenate([obs[0]["robot0_eef_pos"], obs[0]["robot0_gripper_qpos"]])
        self.assertEqual(st["lowdim_normalized"].numpy().tobytes(), raw.tobytes())   # BAKU: identity


# Below this relative FPS margin the committed order is checked as a set (see below); the C++
# end-to-end test treats such fixtures the same way (tests/encoder/test_encoder_e2e.cpp).
FPS_ORDER_MARGIN = 1e-4


class CommittedFixtures(unittest.TestCase):
    def test_expected_files_hold_the_contract_names_and_the_reference_values(self):
        names = {"points_world", "mask", "layer1", "features", "points_hand", "fps_indices", "nerf", "lang",
                 "point_features", "attention", "z", "lowdim_normalized", "z_low", "task_token", "fps_margin"}
        for name in CONFIGS:
            exp, meta = st_io.load(os.path.join(DATA, f"e2e_{name}.expected.safetensors"))
            self.assertEqual(set(exp), names, name)
            st = fixture(name)[3]
            for k in meta["exact"].split(","):
                if k == "fps_indices" and float(exp["fps_margin"][0]) < FPS_ORDER_MARGIN:
                    # A near-tie: the order follows the last ulp of torch's float32 convolutions,
                    # which differ between CPU kernels (AVX2 / AVX-512); the selected set does not.
                    self.assertEqual(sorted(exp[k].tolist()), sorted(st[k].numpy().tolist()), f"{name}:{k} (set)")
                    continue
                self.assertEqual(exp[k].tobytes(), st[k].numpy().tobytes(), f"{name}:{k}")
            self.assertEqual(exp["mask"].dtype, np.uint8)
            self.assertEqual(exp["fps_indices"].dtype, np.int64)


if __name__ == "__main__":
    torch.set_num_threads(1)
    unittest.main()
