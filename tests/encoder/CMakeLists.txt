# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_encoder test_encoder_fixtures.cpp test_encoder_model_files.cpp test_encoder_e2e.cpp LIBS Threads::Threads)
# The properties every configuration shares, and the parts' allocation claims; its own
# executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_encoder_properties test_encoder_properties.cpp
                 LIBS Threads::Threads)

# The exporter's own tests (rejections, EMA mapping, CLI) need Debian's python3-torch; registered
# only when it is importable. The C++ tests above never need Python.
execute_process(COMMAND /usr/bin/python3 -c "import torch, torchvision" RESULT_VARIABLE adapt3r_no_torch OUTPUT_QUIET ERROR_QUIET)
if(adapt3r_no_torch EQUAL 0)
  add_test(NAME test_export_checkpoint
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_export_checkpoint.py)
  set_tests_properties(test_export_checkpoint PROPERTIES TIMEOUT 600 COST 24)  # started early by ctest -j
  # The PyTorch reference of the whole encoder checked against independent computations.
  add_test(NAME test_reference_encoder COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_reference_encoder.py)
  set_tests_properties(test_reference_encoder PROPERTIES TIMEOUT 600)
endif()
