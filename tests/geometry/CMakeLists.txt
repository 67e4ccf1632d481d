# SPDX-License-Identifier: MIT
adapt3r_add_test(test_geometry test_geometry.cpp)

# Bit-exactness under the most hostile contraction mode that still honours the library's guard,
# on native FMA units. GCC: -ffp-contract=fast (the guard is a function attribute). Clang:
# -ffp-contract=on, its default (clang's `fast` disregards `#pragma clang fp contract` by
# definition, and clang 14 has no `fast-honor-pragmas`; see docs/geometry.md).
# Built on every target, also without -march=native (cross builds).
adapt3r_add_test(test_geometry_exact test_geometry_exact.cpp)
adapt3r_build_like_users(test_geometry_exact)

# Its own executable: it replaces the global operator new to count allocations.
adapt3r_add_test(test_geometry_noalloc test_geometry_noalloc.cpp)
