# SPDX-License-Identifier: MIT
adapt3r_add_test(test_sampling test_farthest_point_sampler.cpp)

# The exactness guard: the same kernels built the way a user's -O3 -march=native build may be,
# with contraction on. Distances must still be bit-for-bit the no-FMA oracle's.
# GCC: -ffp-contract=fast, which ADAPT3R_NO_FP_CONTRACT's function attribute overrides.
# Clang: its default (-ffp-contract=on: fuse within an expression), which the pragma overrides;
# clang's -ffp-contract=fast (and -ffast-math) ignores every contraction pragma by design, so
# it is not a supported way to build code that needs FPS parity (docs/sampling.md).
# Not under sanitizers (test_sampling runs the same kernels there); cross builds do run it.
if(NOT ADAPT3R_SANITIZE)
  adapt3r_add_test(test_sampling_native test_fps_native.cpp)
  adapt3r_build_like_users(test_sampling_native)
endif()
