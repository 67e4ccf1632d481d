#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Exports the PyTorch modules the bench/compare_*.py scripts time to ONNX (torch.onnx, opset 17,
fixed shapes, eval mode, constant folding on), with their inputs and PyTorch's outputs, for the ONNX
Runtime peer (bench/peers/ort/ort_bench.js).

  /usr/bin/python3 bench/peers/ort/export_onnx.py [BUILD_DIR]     (default build/ort-peer)

Writes BUILD_DIR/<module>.onnx, BUILD_DIR/data/<module>.<tensor>.bin (raw little-endian: float32,
int64 or bool as one byte) and BUILD_DIR/manifest.json, which lists per module its inputs and
PyTorch's reference outputs (name, dtype, shape, file) and how it was built. Needs Debian's
python3-torch and python3-torchvision only (not the `onnx` package).

Modules (same weights, sizes and seeds as the comparison scripts):
  stem_layer1   compare_backbone.py stage 0: CLIP RN50 stem + layer1 (tools/fixtures/backbone.py's
                ClipStemLayer1, the fixture tests/data/backbone/clip_rn50_layer1_fpn.safetensors),
                [1, 3, 128, 128] (CLIP-normalised) -> [1, 256, 32, 32]
  fpn           stage 1: torchvision FeaturePyramidNetwork([256], 60), [1, 256, 32, 32] -> [1, 60, 32, 32]
  backbone_fpn  stage 2: both in one graph, [1, 3, 128, 128] -> [1, 60, 32, 32]
  backbone_fpn_b2  the same graph on the pipeline's two cameras at once, [2, 3, 128, 128] ->
                [2, 60, 32, 32] (the fixture camera and its mirror image): whichever of one batch-2
                run and two batch-1 runs is faster is what the whole-pipeline composite charges ORT
  pooling       compare_pooling.py: authors_format.AttentionExtractor(180 -> hidden 256, 4 heads -> 256),
                torch.manual_seed(0), x [1, 1, 512, 180], mask [1, 1, 512] (every 4th point off)
  act_c10       compare_heads.py: authors_heads ACT (paper size, all 7 decoder layers as PyTorch runs
                them), the hash-recipe weights and the fixture's inputs, -> actions [1, 10, 7]
  baku_c15      compare_heads.py: authors_heads BAKU (GPT 8 layers, width 256) -> actions [1, 15, 7]
  dp_unet       compare_diffusion.py: authors_diffusion ConditionalUnet1D (down 256/512/1024, cond 512,
                step embedding 256), lattice weights; (sample [1, 8, 7], timestep int64 scalar,
                global_cond [1, 512]) -> eps [1, 8, 7]; references: the pass at t = 90 and the whole
                10-step DDIM loop (every step's sample)
  dp_cond       compare_diffusion.py's global conditioning: [obs_proj([z_perc, z_low]), task] -> [1, 512]
  identity      a [1, 8] float32 Identity: what one session.run costs with no work in it
"""
import json
import os
import sys
import warnings
from collections import OrderedDict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, os.path.join(ROOT, "bench"))

import torch  # noqa: E402

import compare_diffusion  # noqa: E402
import compare_heads  # noqa: E402
from fixtures.backbone import clip_normalize, fixture_modules  # noqa: E402
from reference import authors_diffusion as ad  # noqa: E402
from reference import authors_format as af  # noqa: E402
from reference import authors_heads as ah  # noqa: E402

# The tracer warns where a shape-derived Python float (an attention scale) becomes a constant:
# right for these fixed shapes.
warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)

OPSET = 17  # torch 1.13's highest (torch.onnx._constants.ONNX_MAX_OPSET); ORT 1.31 reads it


def _unflatten_symbolic(g, x, dim, sizes):
    """aten::unflatten as an ONNX Reshape (torch 1.13 has no symbolic for it; later torch exports it
    the same way). The DP UNet's cond_encoder uses nn.Unflatten(-1, (-1, 1))."""
    from torch.onnx import symbolic_helper as sh
    rank = sh._get_tensor_rank(x)
    d = sh._get_const(dim, "i", "dim")
    d = d + rank if d < 0 else d
    sizes = sh._get_const(sizes, "is", "sizes")

    def const(v):
        return g.op("Constant", value_t=torch.tensor(v, dtype=torch.int64))

    shape = g.op("Shape", x)
    parts = [g.op("Slice", shape, const([0]), const([d])), const(list(sizes))]
    if d + 1 < rank:
        parts.append(g.op("Slice", shape, const([d + 1]), const([rank])))
    return g.op("Reshape", x, g.op("Concat", *parts, axis_i=0))


def _movedim_symbolic(g, x, source, destination):
    """aten::movedim as an ONNX Transpose. torch 1.13's own symbolic writes negative dims into
    `perm` (moveaxis(-1, -2) -> perm {0, -1, 1}, which ONNX rejects); this one normalises them
    first. The DP UNet's forward uses sample.moveaxis(-1, -2) on the way in and out."""
    from torch.onnx import symbolic_helper as sh
    rank = sh._get_tensor_rank(x)
    src = [int(d) % rank for d in sh._parse_arg(source, "t").view(-1).tolist()]
    dst = [int(d) % rank for d in sh._parse_arg(destination, "t").view(-1).tolist()]
    perm = [None] * rank
    for a, b in zip(src, dst):
        perm[b] = a
    rest = iter(d for d in range(rank) if d not in src)
    perm = [p if p is not None else next(rest) for p in perm]
    return x if perm == list(range(rank)) else g.op("Transpose", x, perm_i=perm)


torch.onnx.register_custom_op_symbolic("aten::unflatten", _unflatten_symbolic, OPSET)
torch.onnx.register_custom_op_symbolic("aten::movedim", _movedim_symbolic, OPSET)


# ------------------------------------------------------------------------------------ the modules
def backbone_modules():
    """compare_backbone's modules (the fixture's stem + layer1 and FPN weights) and, as input, the
    fixture's 128x128 camera CLIP-normalised: a real-looking image with a stored FPN output to
    check against (compare_backbone times an unseeded random image; the values do not change the
    cost)."""
    net, fpn, tensors = fixture_modules("clip_rn50")
    x = clip_normalize(tensors["large.rgb"], torch.float32)
    return net, fpn, x, tensors["large.fpn"]


class StemLayer1(torch.nn.Module):
    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        return self.net(x)


class Fpn(torch.nn.Module):
    def __init__(self, fpn):
        super().__init__()
        self.fpn = fpn

    def forward(self, layer1):
        return self.fpn(OrderedDict([("out", layer1)]))["out"]


class BackboneFpn(torch.nn.Module):
    def __init__(self, net, fpn):
        super().__init__()
        self.net, self.fpn = net, fpn

    def forward(self, x):
        return self.fpn(OrderedDict([("out", self.net(x))]))["out"]


class Pooling(torch.nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, pc, mask):
        return self.m(pc, mask)


class Act(torch.nn.Module):
    def __init__(self, policy):
        super().__init__()
        self.policy = policy

    def forward(self, z_perc, z_low, lang):
        return ah.act_forward(self.policy, z_perc, z_low, lang)


class Baku(torch.nn.Module):
    def __init__(self, policy, chunk):
        super().__init__()
        self.policy, self.chunk = policy, chunk

    def forward(self, z_perc, z_low, lang):
        return ah.baku_forward(self.policy, z_perc, z_low, lang, self.chunk)


class UnetStep(torch.nn.Module):
    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, sample, timestep, global_cond):
        return self.net(sample, timestep, global_cond)


