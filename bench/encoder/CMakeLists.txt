# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_benchmark(bench_pooling bench_pooling.cpp LIBS Threads::Threads)
