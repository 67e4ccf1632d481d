# SPDX-License-Identifier: MIT
# Our GEMM against Eigen's product and OpenBLAS SGEMM, same binary, same flags, 1 and 2 threads.
# OpenBLAS and OpenMP (for Eigen's threads) are benchmark-only dependencies, never the library's.
find_package(Threads REQUIRED)
find_package(OpenMP COMPONENTS CXX)
find_path(ADAPT3R_CBLAS_INCLUDE cblas.h PATH_SUFFIXES openblas-pthread openblas
          PATHS /usr/include/x86_64-linux-gnu /usr/include/aarch64-linux-gnu)
find_library(ADAPT3R_OPENBLAS_LIB NAMES openblas)

adapt3r_add_benchmark(bench_gemm bench_gemm.cpp LIBS Threads::Threads)
if(ADAPT3R_CBLAS_INCLUDE AND ADAPT3R_OPENBLAS_LIB)
  target_include_directories(bench_gemm SYSTEM PRIVATE ${ADAPT3R_CBLAS_INCLUDE})
  target_link_libraries(bench_gemm PRIVATE ${ADAPT3R_OPENBLAS_LIB})
  target_compile_definitions(bench_gemm PRIVATE ADAPT3R_BENCH_OPENBLAS=1)
else()
  message(STATUS "adapt3r: OpenBLAS not found; bench_gemm runs without the OpenBLAS baseline")
endif()
if(OpenMP_CXX_FOUND)
  target_link_libraries(bench_gemm PRIVATE OpenMP::OpenMP_CXX)  # Eigen's product threads
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 false positive inside Eigen's AVX-512 double transpose (GeneralBlockPanelKernel.h).
  target_compile_options(bench_gemm PRIVATE -Wno-maybe-uninitialized)
endif()

adapt3r_add_benchmark(bench_thread_pool bench_thread_pool.cpp LIBS Threads::Threads)

# The hardware limits of the machine (float32 FMA peak, memory read bandwidth) that bench/limits.py
# reads for the compare_*.py scripts' "of FMA peak" / "of read bandwidth" columns.
adapt3r_add_benchmark(bench_limits bench_limits.cpp LIBS Threads::Threads)
