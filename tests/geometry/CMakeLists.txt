# SPDX-License-Identifier: MIT
adapt3r_add_test(test_geometry test_geometry.cpp)

# Bit-exactness under the most hostile contraction mode that still honours the library's guard,
# on native FMA units. GCC: -ffp-contract=fast (the guard is a function attribute). Clang:
# -ffp-contract=on, its default (clang's `fast` disregards `#pragma clang fp contract` by
# definition, and clang 14 has no `fast-honor-pragmas`; see docs/geometry.md).
adapt3r_add_test(test_geometry_exact test_geometry_exact.cpp)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native ADAPT3R_HAVE_MARCH_NATIVE)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(test_geometry_exact PRIVATE -ffp-contract=fast)
elseif(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  target_compile_options(test_geometry_exact PRIVATE -ffp-contract=on)
endif()
if(ADAPT3R_HAVE_MARCH_NATIVE)
  target_compile_options(test_geometry_exact PRIVATE -march=native)
endif()
adapt3r_optimize_like_users(test_geometry_exact)

# Its own executable: it replaces the global operator new to count allocations.
adapt3r_add_test(test_geometry_noalloc test_geometry_noalloc.cpp)
