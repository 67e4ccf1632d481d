# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_nn test_nn_fixtures.cpp test_nn_properties.cpp LIBS Threads::Threads)
# Its own executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_nn_no_alloc test_nn_no_alloc.cpp LIBS Threads::Threads)

# The same claims (bitwise thread-count identity, exact pooling/ReLU/Embedding, fixture
# tolerances) with FMA contraction forced on and the widest vectors of this machine.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-march=native" ADAPT3R_HAS_MARCH_NATIVE)
# Not under sanitizers: the g++ stage runs these; the ASan build would only repeat them slower.
if(ADAPT3R_HAS_MARCH_NATIVE AND NOT ADAPT3R_SANITIZE)
  adapt3r_add_test(test_nn_native test_nn_fixtures.cpp test_nn_properties.cpp
                   ${CMAKE_CURRENT_SOURCE_DIR}/../compute/test_gemm.cpp LIBS Threads::Threads)
  # GCC honours the library's contraction guard under -ffp-contract=fast; clang only under its
  # default (-ffp-contract=on), as tests/geometry and tests/sampling do (docs/geometry.md).
  target_compile_options(test_nn_native PRIVATE -march=native
                         $<IF:$<CXX_COMPILER_ID:GNU>,-ffp-contract=fast,-ffp-contract=on>)
endif()

# The committed fixtures still match what PyTorch produces (only where Debian's torch exists).
find_program(ADAPT3R_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(ADAPT3R_SYSTEM_PYTHON)
  execute_process(COMMAND ${ADAPT3R_SYSTEM_PYTHON} -c "import torch, numpy"
                  RESULT_VARIABLE _adapt3r_no_torch OUTPUT_QUIET ERROR_QUIET)
  if(_adapt3r_no_torch EQUAL 0)
    add_test(NAME nn_fixtures_up_to_date
             COMMAND ${ADAPT3R_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/gen_fixtures.py --check --area nn)
  endif()
endif()
