adapt3r_add_benchmark(bench_backbone bench_backbone.cpp)
target_compile_definitions(bench_backbone PRIVATE ADAPT3R_BENCH_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
