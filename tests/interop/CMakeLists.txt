# SPDX-License-Identifier: MIT
# Optional interop: built where its dependency is (install_deps.sh installs libnanoflann-dev).
if(TARGET adapt3r::nanoflann)
  adapt3r_add_test(test_interop test_nanoflann.cpp LIBS adapt3r::nanoflann)
else()
  message(STATUS "adapt3r: test_interop not built: nanoflann not found")
endif()
