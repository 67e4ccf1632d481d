# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_benchmark(bench_policy bench_policy.cpp LIBS Threads::Threads)
target_compile_definitions(bench_policy PRIVATE ADAPT3R_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                ADAPT3R_BENCH_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}")
