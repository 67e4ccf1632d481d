# SPDX-License-Identifier: MIT
# Builds and runs a tiny consumer project against adapt3r, the way a user would:
#   MODE=find_package     cmake --install adapt3r into a prefix, then find_package(adapt3r 0.1)
#   MODE=add_subdirectory add_subdirectory(<adapt3r source>) from the consumer's CMakeLists
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
endfunction()

set(common -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_BUILD_TYPE=Release)
if(MODE STREQUAL "find_package")
  run(${CMAKE_COMMAND} -S "${SOURCE_DIR}" -B "${WORK_DIR}/adapt3r-build" ${common}
      -DADAPT3R_BUILD_TESTS=OFF -DADAPT3R_BUILD_EXAMPLES=OFF -DADAPT3R_BUILD_BENCHMARKS=OFF -DADAPT3R_BUILD_PYTHON=OFF
      -DADAPT3R_INSTALL=ON)
  run(${CMAKE_COMMAND} --install "${WORK_DIR}/adapt3r-build" --prefix "${WORK_DIR}/prefix")
  if(NOT EXISTS "${WORK_DIR}/prefix/include/adapt3r/adapt3r.hpp")
    message(FATAL_ERROR "install did not place include/adapt3r/adapt3r.hpp")
  endif()
  run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/consumer/find_package" -B "${WORK_DIR}/build" ${common}
      -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix)
elseif(MODE STREQUAL "add_subdirectory")
  run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/consumer/add_subdirectory" -B "${WORK_DIR}/build" ${common}
      -DADAPT3R_SOURCE=${SOURCE_DIR})
else()
  message(FATAL_ERROR "unknown MODE '${MODE}'")
endif()
run(${CMAKE_COMMAND} --build "${WORK_DIR}/build")
execute_process(COMMAND "${WORK_DIR}/build/consumer" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0 OR NOT out MATCHES "consumer ok")
  message(FATAL_ERROR "consumer failed (${rc}):\n${out}\n${err}")
endif()
message(STATUS "${MODE}: ${out}")
