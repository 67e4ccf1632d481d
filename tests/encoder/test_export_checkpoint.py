#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Tests of tools/export_checkpoint.py on authors'-format checkpoints built by
tools/reference/authors_format.py: every unsupported configuration is rejected with its reason,
DP's EMA shadow parameters map to the right names, the duplicate encoder copy is checked and
dropped, and the CLI's exit codes. (Drift of the committed fixtures is checked by
tools/run_tests.sh with `tools/fixtures/gen_fixtures.py --check`.)
Run: /usr/bin/python3 tests/encoder/test_export_checkpoint.py"""
import copy
import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TOOLS = os.path.join(ROOT, "tools")
sys.path.insert(0, TOOLS)

import export_checkpoint as ex  # noqa: E402
from reference import authors_format as af  # noqa: E402
from reference import st_io  # noqa: E402

SMALL = dict(hidden_dim=12, embed_dim=24, chunk_size=8, n_tasks=2, num_points=16,
             extractor=dict(hidden_dim=16, num_heads=2))
_cache = {}


def make(algo="act", task="libero", seed=5, **over):
    key = (algo, task, seed, repr(sorted(over.items())))
    if key not in _cache:
        kw = dict(SMALL)
        kw.update(over)
        config = af.resolved_config(algo, task, **kw)
        policy = af.randomize_(af.Policy(config), seed)
        ema = af.ema_state(policy, seed=seed) if algo == "diffusion_policy" else None
        _cache[key] = (af.checkpoint(config, policy, af.norm_stats(config, seed), ema), policy)
    ckpt, policy = _cache[key]
    return ckpt, policy


def with_config(ckpt, edit):
    c = dict(ckpt)
    c["config"] = copy.deepcopy(ckpt["config"])
    edit(c["config"])
    return c


class Rejections(unittest.TestCase):
    def assertRejected(self, ckpt, *words, weights="raw"):
        with self.assertRaises(ex.ExportError) as cm:
            ex.export(ckpt, weights)
        for w in words:
            self.assertIn(w, str(cm.exception))

    def test_abs_action_exports_the_rotation_6d_conversion(self):
        ckpt, _ = make(abs_action=True)
        _, meta = ex.export(ckpt, "raw")
        pol = json.loads(meta["adapt3r.config"])["policy"]
        self.assertEqual((pol["abs_action"], pol["rot_rep"], pol["rot_rep_out"], pol["action_dim"]),
                         (True, "rotation_6d", "axis_angle", 10))

    def test_ddim_schedule_prediction_and_spacing_other_than_the_runtimes_are_rejected_at_export(self):
        ckpt, _ = make("diffusion_policy")
        for key, value in (("beta_schedule", "linear"), ("prediction_type", "v_prediction"),
                           ("timestep_spacing", "trailing")):
            edit = (lambda k, v: lambda c: c["algo"]["policy"]["diffusion_model_factory"]["noise_scheduler"]
                    .update({k: v}))(key, value)
            self.assertRejected(with_config(ckpt, edit), "noise_scheduler." + key, value)

    def test_feature_space_fps_without_image_features_is_rejected_at_export(self):
        ckpt, _ = make()
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"].update(do_image=False)),
                            "downsample_mode", "do_image")

    def test_other_rotation_representations_are_rejected(self):
        ckpt, _ = make(abs_action=True)
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"].update(rot_rep="quaternion")),
                            "rot_rep", "quaternion")
        self.assertRejected(
            with_config(ckpt, lambda c: c["algo"]["policy"]["shape_meta"].update(rotation_rep_out="euler_angles")),
            "rotation_rep_out", "axis_angle")

    def test_eecf_exports_its_flag(self):
        ckpt, _ = make(eecf=True)
        _, meta = ex.export(ckpt, "raw")
        self.assertIs(json.loads(meta["adapt3r.config"])["policy"]["eecf"], True)

    def test_frame_stack_above_one_is_rejected(self):
        ckpt, _ = make()
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"].update(frame_stack=2)),
                            "frame_stack", "frame_stack = 1")

    def test_other_encoders_are_rejected(self):
        ckpt, _ = make()
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"].update(
            _target_="adapt3r.algos.encoders.dp3.DP3Encoder")), "encoder._target_", "only the Adapt3R encoder")

    def test_other_heads_are_rejected(self):
        ckpt, _ = make()
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"].update(
            _target_="adapt3r.algos.diffuser_actor.DiffuserActor")), "policy._target_")

    def test_unknown_backbones_are_rejected(self):
        ckpt, _ = make()
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"].update(
            backbone_type="fusion")), "backbone_type", "fusion cannot run")
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"].update(
            clip_model="ViT-B/32")), "clip_model", "RN50 and RN101")

    def test_a_backbone_type_that_does_not_match_the_weights_is_rejected(self):
        # A CLIP checkpoint relabelled as resnet50: configs.md §4.3's stem shapes tell them apart.
        ckpt, _ = make()
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"].update(
            backbone_type="resnet50")), "encoder.backbone.conv1.weight", "[64, 3, 7, 7]")

    def test_ema_weights_of_a_head_without_ema_are_rejected(self):
        ckpt, _ = make("act")
        self.assertRejected(ckpt, "no EMA", weights="ema")

    def test_dp_chunk_sizes_the_unet_cannot_run_are_rejected(self):
        ckpt, _ = make("diffusion_policy")
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"].update(chunk_size=10)),
                            "chunk_size", "multiple of 4")

    def test_a_config_that_does_not_match_the_weights_is_rejected(self):
        ckpt, _ = make()
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"][
            "pointcloud_extractor_factory"].update(hidden_dim=32)), "pointcloud_extractor.queries", "[2, 32]")
        self.assertRejected(with_config(ckpt, lambda c: c["algo"]["policy"]["encoder"]["shape_meta"][
            "observation"]["lowdim"].update(robot0_gripper_qpos=3)), "lowdim_encoder.projection.0.weight")

    def test_missing_normalizer_statistics_are_rejected(self):
        ckpt, _ = make()
        c = dict(ckpt)
        c["norm_stats"] = {k: v for k, v in ckpt["norm_stats"].items() if k != "robot0_eef_pos"}
        self.assertRejected(c, "norm_stats", "robot0_eef_pos")

    def test_a_dp_duplicate_encoder_that_differs_is_rejected(self):
        ckpt, _ = make("diffusion_policy")
        c = dict(ckpt)
        c["model"] = dict(ckpt["model"])
        name = "networks.encoder.pointcloud_extractor.queries"
        c["model"][name] = c["model"][name] + 1
        self.assertRejected(c, name, "same module")

    def test_ema_shadow_lists_of_the_wrong_length_are_rejected(self):
        ckpt, _ = make("diffusion_policy")
        c = dict(ckpt)
        c["model"] = dict(ckpt["model"])
        c["model"]["ema"] = dict(ckpt["model"]["ema"])
        c["model"]["ema"]["shadow_params"] = ckpt["model"]["ema"]["shadow_params"][:-1]
        self.assertRejected(c, "shadow_params", weights="ema")


class Weights(unittest.TestCase):
    def test_raw_weights_are_the_state_dict_and_ema_the_shadow_of_the_same_name(self):
        ckpt, policy = make("diffusion_policy")
        raw, raw_meta = ex.export(ckpt, "raw")
        ema, ema_meta = ex.export(ckpt, "ema")
        self.assertIn('"weights":"raw"', raw_meta["adapt3r.config"])
        self.assertIn('"weights":"ema"', ema_meta["adapt3r.config"])
        # The authors' rule: shadow_params[i] belongs to policy.networks.named_parameters()[i].
        shadow = dict(zip([n for n, _ in policy.networks.named_parameters()], ckpt["model"]["ema"]["shadow_params"]))
        for name in ("encoder.pointcloud_extractor.queries", "encoder.task_encoder.weight",
                     "encoder.backbone.layer1.0.conv2.weight", "obs_proj.weight", "diffusion_model.net.final_conv.1.bias"):
            out = name if name.startswith("encoder.") else "networks." + name
            np.testing.assert_array_equal(ema[out], shadow[name].numpy())
            np.testing.assert_array_equal(raw[out], ckpt["model"][out].numpy())
            self.assertFalse(np.array_equal(raw[out], ema[out]))
        # Buffers are not EMA'd: crop boxes and BN statistics are the state_dict's.
        for name in ("encoder.boundaries", "encoder.backbone.bn1.running_var"):
            np.testing.assert_array_equal(ema[name], ckpt["model"][name].numpy())
        self.assertFalse(any(n.startswith("networks.encoder.") for n in ema))

    def test_normalizer_statistics_keep_their_shapes(self):
        ckpt, _ = make("act")
        t, _ = ex.export(ckpt)
        self.assertEqual(t["normalizer.actions.min"].shape, (8, 7))
        self.assertEqual(t["normalizer.robot0_eef_pos.max"].shape, (1, 3))
        np.testing.assert_array_equal(t["normalizer.robot0_gripper_qpos.min"], ckpt["norm_stats"]["robot0_gripper_qpos"]["min"])

    def test_baku_exports_identity_normalizer_and_no_statistics(self):
        ckpt, _ = make("baku")
        t, m = ex.export(ckpt)
        self.assertIn('"mode":"identity"', m["adapt3r.config"])
        self.assertFalse(any(n.startswith("normalizer.") for n in t))


class CommandLine(unittest.TestCase):
    def test_cli_writes_a_model_file_and_exits_2_on_a_rejected_checkpoint(self):
        ckpt, _ = make("act")
        with tempfile.TemporaryDirectory() as d:
            good, bad, out = os.path.join(d, "good.pth"), os.path.join(d, "bad.pth"), os.path.join(d, "m.safetensors")
            torch.save(ckpt, good)
            torch.save(with_config(ckpt, lambda c: c["algo"]["policy"].update(bimanual=True)), bad)
            run = lambda *a: subprocess.run([sys.executable, os.path.join(TOOLS, "export_checkpoint.py"), *a],
                                            capture_output=True, text=True)
            r = run(good, out)
            self.assertEqual(r.returncode, 0, r.stderr)
            tensors, meta = st_io.load(out)
            self.assertEqual(meta["adapt3r.format_version"], "1")
            self.assertIn("encoder.pointcloud_extractor.queries", tensors)
            r = run(bad, os.path.join(d, "never.safetensors"))
            self.assertEqual(r.returncode, 2)
            self.assertIn("bimanual", r.stderr)
            self.assertFalse(os.path.exists(os.path.join(d, "never.safetensors")))


if __name__ == "__main__":
    unittest.main(verbosity=2)
