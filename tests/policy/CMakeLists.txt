# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_policy test_policy.cpp LIBS Threads::Threads COST 50)  # 50 s under ASan
adapt3r_add_test(test_temporal_aggregation test_temporal_aggregation.cpp)
adapt3r_add_test(test_rotation_6d test_rotation_6d.cpp)
# The aggregation bit for bit with FMA contraction forced on and the widest vectors of this machine.
adapt3r_add_native_test(test_temporal_aggregation_native test_temporal_aggregation.cpp)
# Not under sanitizers, like the soak below: both make claims about the production allocator and
# timing (ASan's allocator quarantines freed memory, so the resident set grows), and at paper
# sizes they take minutes there; test_policy and test_threads run the same paths instrumented.
if(NOT ADAPT3R_SANITIZE)
# Its own executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_policy_no_alloc test_policy_no_alloc.cpp LIBS Threads::Threads)

# From authors'-format .pth checkpoints through tools/export_checkpoint.py and adapt3r-run to
# actions, against PyTorch: needs Debian's python3-torch and the adapt3r-run executable.
execute_process(COMMAND /usr/bin/python3 -c "import torch" RESULT_VARIABLE adapt3r_no_torch OUTPUT_QUIET ERROR_QUIET)
if(adapt3r_no_torch EQUAL 0 AND TARGET adapt3r-run)
  add_test(NAME test_policy_e2e COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_policy_e2e.py
                                        $<TARGET_FILE:adapt3r-run>)
  # COST: seconds measured in CI, so ctest -j starts the longest tests first (no tail on one core).
  set_tests_properties(test_policy_e2e PROPERTIES TIMEOUT 900 COST 60)
endif()

# Soak: 5 000 act calls at reduced size on randomized valid and invalid observations (no crash,
# no NaN, zeros on error, no RSS growth; latency printed). The paper-size run (100 000 calls, about
# half an hour in a Release -DADAPT3R_NATIVE=ON tree) is a documented command: docs/ci.md, "Soak".
add_executable(adapt3r_soak soak.cpp)
target_link_libraries(adapt3r_soak PRIVATE adapt3r::adapt3r adapt3r_dev_flags adapt3r_native_flags Threads::Threads)
target_compile_definitions(adapt3r_soak PRIVATE ADAPT3R_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME soak_policy COMMAND adapt3r_soak --calls 5000 --size reduced)
set_tests_properties(soak_policy PROPERTIES TIMEOUT 900 LABELS soak COST 22)
endif()
