# SPDX-License-Identifier: MIT
find_package(Threads REQUIRED)
adapt3r_add_test(test_diffusion test_diffusion.cpp LIBS Threads::Threads)
# Its own executable: it replaces the global operator new/delete to count allocations.
adapt3r_add_test(test_diffusion_no_alloc test_diffusion_no_alloc.cpp LIBS Threads::Threads)

# The same claims (DDIM bit for bit, parity tolerances, thread-count identity) with FMA
# contraction forced on and the widest vectors of this machine.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-march=native" ADAPT3R_HAS_MARCH_NATIVE)
# Not under sanitizers: the g++ stage runs these; the ASan build would only repeat them slower.
if(ADAPT3R_HAS_MARCH_NATIVE AND NOT ADAPT3R_SANITIZE)
  adapt3r_add_test(test_diffusion_native test_diffusion.cpp LIBS Threads::Threads)
  # GCC honours the library's contraction guard under -ffp-contract=fast; clang only under its
  # default (-ffp-contract=on), as tests/geometry and tests/sampling do (docs/geometry.md).
  target_compile_options(test_diffusion_native PRIVATE -march=native
                         $<IF:$<CXX_COMPILER_ID:GNU>,-ffp-contract=fast,-ffp-contract=on>)
endif()

# The committed fixtures still match what PyTorch produces (only where Debian's torch exists).
find_program(ADAPT3R_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(ADAPT3R_SYSTEM_PYTHON)
  execute_process(COMMAND ${ADAPT3R_SYSTEM_PYTHON} -c "import torch, numpy"
                  RESULT_VARIABLE _adapt3r_no_torch OUTPUT_QUIET ERROR_QUIET)
  if(_adapt3r_no_torch EQUAL 0)
    add_test(NAME diffusion_fixtures_up_to_date
             COMMAND ${ADAPT3R_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/gen_fixtures.py --check --area diffusion)
    set_tests_properties(diffusion_fixtures_up_to_date PROPERTIES TIMEOUT 600)
  endif()
endif()