class DpCond(torch.nn.Module):
    """compare_diffusion.run_torch's dp_loop conditioning: cat([obs_proj(cat([perc, low])[None]), task[None]])."""

    def __init__(self, obs_proj):
        super().__init__()
        self.obs_proj = obs_proj

    def forward(self, z_perc, z_low, task):
        return torch.cat([self.obs_proj(torch.cat([z_perc, z_low])[None]), task[None]], -1)


# ------------------------------------------------------------------------------------- writing
DTYPES = {torch.float32: ("float32", np.float32), torch.int64: ("int64", np.int64), torch.bool: ("bool", np.uint8)}


class Writer:
    def __init__(self, out):
        self.out = out
        os.makedirs(os.path.join(out, "data"), exist_ok=True)
        self.manifest = {"torch": torch.__version__, "opset": OPSET, "modules": OrderedDict()}

    def tensor(self, module, name, t):
        t = t.detach().contiguous()
        dtype, np_type = DTYPES[t.dtype]
        rel = os.path.join("data", f"{module}.{name}.bin")
        t.numpy().astype(np.dtype(np_type).newbyteorder("<")).tofile(os.path.join(self.out, rel))
        return {"name": name, "dtype": dtype, "shape": list(t.shape), "file": rel}

    def module(self, name, model, inputs, what, extra_refs=None, check=None):
        """Exports `model` at `inputs` (an OrderedDict name -> tensor), stores inputs and PyTorch's outputs."""
        model.eval()
        args = tuple(inputs.values())
        with torch.no_grad():
            out = model(*args)
        outs = out if isinstance(out, (tuple, list)) else (out,)
        out_names = ["output"] if len(outs) == 1 else [f"output{i}" for i in range(len(outs))]
        path = os.path.join(self.out, name + ".onnx")
        with torch.no_grad():
            torch.onnx.export(model, args, path, export_params=True, opset_version=OPSET, do_constant_folding=True,
                              input_names=list(inputs), output_names=out_names,
                              training=torch.onnx.TrainingMode.EVAL)
        entry = OrderedDict(what=what, file=name + ".onnx", bytes=os.path.getsize(path),
                            inputs=[self.tensor(name, k, v) for k, v in inputs.items()],
                            outputs=[self.tensor(name, k, v) for k, v in zip(out_names, outs)])
        for k, v in (extra_refs or {}).items():
            entry.setdefault("refs", []).append(self.tensor(name, k, v))
        if check:
            entry["torch_check"] = check
        self.manifest["modules"][name] = entry
        print(f"exported {name}: {entry['bytes'] / 1e6:.1f} MB, inputs "
              + ", ".join(f"{i['name']}{i['shape']}" for i in entry["inputs"])
              + " -> " + ", ".join(f"{o['name']}{o['shape']}" for o in entry["outputs"])
              + (f"; {check}" if check else ""), flush=True)

    def close(self):
        with open(os.path.join(self.out, "manifest.json"), "w") as f:
            json.dump(self.manifest, f, indent=1)


