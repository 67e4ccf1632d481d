# SPDX-License-Identifier: MIT
"""Minimal safetensors read/write for adapt3r's tools (stdlib + numpy only; no safetensors package).
Imported as `reference.st_io` by every tool (one copy); it is also the independent writer the C++
reader is tested against (tools/fixtures/gen_io_fixtures.py).

Writes files the way the Rust reference does: header padded with spaces to a multiple of 8,
tensors ordered by descending dtype alignment then name, so every tensor is naturally aligned.
"""
import json
import struct

import numpy as np

_DTYPES = {
    "BOOL": np.bool_, "U8": np.uint8, "I8": np.int8, "U16": np.uint16, "I16": np.int16,
    "U32": np.uint32, "I32": np.int32, "U64": np.uint64, "I64": np.int64,
    "F16": np.float16, "F32": np.float32, "F64": np.float64,
}
_NAMES = {np.dtype(v): k for k, v in _DTYPES.items()}


def save(path, tensors, metadata=None):
    """Writes {name: np.ndarray} (C order, little-endian) and a str->str metadata map to `path`."""
    items = []
    for name, arr in tensors.items():
        a = np.array(arr, order="C", copy=False)  # keeps 0-d arrays 0-d (ascontiguousarray does not)
        if a.dtype.byteorder == ">":
            a = a.astype(a.dtype.newbyteorder("<"))
        items.append((name, a))
    items.sort(key=lambda kv: (-kv[1].dtype.itemsize, kv[0]))
    header = {}
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    offset = 0
    for name, a in items:
        n = a.nbytes
        header[name] = {"dtype": _NAMES[a.dtype], "shape": list(a.shape),
                        "data_offsets": [offset, offset + n]}
        offset += n
    raw = json.dumps(header, separators=(",", ":")).encode("utf-8")
    raw += b" " * ((8 - len(raw) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(raw)))
        f.write(raw)
        for _, a in items:
            f.write(a.tobytes(order="C"))


def load(path):
    """Returns ({name: np.ndarray}, metadata dict) from a safetensors file."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8:8 + n].decode("utf-8"))
    meta = header.pop("__metadata__", {}) or {}
    base = 8 + n
    out = {}
    for name, info in header.items():
        b, e = info["data_offsets"]
        dt = np.dtype(_DTYPES[info["dtype"]]).newbyteorder("<")
        out[name] = np.frombuffer(data[base + b:base + e], dtype=dt).reshape(info["shape"]).copy()
    return out, meta
