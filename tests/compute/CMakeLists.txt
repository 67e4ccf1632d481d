# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_compute test_thread_pool.cpp test_gemm.cpp test_streamed_gemm.cpp test_workspace.cpp LIBS Threads::Threads)
