# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_heads test_heads_fixtures.cpp test_heads_load.cpp test_temporal_aggregation.cpp
                 LIBS Threads::Threads)
# Its own executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_heads_no_alloc test_heads_no_alloc.cpp LIBS Threads::Threads)

# The same claims (parity tolerances, bitwise thread-count identity, the aggregation bit for bit)
# with FMA contraction forced on and the widest vectors of this machine.
adapt3r_add_native_test(test_heads_native test_heads_fixtures.cpp test_temporal_aggregation.cpp LIBS Threads::Threads)
adapt3r_add_fixture_check(heads)
