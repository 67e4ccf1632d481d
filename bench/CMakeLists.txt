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

# adapt3r_add_benchmark(<name> <sources...> [LIBS <libs...>])
function(adapt3r_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE adapt3r_bench_main adapt3r_dev_flags adapt3r_native_flags ${ARG_LIBS})
endfunction()

foreach(area io geometry sampling compute nn backbone model encoder heads diffusion policy)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
