# SPDX-License-Identifier: MIT
# The Python package `adapt3r` (docs/python.md): the pybind11 extension adapt3r._adapt3r and the
# pure-Python modules beside it. Built only where Debian's pybind11-dev and python3-dev are found;
# the header-only library never depends on it. Importable from the build tree
# (PYTHONPATH=<build>/python) and installed by `cmake --install` into ADAPT3R_PYTHON_INSTALL_DIR.
# Debian's interpreter (where python3-numpy, python3-torch and python3-pytest live), unless told.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
if(Python3_FOUND)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "adapt3r: pybind11 or the Python headers not found: no Python package (Debian: pybind11-dev python3-dev)")
  return()
endif()

# NO_EXTRAS: no LTO (the same code generation as adapt3r-run's, and no serial link step);
# hidden visibility, which pybind11 would otherwise set, set here.
pybind11_add_module(adapt3r_python MODULE NO_EXTRAS src/module.cpp)
target_link_libraries(adapt3r_python PRIVATE adapt3r::adapt3r adapt3r_dev_flags)
if(TARGET adapt3r::png)  # Policy.save_pictures(png=...)
  target_link_libraries(adapt3r_python PRIVATE adapt3r::png)
  target_compile_definitions(adapt3r_python PRIVATE ADAPT3R_PYTHON_HAVE_PNG=1)
endif()
set(adapt3r_python_dir "${CMAKE_BINARY_DIR}/python/adapt3r")
set_target_properties(adapt3r_python PROPERTIES OUTPUT_NAME _adapt3r CXX_VISIBILITY_PRESET hidden
                      VISIBILITY_INLINES_HIDDEN ON
                      LIBRARY_OUTPUT_DIRECTORY "${adapt3r_python_dir}")

# The pure-Python files next to the extension, so the build tree is an importable package.
file(GLOB adapt3r_python_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/adapt3r/*")
set(adapt3r_python_copies)
foreach(src ${adapt3r_python_sources})
  get_filename_component(name "${src}" NAME)
  add_custom_command(OUTPUT "${adapt3r_python_dir}/${name}"
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different "${src}" "${adapt3r_python_dir}/${name}"
                     DEPENDS "${src}" VERBATIM)
  list(APPEND adapt3r_python_copies "${adapt3r_python_dir}/${name}")
endforeach()
# adapt3r.check runs the project's exporter and PyTorch reference: a copy of them goes with the
# package (adapt3r/_tools/), so an installed package checks checkpoints without a checkout.
file(GLOB adapt3r_python_reference CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/tools/reference/*.py")
set(adapt3r_python_tools "${PROJECT_SOURCE_DIR}/tools/export_checkpoint.py" ${adapt3r_python_reference})
foreach(src ${adapt3r_python_tools})
  file(RELATIVE_PATH rel "${PROJECT_SOURCE_DIR}/tools" "${src}")
  add_custom_command(OUTPUT "${adapt3r_python_dir}/_tools/${rel}"
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different "${src}" "${adapt3r_python_dir}/_tools/${rel}"
                     DEPENDS "${src}" VERBATIM)
  list(APPEND adapt3r_python_copies "${adapt3r_python_dir}/_tools/${rel}")
endforeach()
add_custom_target(adapt3r_python_files ALL DEPENDS ${adapt3r_python_copies})
add_dependencies(adapt3r_python adapt3r_python_files)

if(ADAPT3R_INSTALL)
  # Debian's python3 puts /usr/local/lib/python3.X/dist-packages on sys.path.
  set(ADAPT3R_PYTHON_INSTALL_DIR
      "${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
      CACHE STRING "Where cmake --install puts the adapt3r Python package (relative: under the prefix)")
  install(TARGETS adapt3r_python LIBRARY DESTINATION "${ADAPT3R_PYTHON_INSTALL_DIR}/adapt3r")
  install(FILES ${adapt3r_python_sources} DESTINATION "${ADAPT3R_PYTHON_INSTALL_DIR}/adapt3r")
  install(FILES "${PROJECT_SOURCE_DIR}/tools/export_checkpoint.py"
          DESTINATION "${ADAPT3R_PYTHON_INSTALL_DIR}/adapt3r/_tools")
  install(FILES ${adapt3r_python_reference} DESTINATION "${ADAPT3R_PYTHON_INSTALL_DIR}/adapt3r/_tools/reference")
endif()

if(ADAPT3R_BUILD_TESTS)
  execute_process(COMMAND "${Python3_EXECUTABLE}" -c "import pytest, numpy" RESULT_VARIABLE adapt3r_no_pytest
                  OUTPUT_QUIET ERROR_QUIET)
  if(adapt3r_no_pytest EQUAL 0 AND TARGET adapt3r-run)
    add_test(NAME test_python
             COMMAND "${Python3_EXECUTABLE}" -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/tests")
    set_tests_properties(test_python PROPERTIES TIMEOUT 600 COST 30
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;ADAPT3R_RUN=$<TARGET_FILE:adapt3r-run>;ADAPT3R_SOURCE_DIR=${PROJECT_SOURCE_DIR};ADAPT3R_BUILD_DIR=${CMAKE_BINARY_DIR};ADAPT3R_PYTHON_INSTALL_DIR=${ADAPT3R_PYTHON_INSTALL_DIR}")
  else()
    message(STATUS "adapt3r: python3-pytest or adapt3r-run missing: no test_python")
  endif()
endif()
