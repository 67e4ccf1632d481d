# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_policy test_policy.cpp LIBS Threads::Threads)
# Its own executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_policy_no_alloc test_policy_no_alloc.cpp LIBS Threads::Threads)

# From authors'-format .pth checkpoints through tools/export_checkpoint.py and adapt3r-run to
# actions, against PyTorch: needs Debian's python3-torch and the adapt3r-run executable.
execute_process(COMMAND /usr/bin/python3 -c "import torch" RESULT_VARIABLE adapt3r_no_torch OUTPUT_QUIET ERROR_QUIET)
if(adapt3r_no_torch EQUAL 0 AND TARGET adapt3r-run)
  add_test(NAME test_policy_e2e COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_policy_e2e.py
                                        $<TARGET_FILE:adapt3r-run>)
  set_tests_properties(test_policy_e2e PROPERTIES TIMEOUT 900)
endif()