def export_backbone(w):
    net, fpn, x, expected_fpn = backbone_modules()
    with torch.no_grad():
        l1 = net(x)
        got = BackboneFpn(net, fpn)(x).numpy()
    check = f"PyTorch vs the fixture's large.fpn: max abs diff {float(np.abs(got - expected_fpn).max()):.3g}"
    w.module("stem_layer1", StemLayer1(net), OrderedDict(x=x),
             "CLIP RN50 stem + layer1 (ClipStemLayer1, fixture weights), CLIP-normalised [1,3,128,128] -> [1,256,32,32]")
    w.module("fpn", Fpn(fpn), OrderedDict(layer1=l1),
             "torchvision FeaturePyramidNetwork([256], 60) (fixture weights), [1,256,32,32] -> [1,60,32,32]")
    w.module("backbone_fpn", BackboneFpn(net, fpn), OrderedDict(x=x),
             "stem + layer1 + FPN in one graph (compare_backbone stage 2, without the CLIP normalisation)",
             check=check)
    # Both cameras in one session.run: ORT may parallelise a batch better than one camera (the
    # mirror image only makes the two items differ; no cost depends on the values).
    x2 = torch.cat([x, torch.flip(x, dims=[3])])
    w.module("backbone_fpn_b2", BackboneFpn(net, fpn), OrderedDict(x=x2),
             "stem + layer1 + FPN on two cameras in one session.run (batch 2: the fixture camera and its mirror)")


def export_pooling(w):
    IN, HIDDEN, HEADS, OUT, POINTS = 180, 256, 4, 256, 512  # bench/compare_pooling.py's reference size
    torch.manual_seed(0)  # compare_pooling's torch worker: seed, module, input, mask
    m = af.AttentionExtractor(IN, OUT, False, "none", HIDDEN, HEADS).eval()
    x = torch.randn(1, 1, POINTS, IN)
    mask = (torch.arange(POINTS) % 4 != 0)[None, None]
    w.module("pooling", Pooling(m), OrderedDict(points=x, mask=mask),
             f"authors_format.AttentionExtractor({IN}, out {OUT}, hidden {HIDDEN}, {HEADS} heads), "
             f"[1,1,{POINTS},{IN}] + mask -> [1,1,{OUT}]")


