#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Regenerates tests/data/io/: float→F16/BF16 conversions computed by numpy and PyTorch, and a
safetensors file written by an independent writer (tools/st_io.py, numpy), for the C++ reader.

Usage: /usr/bin/python3 tools/gen_io_fixtures.py [OUT_DIR]   (default tests/data/io)
Deterministic: the same bytes every run (fixed seed), so `git diff` shows any drift.
"""
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import st_io  # noqa: E402


def conversion_cases():
    rng = np.random.default_rng(20261213)
    bits = rng.integers(0, 2**32, size=6000, dtype=np.uint64).astype(np.uint32)
    # Values near the binary16 range edges, where rounding, subnormals and overflow happen.
    near = np.concatenate([
        rng.uniform(-70000, 70000, 800), rng.uniform(-1e-4, 1e-4, 800),
        rng.uniform(-1e-7, 1e-7, 400), rng.uniform(-2, 2, 800),
        np.array([0.0, -0.0, 65504.0, 65519.99, 65520.0, 65536.0, 2.0**-24, 2.0**-25, 1.5 * 2.0**-25,
                  2.0**-14, np.inf, -np.inf, 1.0 + 2.0**-11, 1.0 + 3 * 2.0**-11, 0.1, 1 / 3]),
    ]).astype(np.float32)
    f = np.concatenate([bits.view(np.float32), near]).astype(np.float32)
    f = f[~np.isnan(f)]  # NaN payload rules differ between libraries; the C++ test checks NaN separately
    with np.errstate(over="ignore"):
        f16 = f.astype(np.float16).view(np.uint16)
    bf16 = torch.from_numpy(f.copy()).to(torch.bfloat16).view(torch.int16).numpy().view(np.uint16)
    return f, f16, bf16


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "tests", "data", "io")
    os.makedirs(out, exist_ok=True)
    f, f16, bf16 = conversion_cases()
    st_io.save(os.path.join(out, "float_conversions.safetensors"),
               {"f32": f, "f16_bits_numpy": f16, "bf16_bits_torch": bf16},
               {"generator": "tools/gen_io_fixtures.py", "numpy": np.__version__, "torch": torch.__version__})
    # A file from an independent writer: every dtype the C++ reader converts.
    rng = np.random.default_rng(7)
    tensors = {
        "f32": rng.standard_normal((3, 4)).astype(np.float32),
        "f64": rng.standard_normal((2, 3)).astype(np.float64),
        "f16": rng.standard_normal((5,)).astype(np.float16),
        "i64": np.array([-(2**62), -1, 0, 1, 2**62], dtype=np.int64),
        "u8": np.arange(7, dtype=np.uint8),
        "bool": np.array([True, False, True]),
        "scalar": np.array(3.5, dtype=np.float32),
        "empty": np.zeros((0, 3), dtype=np.float32),
    }
    st_io.save(os.path.join(out, "numpy_written.safetensors"), tensors, {"written_by": "numpy"})
    np.set_printoptions(precision=17)
    with open(os.path.join(out, "numpy_written.expected.txt"), "w") as fh:
        for k in sorted(tensors):
            v = tensors[k]
            conv = float if v.dtype.kind == "f" else int
            fh.write("%s %s\n" % (k, " ".join(repr(conv(x)) for x in v.reshape(-1))))


if __name__ == "__main__":
    main()
