# SPDX-License-Identifier: MIT
# The simulated "lift the cube" task (docs/sim.md): adapt3r-sim and its tests. Built only where
# Debian's libmujoco-dev (MuJoCo 2.2, C API), libhdf5-dev and libstb-dev are found; the header-only
# library never depends on it. Both are found by hand: the CMake package Debian ships for MuJoCo
# names an include directory of libqhull that libmujoco-dev does not install, and FindHDF5 needs
# the C language enabled.
find_path(ADAPT3R_MUJOCO_INCLUDE_DIR mujoco/mujoco.h)
find_library(ADAPT3R_MUJOCO_LIBRARY mujoco)
find_path(ADAPT3R_HDF5_INCLUDE_DIR hdf5.h PATH_SUFFIXES hdf5/serial)
find_library(ADAPT3R_HDF5_LIBRARY NAMES hdf5_serial hdf5)
if(NOT ADAPT3R_MUJOCO_INCLUDE_DIR OR NOT ADAPT3R_MUJOCO_LIBRARY OR NOT ADAPT3R_HDF5_INCLUDE_DIR OR
   NOT ADAPT3R_HDF5_LIBRARY OR NOT TARGET adapt3r::png)
  message(STATUS "adapt3r: MuJoCo, HDF5 or stb not found: no adapt3r-sim (Debian: libmujoco-dev libhdf5-dev libstb-dev)")
  return()
endif()

add_library(adapt3r_sim INTERFACE)
target_include_directories(adapt3r_sim SYSTEM INTERFACE ${ADAPT3R_MUJOCO_INCLUDE_DIR} ${ADAPT3R_HDF5_INCLUDE_DIR})
target_include_directories(adapt3r_sim INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(adapt3r_sim INTERFACE adapt3r::adapt3r adapt3r::png ${ADAPT3R_MUJOCO_LIBRARY}
                      ${ADAPT3R_HDF5_LIBRARY})
target_compile_definitions(adapt3r_sim INTERFACE
                           ADAPT3R_SIM_SCENE="${CMAKE_CURRENT_SOURCE_DIR}/assets/lift_cube.xml")

add_executable(adapt3r-sim adapt3r_sim.cpp)
target_link_libraries(adapt3r-sim PRIVATE adapt3r_sim adapt3r_dev_flags adapt3r_native_flags)

if(ADAPT3R_BUILD_TESTS)
  adapt3r_add_test(test_sim tests/test_sim.cpp LIBS adapt3r_sim)
  # A claim about the production build's trajectories (a sanitized or -O0 build rounds differently
  # and runs each episode 10x slower); test_sim runs the same loop under the sanitizers.
  if(NOT ADAPT3R_SANITIZE)
    adapt3r_add_test(test_sim_closed_loop tests/test_closed_loop.cpp LIBS adapt3r_sim)
  endif()
  execute_process(COMMAND /usr/bin/python3 -c "import h5py" RESULT_VARIABLE adapt3r_no_h5py OUTPUT_QUIET ERROR_QUIET)
  if(adapt3r_no_h5py EQUAL 0)
    add_test(NAME test_sim_hdf5_layout
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_hdf5_layout.py $<TARGET_FILE:adapt3r-sim>)
    set_tests_properties(test_sim_hdf5_layout PROPERTIES TIMEOUT 300)
    if(TARGET adapt3r-run)
      add_test(NAME test_train_act
               COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_train_act.py
                       $<TARGET_FILE:adapt3r-sim> $<TARGET_FILE:adapt3r-run>)
      set_tests_properties(test_train_act PROPERTIES TIMEOUT 300)
    endif()
  else()
    message(STATUS "adapt3r: python3-h5py not found: no test_sim_hdf5_layout")
  endif()
endif()
