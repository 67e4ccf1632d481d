# SPDX-License-Identifier: MIT
adapt3r_add_benchmark(bench_fps bench_fps.cpp)

# adapt3r's side of bench/compare_fps.py (same flags as the benchmarks; no Google Benchmark).
adapt3r_add_bench_program(fps_ours fps_ours.cpp LIBS adapt3r::adapt3r)

# Opt-in: the PCL peer program, for people who want it built with the project. The comparison
# script builds it by itself with bench/peers/build_pcl_peer.sh; the library never needs PCL.
option(ADAPT3R_BUILD_PCL_PEER "Build bench/peers/fps_pcl against PCL (needs libpcl-dev)" OFF)
if(ADAPT3R_BUILD_PCL_PEER)
  find_package(PCL 1.13 REQUIRED COMPONENTS common filters)
  add_executable(fps_pcl ${PROJECT_SOURCE_DIR}/bench/peers/fps_pcl.cpp)
  target_include_directories(fps_pcl SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(fps_pcl PRIVATE ${PCL_LIBRARIES})
endif()
