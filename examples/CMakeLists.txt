# SPDX-License-Identifier: MIT
# adapt3r_add_example(<name> <sources...>): built by a default top-level configure, run by ctest.
function(adapt3r_add_example name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE adapt3r::adapt3r adapt3r_dev_flags adapt3r_native_flags)
endfunction()

adapt3r_add_example(01_inspect_safetensors 01_inspect_safetensors.cpp)
adapt3r_add_example(02_sample_pipeline 02_sample_pipeline.cpp)
add_test(NAME 02_sample_pipeline COMMAND 02_sample_pipeline ${PROJECT_SOURCE_DIR}/data/sample/observation.safetensors)
