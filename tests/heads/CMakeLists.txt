# SPDX-License-Identifier: MIT
# ACT, BAKU and Diffusion Policy (UNet, DDIM): the headers of include/adapt3r/heads/.
find_package(Threads REQUIRED)
adapt3r_add_test(test_heads test_heads_fixtures.cpp test_heads_load.cpp LIBS Threads::Threads)
adapt3r_add_test(test_diffusion test_diffusion.cpp LIBS Threads::Threads)
# The properties every head shares (test_head_properties.cpp's header says which); its own
# executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_head_properties test_head_properties.cpp LIBS Threads::Threads COST 30)

# The same claims (parity tolerances, bitwise thread-count identity, DDIM bit for bit) with FMA
# contraction forced on and the widest vectors of this machine.
adapt3r_add_native_test(test_heads_native test_heads_fixtures.cpp LIBS Threads::Threads)
adapt3r_add_native_test(test_diffusion_native test_diffusion.cpp LIBS Threads::Threads)
adapt3r_add_fixture_check(heads)
adapt3r_add_fixture_check(diffusion)
