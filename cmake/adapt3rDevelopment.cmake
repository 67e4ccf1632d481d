# SPDX-License-Identifier: MIT
# Settings for adapt3r's own tests, examples and benchmarks. Included only when one of them is
# built; nothing here reaches a parent project or an installed consumer.

add_library(adapt3r_dev_flags INTERFACE)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(adapt3r_dev_flags INTERFACE
    -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wold-style-cast -Wnon-virtual-dtor)
elseif(MSVC)
  target_compile_options(adapt3r_dev_flags INTERFACE /W4)
endif()
if(ADAPT3R_SANITIZE)
  target_compile_options(adapt3r_dev_flags INTERFACE -fsanitize=${ADAPT3R_SANITIZE} -fno-omit-frame-pointer
                         -fno-sanitize-recover=all)
  target_link_options(adapt3r_dev_flags INTERFACE -fsanitize=${ADAPT3R_SANITIZE})
endif()

# -march=native: benchmarks, examples and adapt3r-sim only, and only when asked for (ADAPT3R_NATIVE).
add_library(adapt3r_native_flags INTERFACE)
if(ADAPT3R_NATIVE AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(adapt3r_native_flags INTERFACE -march=native)
endif()
