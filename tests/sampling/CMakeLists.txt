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
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native ADAPT3R_HAS_MARCH_NATIVE)
adapt3r_add_test(test_sampling_native test_fps_native.cpp)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(test_sampling_native PRIVATE -ffp-contract=fast)
endif()
if(ADAPT3R_HAS_MARCH_NATIVE)
  target_compile_options(test_sampling_native PRIVATE -march=native)
endif()
adapt3r_optimize_like_users(test_sampling_native)
endif()
