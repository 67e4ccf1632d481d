# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_diffusion test_diffusion.cpp LIBS Threads::Threads)
# Its own executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_diffusion_no_alloc test_diffusion_no_alloc.cpp LIBS Threads::Threads)

# The same claims (DDIM bit for bit, parity tolerances, thread-count identity) with FMA
# contraction forced on and the widest vectors of this machine.
adapt3r_add_native_test(test_diffusion_native test_diffusion.cpp LIBS Threads::Threads)
adapt3r_add_fixture_check(diffusion)
