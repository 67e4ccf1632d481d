# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_nn test_nn_fixtures.cpp test_nn_properties.cpp LIBS Threads::Threads)
# Its own executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_nn_no_alloc test_nn_no_alloc.cpp LIBS Threads::Threads)

# The same claims (bitwise thread-count identity, exact pooling/ReLU/Embedding, fixture
# tolerances) with FMA contraction forced on and the widest vectors of this machine.
adapt3r_add_native_test(test_nn_native test_nn_fixtures.cpp test_nn_properties.cpp
                        ${CMAKE_CURRENT_SOURCE_DIR}/../compute/test_gemm.cpp LIBS Threads::Threads)
adapt3r_add_fixture_check(nn)
