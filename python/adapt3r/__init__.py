# SPDX-License-Identifier: MIT
"""adapt3r: run exported Adapt3R policies through the C++ library, from Python.

    import adapt3r
    policy = adapt3r.Policy.load("model.safetensors", threads=2)
    obs = adapt3r.load_observation("observation.safetensors", policy)
    action, status = policy.act(obs)          # one control step (temporal aggregation as trained)
    stages = policy.encode(obs)               # points, mask, FPS indices, attention, z, timings

docs/python.md documents every call; the C++ API is the one in include/adapt3r/.
"""
from ._adapt3r import (  # noqa: F401  (re-exported)
    Error,
    Observation,
    Policy,
    Status,
    __version__,
    load_observation,
)

__all__ = ["Error", "Observation", "Policy", "Status", "load_observation", "__version__"]
