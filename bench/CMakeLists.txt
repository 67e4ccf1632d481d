# SPDX-License-Identifier: MIT
find_package(benchmark REQUIRED CONFIG)

# Prints the build context (compiler, flags, Eigen SIMD) in every benchmark binary's header.
string(TOUPPER "${CMAKE_BUILD_TYPE}" _adapt3r_build_type)
add_library(adapt3r_bench_main STATIC bench_main.cpp)
target_link_libraries(adapt3r_bench_main PUBLIC adapt3r::adapt3r benchmark::benchmark adapt3r_native_flags)
target_include_directories(adapt3r_bench_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(adapt3r_bench_main PRIVATE
  ADAPT3R_BENCH_CXX_FLAGS="${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_adapt3r_build_type}}"
  ADAPT3R_BENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
  ADAPT3R_BENCH_NATIVE=$<BOOL:${ADAPT3R_NATIVE}>)

# ADAPT3R_BENCHMARKS_COMPILE_ONLY: compile the benchmark programs front-end only (-fsyntax-only,
# the tree's -Werror diagnostics) instead of building them; the CI g++ stage's default, where no
# benchmark runs (bench/README.md builds them for real).
option(ADAPT3R_BENCHMARKS_COMPILE_ONLY "Compile-check the benchmarks instead of building them" OFF)

# adapt3r_add_bench_program(<name> <sources...> [LIBS <libs...>]): a benchmark executable, or its
# compile check.
function(adapt3r_add_bench_program name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  if(ADAPT3R_BENCHMARKS_COMPILE_ONLY)
    add_library(${name} OBJECT ${ARG_UNPARSED_ARGUMENTS})
    target_compile_options(${name} PRIVATE -fsyntax-only)
  else()
    add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  endif()
  target_link_libraries(${name} PRIVATE adapt3r_dev_flags adapt3r_native_flags ${ARG_LIBS})
endfunction()

# adapt3r_add_benchmark(<name> <sources...> [LIBS <libs...>]): a Google Benchmark program.
function(adapt3r_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  adapt3r_add_bench_program(${name} ${ARG_UNPARSED_ARGUMENTS} LIBS adapt3r_bench_main ${ARG_LIBS})
endfunction()

foreach(area io geometry sampling compute nn backbone model encoder heads diffusion policy)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
