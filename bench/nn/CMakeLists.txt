# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_benchmark(bench_conv bench_conv.cpp LIBS Threads::Threads)
