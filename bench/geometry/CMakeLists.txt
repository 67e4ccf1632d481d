# SPDX-License-Identifier: MIT
adapt3r_add_benchmark(bench_geometry bench_geometry.cpp)
