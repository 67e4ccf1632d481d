# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_compute test_thread_pool.cpp test_gemm.cpp test_streamed_gemm.cpp test_workspace.cpp LIBS Threads::Threads)
# The kernels' widths depend on the target (MR, NR, the streamed panels, the four-panel group with
# 32 vector registers): the same claims at this machine's widest vectors.
adapt3r_add_native_test(test_compute_native test_thread_pool.cpp test_gemm.cpp test_streamed_gemm.cpp
                        test_workspace.cpp LIBS Threads::Threads)
