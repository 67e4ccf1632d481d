# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_benchmark(bench_pooling bench_pooling.cpp LIBS Threads::Threads)
adapt3r_add_benchmark(bench_encoder bench_encoder.cpp LIBS Threads::Threads)
target_compile_definitions(bench_encoder PRIVATE ADAPT3R_BENCH_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
