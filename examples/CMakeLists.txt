# SPDX-License-Identifier: MIT
# adapt3r_add_example(<name> <sources...>): built by a default top-level configure, run by ctest.
function(adapt3r_add_example name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE adapt3r::adapt3r adapt3r_dev_flags adapt3r_native_flags)
endfunction()

adapt3r_add_example(01_inspect_safetensors 01_inspect_safetensors.cpp)
find_package(Threads REQUIRED)
adapt3r_add_example(02_sample_pipeline 02_sample_pipeline.cpp)
target_link_libraries(02_sample_pipeline PRIVATE Threads::Threads)
add_test(NAME 02_sample_pipeline
         COMMAND 02_sample_pipeline --threads 1 --demo-dir ${CMAKE_CURRENT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR}/data/sample/observation.safetensors)

# adapt3r-run: the command-line runner (no Python needed).
adapt3r_add_example(adapt3r-run adapt3r_run.cpp)
target_link_libraries(adapt3r-run PRIVATE Threads::Threads)
if(TARGET adapt3r::png)  # --png
  target_link_libraries(adapt3r-run PRIVATE adapt3r::png)
  target_compile_definitions(adapt3r-run PRIVATE ADAPT3R_RUN_HAVE_PNG=1)
endif()
if(ADAPT3R_INSTALL)
  install(TARGETS adapt3r-run RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
