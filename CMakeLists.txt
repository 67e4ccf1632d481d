# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.21...3.25)

file(STRINGS include/adapt3r/version.hpp _adapt3r_v REGEX "#define ADAPT3R_VERSION_(MAJOR|MINOR|PATCH) ")
string(REGEX REPLACE ".*MAJOR ([0-9]+).*MINOR ([0-9]+).*PATCH ([0-9]+).*" "\\1.\\2.\\3" _adapt3r_v "${_adapt3r_v}")
project(adapt3r VERSION ${_adapt3r_v} LANGUAGES CXX)

option(ADAPT3R_BUILD_TESTS "Build the adapt3r unit tests" ${PROJECT_IS_TOP_LEVEL})
option(ADAPT3R_BUILD_EXAMPLES "Build the adapt3r examples and tools (adapt3r-run)" ${PROJECT_IS_TOP_LEVEL})
option(ADAPT3R_BUILD_BENCHMARKS "Build the adapt3r benchmarks (needs Google Benchmark)" ${PROJECT_IS_TOP_LEVEL})
option(ADAPT3R_INSTALL "Generate adapt3r install rules" ${PROJECT_IS_TOP_LEVEL})
option(ADAPT3R_NATIVE "Compile adapt3r's own benchmarks, examples and adapt3r-sim with -march=native" OFF)
option(ADAPT3R_BUILD_FUZZERS "Build the libFuzzer targets (clang; ASan + UBSan)" OFF)
option(ADAPT3R_BUILD_SIM "Build the simulated task, adapt3r-sim (needs libmujoco-dev, libhdf5-dev, libstb-dev)" ${PROJECT_IS_TOP_LEVEL})
option(ADAPT3R_BUILD_PYTHON "Build the Python package (needs pybind11-dev, python3-dev; not with sanitizers)" ${PROJECT_IS_TOP_LEVEL})
set(ADAPT3R_SANITIZE "" CACHE STRING "Sanitizers for adapt3r's own targets, e.g. address,undefined")

include(GNUInstallDirs)

if(NOT TARGET Eigen3::Eigen)  # a parent project may provide it
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()

add_library(adapt3r INTERFACE)
add_library(adapt3r::adapt3r ALIAS adapt3r)
target_include_directories(adapt3r INTERFACE
  "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>"
  "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
target_compile_features(adapt3r INTERFACE cxx_std_17)
target_link_libraries(adapt3r INTERFACE Eigen3::Eigen)

# Optional interop (include/adapt3r/interop/): its own target, only where its dependency is found;
# the core and the umbrella header never include it.
if(NOT TARGET nanoflann::nanoflann)
  find_package(nanoflann CONFIG QUIET)
endif()
if(TARGET nanoflann::nanoflann)
  add_library(adapt3r_nanoflann INTERFACE)
  add_library(adapt3r::nanoflann ALIAS adapt3r_nanoflann)
  set_target_properties(adapt3r_nanoflann PROPERTIES EXPORT_NAME nanoflann)
  target_link_libraries(adapt3r_nanoflann INTERFACE adapt3r nanoflann::nanoflann)
else()
  message(STATUS "adapt3r: nanoflann not found: no adapt3r::nanoflann target (Debian: libnanoflann-dev)")
endif()

# PNG writing (include/adapt3r/interop/stb_png.hpp) where Debian's libstb-dev is found.
find_path(ADAPT3R_STB_INCLUDE_DIR stb/stb_image_write.h)
if(ADAPT3R_STB_INCLUDE_DIR)
  add_library(adapt3r_png INTERFACE)
  add_library(adapt3r::png ALIAS adapt3r_png)
  set_target_properties(adapt3r_png PROPERTIES EXPORT_NAME png)
  # The consumer's own stb location is found by adapt3rConfig.cmake.
  target_include_directories(adapt3r_png SYSTEM INTERFACE "$<BUILD_INTERFACE:${ADAPT3R_STB_INCLUDE_DIR}>")
  target_link_libraries(adapt3r_png INTERFACE adapt3r)
else()
  message(STATUS "adapt3r: stb_image_write.h not found: no adapt3r::png target (Debian: libstb-dev)")
endif()

# Our own targets only: warnings, sanitizers and (opt-in) native code generation. Never exported.
if(ADAPT3R_BUILD_TESTS OR ADAPT3R_BUILD_EXAMPLES OR ADAPT3R_BUILD_BENCHMARKS OR ADAPT3R_BUILD_FUZZERS OR
   ADAPT3R_BUILD_PYTHON OR ADAPT3R_BUILD_SIM)
  include(cmake/adapt3rDevelopment.cmake)
endif()

if(ADAPT3R_BUILD_TESTS)
  enable_testing()
endif()
# Examples first: the tests run adapt3r-run.
if(ADAPT3R_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(ADAPT3R_BUILD_TESTS)
  add_subdirectory(tests)
endif()
# The simulator links MuJoCo and HDF5, which a cross build does not have.
if(ADAPT3R_BUILD_SIM AND NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(sim)
endif()
# A sanitized extension would need the sanitizer runtime preloaded into python3; a cross build
# has no target interpreter to build against.
if(ADAPT3R_BUILD_PYTHON AND NOT ADAPT3R_SANITIZE AND NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(python)
endif()
if(ADAPT3R_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
if(ADAPT3R_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
# One goal for a list of targets (tools/run_tests.sh's subset trees): the Makefile generator builds
# several `--target` goals one after another, which leaves a core idle when each is a single TU.
set(ADAPT3R_BUILD_SET "" CACHE STRING "Targets that the adapt3r_build_set target builds")
if(ADAPT3R_BUILD_SET)
  add_custom_target(adapt3r_build_set)
  add_dependencies(adapt3r_build_set ${ADAPT3R_BUILD_SET})
endif()

if(ADAPT3R_INSTALL)
  include(CMakePackageConfigHelpers)
  install(DIRECTORY include/adapt3r DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS adapt3r EXPORT adapt3rTargets)
  install(EXPORT adapt3rTargets NAMESPACE adapt3r:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/adapt3r)
  if(TARGET adapt3r_nanoflann)
    install(TARGETS adapt3r_nanoflann EXPORT adapt3rNanoflannTargets)
    install(EXPORT adapt3rNanoflannTargets NAMESPACE adapt3r:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/adapt3r)
  endif()
  if(TARGET adapt3r_png)
    install(TARGETS adapt3r_png EXPORT adapt3rPngTargets)
    install(EXPORT adapt3rPngTargets NAMESPACE adapt3r:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/adapt3r)
  endif()
  configure_package_config_file(cmake/adapt3rConfig.cmake.in
    "${CMAKE_CURRENT_BINARY_DIR}/adapt3rConfig.cmake"
    INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/adapt3r)
  write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/adapt3rConfigVersion.cmake"
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/adapt3rConfig.cmake"
                "${CMAKE_CURRENT_BINARY_DIR}/adapt3rConfigVersion.cmake"
          DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/adapt3r)
  install(FILES LICENSE DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/adapt3r)
endif()