def head_case(case):
    """compare_heads.torch_case: the policy rebuilt from the fixture's hash recipe (the same weights
    as the C++ bench) and the fixture's inputs, with its error against the fixture's actions."""
    _, err, policy, kind, C, args = compare_heads.torch_case(torch, case)
    return policy, kind, C, args, err


def diffusion_case():
    """compare_diffusion's torch_model() and inputs(): the paper-size UNet with lattice weights,
    obs_proj 384 -> 256, and bench_diffusion.cpp's inputs."""
    net, obs_proj = compare_diffusion.torch_model(torch)
    return net, obs_proj, compare_diffusion.inputs()


def export_heads(w):
    for case, chunk in (("act_c10", 10), ("baku_c15", 15)):
        policy, kind, C, args, err = head_case(case)
        assert C == chunk
        inputs = OrderedDict(zip(("z_perc", "z_low", "lang"), args))
        model = Act(policy) if kind == "act" else Baku(policy, chunk)
        what = ("authors_heads ACT (DETR-VAE inference, d 256, 8 heads, 4 enc + 7 dec layers, ff 1024), hash-recipe "
                "weights, fixture inputs -> actions [1,10,7]" if kind == "act" else
                "authors_heads BAKU (GPT 8 layers, 4 heads, width 256, block 65; MLP head 2x256, tanh), hash-recipe "
                "weights, fixture inputs -> actions [1,15,7]")
        w.module(case, model, inputs, what, check=f"PyTorch vs the fixture's actions: max abs diff {err:.3g}")


def export_diffusion(w):
    net, obs_proj, x = diffusion_case()
    t90 = torch.tensor(90)  # int64 0-d, as compare_diffusion's unet_pass
    w.module("dp_unet", UnetStep(net), OrderedDict(sample=x["noise"][None], timestep=t90, global_cond=x["cond"][None]),
             "authors_diffusion ConditionalUnet1D (down 256/512/1024, kernel 3, 8 groups, cond 512 + step emb 256), "
             "lattice weights; one pass (sample [1,8,7], t, cond [1,512]) -> eps [1,8,7]")
    cond_model = DpCond(obs_proj)
    with torch.no_grad():
        cond = cond_model(x["perc"], x["low"], x["task"])
        sched = ad.DDIM(100)
        sched.set_timesteps(10)
        s = x["noise"][None]
        steps = []
        for t in sched.timesteps:
            s = sched.step(net(s, t, cond), t, s)
            steps.append(s[0])
    w.module("dp_cond", cond_model, OrderedDict(z_perc=x["perc"], z_low=x["low"], task=x["task"]),
             "DP global conditioning: cat([obs_proj(cat([z_perc 256, z_low 128])) 256, task 256]) -> [1,512]")
    # The DDIM loop's reference (compare_diffusion.run_torch's dp_loop), driven by ort_bench.js.
    w.manifest["ddim"] = OrderedDict(
        num_train_timesteps=sched.num_train_timesteps, num_inference_steps=10,
        timesteps=[int(t) for t in sched.timesteps], clip_sample=sched.clip_sample,
        clip_sample_range=sched.clip_sample_range, set_alpha_to_one=True, eta=0.0,
        noise=w.tensor("ddim", "noise", x["noise"][None]),
        alphas_cumprod=w.tensor("ddim", "alphas_cumprod", sched.alphas_cumprod),
        samples=w.tensor("ddim", "samples", torch.stack(steps)),
        what="compare_diffusion's dp_loop: dp_cond once, then 10 x (dp_unet, DDIM step); samples = x after each step")


def export_identity(w):
    w.module("identity", torch.nn.Identity(), OrderedDict(x=torch.arange(8, dtype=torch.float32)[None]),
             "Identity on [1,8] float32: the cost of one session.run call")


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build", "ort-peer")
    torch.set_num_threads(min(2, os.cpu_count() or 1))
    w = Writer(out)
    export_identity(w)
    export_backbone(w)
    export_pooling(w)
    export_heads(w)
    export_diffusion(w)
    w.close()
    print(f"wrote {os.path.join(out, 'manifest.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
