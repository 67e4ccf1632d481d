# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_benchmark(bench_heads bench_heads.cpp LIBS Threads::Threads)
target_compile_definitions(bench_heads PRIVATE ADAPT3R_BENCH_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
# The hash-recipe weights of the parity fixtures (tests/heads/heads_recipe.hpp), so
# bench/compare_heads.py can time PyTorch on the very same weights.
target_include_directories(bench_heads PRIVATE ${PROJECT_SOURCE_DIR}/tests)
