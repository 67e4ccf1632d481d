# SPDX-License-Identifier: MIT
find_package(doctest 2.4 REQUIRED CONFIG)

# One doctest main, compiled once and shared by every test executable (keeps TUs lean).
add_library(adapt3r_test_main STATIC main.cpp)
target_link_libraries(adapt3r_test_main PUBLIC adapt3r::adapt3r doctest::doctest)
target_include_directories(adapt3r_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(adapt3r_test_main PUBLIC
  ADAPT3R_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  ADAPT3R_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ADAPT3R_TEST_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}")
# Tests always run with assertions and Eigen's malloc check available, whatever the build type.
target_compile_options(adapt3r_test_main PUBLIC -UNDEBUG)
target_compile_definitions(adapt3r_test_main PUBLIC EIGEN_RUNTIME_NO_MALLOC)
target_link_libraries(adapt3r_test_main PRIVATE adapt3r_dev_flags)
# Cross builds run under qemu-user, 10-50x slower: the whole-policy suites then run at reduced
# sizes (tests/support/reduced.hpp says what each one reduces).
option(ADAPT3R_TEST_REDUCED "Run the whole-policy test suites at reduced sizes" ${CMAKE_CROSSCOMPILING})
if(ADAPT3R_TEST_REDUCED)
  target_compile_definitions(adapt3r_test_main PUBLIC ADAPT3R_TEST_REDUCED=1)
endif()

# adapt3r_add_test(<name> <sources...> [LIBS <libs...>])
# Builds one test executable and registers it with CTest under <name>.
# ADAPT3R_TESTS_TO_BUILD: empty (the default) builds and registers every C++ test. Otherwise only
# the tests it names are built and run; every other test's sources are compiled front-end only
# (-fsyntax-only, the tree's -Werror diagnostics) and registered as nothing. The CI g++ stage
# builds only the tests whose claims are about g++'s code generation or the production allocator
# this way; all of them run in the sanitizer stage (docs/ci.md).
set(ADAPT3R_TESTS_TO_BUILD "" CACHE STRING "C++ tests to build and run (empty: all); the others are compile-checked")
# ADAPT3R_TESTS_AT_O0: tests compiled at -O0 whatever the tree's flags. The sanitizer stage
# lists the ones that run in a few seconds: -O0 makes their build about 4x cheaper under ASan
# and their run about 4x slower (docs/ci.md).
set(ADAPT3R_TESTS_AT_O0 "" CACHE STRING "C++ tests compiled at -O0")
# ADAPT3R_MERGED_TESTS: tests compiled into one executable (adapt3r_merged_tests, one unity TU),
# each still its own CTest test that runs only the cases of its own source files (doctest
# --source-file). The sanitizer stage merges the tests that instantiate the whole pipeline: each
# of them alone instantiates the policy, encoder and heads again (Policy<float> alone is 43 s of
# clang ASan -O1 per TU), merged they are instantiated once (docs/ci.md).
set(ADAPT3R_MERGED_TESTS "" CACHE STRING "C++ tests built into one executable, each still its own CTest test")
function(adapt3r_add_test name)
  cmake_parse_arguments(ARG "" "COST" "LIBS" ${ARGN})
  if(name IN_LIST ADAPT3R_MERGED_TESTS)
    set(sources "")
    set(filter "")
    foreach(src IN LISTS ARG_UNPARSED_ARGUMENTS)
      get_filename_component(abs "${src}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
      list(APPEND sources "${abs}")
      list(APPEND filter "*${abs}")
    endforeach()
    set_property(GLOBAL APPEND PROPERTY ADAPT3R_MERGED_SOURCES ${sources})
    set_property(GLOBAL APPEND PROPERTY ADAPT3R_MERGED_LIBS ${ARG_LIBS})
    list(JOIN filter "," filter)
    add_test(NAME ${name} COMMAND adapt3r_merged_tests "--source-file=${filter}")
    # A filter that matches no test case would pass in silence: zero cases is a failure.
    set_tests_properties(${name} PROPERTIES FAIL_REGULAR_EXPRESSION "test cases: +0 [|]")
    if(ARG_COST)
      set_tests_properties(${name} PROPERTIES COST ${ARG_COST})
    endif()
    return()
  endif()
  if(ADAPT3R_TESTS_TO_BUILD AND NOT name IN_LIST ADAPT3R_TESTS_TO_BUILD)
    add_library(${name} OBJECT ${ARG_UNPARSED_ARGUMENTS})
    set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
    target_link_libraries(${name} PRIVATE adapt3r_test_main adapt3r_dev_flags ${ARG_LIBS})
    target_compile_options(${name} PRIVATE -fsyntax-only)
    return()
  endif()
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  # One TU per executable: its sources share the headers' parse and the instantiations of the
  # templates they test (test_encoder's three files: 54 s -> 41 s at g++ -O1); each stays a file to read.
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  target_link_libraries(${name} PRIVATE adapt3r_test_main adapt3r_dev_flags ${ARG_LIBS})
  if(name IN_LIST ADAPT3R_TESTS_AT_O0)
    target_compile_options(${name} PRIVATE -O0)
  endif()
  add_test(NAME ${name} COMMAND ${name})
  # COST: seconds measured under ASan, so ctest -j starts the longest tests first.
  if(ARG_COST)
    set_tests_properties(${name} PROPERTIES COST ${ARG_COST})
  endif()
endfunction()

# The code generation the exactness tests make their claims under, as a user's optimised build
# may emit it: FMA contraction forced on (GCC honours the library's contraction guard under
# -ffp-contract=fast; clang only under its default -ffp-contract=on, docs/geometry.md), the widest
# vectors of this machine where the compiler has -march=native, and -O2 after the tree's flags (so
# it wins) whatever the build type; the CI g++ tree builds the other tests at -O1 (docs/ci.md).
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-march=native" ADAPT3R_HAS_MARCH_NATIVE)
function(adapt3r_build_like_users target)
  target_compile_options(${target} PRIVATE $<IF:$<CXX_COMPILER_ID:GNU>,-ffp-contract=fast,-ffp-contract=on> -O2)
  if(ADAPT3R_HAS_MARCH_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
  endif()
endfunction()

# A copy of a test built that way, so its exactness and tolerance claims hold there too. Only
# where -march=native exists, and not under sanitizers: the ASan build would only repeat them slower.
function(adapt3r_add_native_test name)
  if(ADAPT3R_HAS_MARCH_NATIVE AND NOT ADAPT3R_SANITIZE)
    adapt3r_add_test(${name} ${ARGN})
    adapt3r_build_like_users(${name})
  endif()
endfunction()

# The committed fixtures of `area` still match what PyTorch produces (only where Debian's torch
# exists): tools/fixtures/gen_fixtures.py --check --area <area>.
find_program(ADAPT3R_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(ADAPT3R_SYSTEM_PYTHON)
  execute_process(COMMAND ${ADAPT3R_SYSTEM_PYTHON} -c "import torch, numpy"
                  RESULT_VARIABLE _adapt3r_no_torch OUTPUT_QUIET ERROR_QUIET)
endif()
function(adapt3r_add_fixture_check area)
  if(ADAPT3R_SYSTEM_PYTHON AND _adapt3r_no_torch EQUAL 0)
    add_test(NAME ${area}_fixtures_up_to_date
             COMMAND ${ADAPT3R_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fixtures/gen_fixtures.py --check --area ${area})
    set_tests_properties(${area}_fixtures_up_to_date PROPERTIES TIMEOUT 600)
  endif()
endfunction()

# Areas register their tests in their own folder, so independent work does not collide here.
set(ADAPT3R_TEST_AREAS "core;io;camera;geometry;sampling;interop;compute;nn;backbone;model;encoder;heads;policy;observation;threads"
    CACHE STRING "Test areas (folders of tests/) to build")
foreach(area IN LISTS ADAPT3R_TEST_AREAS)
  if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    # A renamed or mistyped area would otherwise build and run nothing, in silence.
    message(FATAL_ERROR "ADAPT3R_TEST_AREAS names '${area}', which is not a folder of tests/ "
                        "(reconfigure with -UADAPT3R_TEST_AREAS for the default list)")
  endif()
  add_subdirectory(${area})
endforeach()
get_property(adapt3r_merged_sources GLOBAL PROPERTY ADAPT3R_MERGED_SOURCES)
if(adapt3r_merged_sources)
  get_property(adapt3r_merged_libs GLOBAL PROPERTY ADAPT3R_MERGED_LIBS)
  list(REMOVE_DUPLICATES adapt3r_merged_libs)
  add_executable(adapt3r_merged_tests ${adapt3r_merged_sources})
  set_target_properties(adapt3r_merged_tests PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  target_link_libraries(adapt3r_merged_tests PRIVATE adapt3r_test_main adapt3r_dev_flags ${adapt3r_merged_libs})
endif()

# --- Every public header compiles on its own, with and without exceptions/RTTI --------------
# (architecture-independent compile checks: host builds only; the per-header check once, in the
# unsanitized build: instrumentation changes no diagnostic and 66 TUs cost a minute and a half)
if(NOT CMAKE_CROSSCOMPILING)
if(NOT ADAPT3R_SANITIZE)
file(GLOB_RECURSE adapt3r_public_headers CONFIGURE_DEPENDS
     RELATIVE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/include/adapt3r/*.hpp)
if(NOT TARGET adapt3r::nanoflann)  # interop headers compile where their dependency exists
  list(FILTER adapt3r_public_headers EXCLUDE REGEX "^adapt3r/interop/nanoflann")
endif()
if(NOT TARGET adapt3r::png)
  list(FILTER adapt3r_public_headers EXCLUDE REGEX "^adapt3r/interop/stb_png")
endif()
set(header_tus "")
foreach(h IN LISTS adapt3r_public_headers)
  string(MAKE_C_IDENTIFIER "${h}" id)
  set(tu "${CMAKE_CURRENT_BINARY_DIR}/self_contained/${id}.cpp")
  file(CONFIGURE OUTPUT "${tu}" CONTENT "#include \"${h}\"\n#include \"${h}\"\n")
  list(APPEND header_tus "${tu}")
endforeach()
add_library(adapt3r_header_self_contained OBJECT ${header_tus})
target_link_libraries(adapt3r_header_self_contained PRIVATE adapt3r::adapt3r adapt3r_dev_flags
                      $<TARGET_NAME_IF_EXISTS:adapt3r::nanoflann> $<TARGET_NAME_IF_EXISTS:adapt3r::png>)
endif()
# Without exceptions and RTTI: one TU through the umbrella (which includes every public header,
# see the umbrella check below) keeps this check cheap.
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/self_contained/umbrella_no_exceptions.cpp"
     CONTENT "#include \"adapt3r/adapt3r.hpp\"\n")
add_library(adapt3r_header_no_exceptions OBJECT "${CMAKE_CURRENT_BINARY_DIR}/self_contained/umbrella_no_exceptions.cpp")
target_link_libraries(adapt3r_header_no_exceptions PRIVATE adapt3r::adapt3r adapt3r_dev_flags)
target_compile_options(adapt3r_header_no_exceptions PRIVATE -fno-exceptions -fno-rtti)
endif()

# --- Every public class template, explicitly instantiated for float and double ----------------
# (the members no test calls compile too; front-end only: -fsyntax-only writes no object, so make
# runs it on every build, about 15 s; unsanitized host builds, like the per-header checks)
if(NOT CMAKE_CROSSCOMPILING AND NOT ADAPT3R_SANITIZE)
  add_library(adapt3r_explicit_instantiation OBJECT instantiation/explicit_instantiation.cpp)
  target_link_libraries(adapt3r_explicit_instantiation PRIVATE adapt3r::adapt3r adapt3r_dev_flags)
  target_compile_options(adapt3r_explicit_instantiation PRIVATE -fsyntax-only)
endif()
add_test(NAME every_public_class_template_is_instantiated
         COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include
                 -DLIST=${CMAKE_CURRENT_SOURCE_DIR}/instantiation/explicit_instantiation.cpp
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_instantiations.cmake)

# --- The umbrella includes every public header (and detail/ headers are not public) ----------
add_test(NAME umbrella_includes_every_public_header
         COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_umbrella.cmake)

# --- The runtime headers work in a controller built with -fno-exceptions -fno-rtti -----------
# Not in sanitized trees: a paper-size ACT policy whose paths test_policy runs instrumented (its
# ASan build cost 38 s of CPU for a 5 s run); the g++ and C++20 stages build and run it.
find_package(Threads REQUIRED)
if(NOT ADAPT3R_SANITIZE)
add_executable(no_exceptions_example no_exceptions/no_exceptions_example.cpp)
target_link_libraries(no_exceptions_example PRIVATE adapt3r::adapt3r adapt3r_dev_flags)
target_compile_options(no_exceptions_example PRIVATE -fno-exceptions -fno-rtti -UNDEBUG)
target_link_libraries(no_exceptions_example PRIVATE Threads::Threads)
add_test(NAME no_exceptions_example COMMAND no_exceptions_example ${CMAKE_CURRENT_BINARY_DIR}/no_exceptions_demo.safetensors
                                            ${PROJECT_SOURCE_DIR}/data/sample/observation.safetensors)
endif()

# --- Consumers: find_package after cmake --install, and add_subdirectory ---------------------
# (host builds only: a cross build cannot run the consumer it compiles without the emulator)
if(NOT CMAKE_CROSSCOMPILING)
add_test(NAME consumer_find_package
         COMMAND ${CMAKE_COMMAND} -DMODE=find_package -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_find_package
                 -DCXX=${CMAKE_CXX_COMPILER} -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
add_test(NAME consumer_add_subdirectory
         COMMAND ${CMAKE_COMMAND} -DMODE=add_subdirectory -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_add_subdirectory
                 -DCXX=${CMAKE_CXX_COMPILER} -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
set_tests_properties(consumer_find_package consumer_add_subdirectory PROPERTIES TIMEOUT 600 COST 15)
# The test command's fuzz stage fails on a finding and reports where its input is (stand-in fuzzers).
add_test(NAME ci_fuzz_stage_fails_on_a_finding COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ci/test_fuzz_stage.sh)
# Every tracked C++ file keeps the committed .clang-format (tools/ci/check_format.sh --fix repairs).
find_program(ADAPT3R_CLANG_FORMAT NAMES clang-format-14 clang-format)
find_program(ADAPT3R_GIT git)
if(ADAPT3R_CLANG_FORMAT AND ADAPT3R_GIT AND EXISTS ${PROJECT_SOURCE_DIR}/.git)
  add_test(NAME ci_sources_are_formatted COMMAND ${PROJECT_SOURCE_DIR}/tools/ci/check_format.sh)
endif()
endif()
