# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_benchmark(bench_diffusion bench_diffusion.cpp LIBS Threads::Threads)
target_compile_definitions(bench_diffusion PRIVATE ADAPT3R_BENCH_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
target_include_directories(bench_diffusion PRIVATE "${PROJECT_SOURCE_DIR}/tests")
