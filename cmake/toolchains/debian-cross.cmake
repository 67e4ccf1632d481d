# SPDX-License-Identifier: MIT
# Cross toolchain for Debian's g++-<triple> packages; tests run under qemu-user.
#   cmake -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/debian-cross.cmake -DADAPT3R_CROSS_ARCH=aarch64|armhf|s390x
set(ADAPT3R_CROSS_ARCH "" CACHE STRING "Debian architecture to cross-compile for (aarch64, armhf, s390x)")
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES ADAPT3R_CROSS_ARCH)  # try_compile re-reads this file
if(ADAPT3R_CROSS_ARCH STREQUAL "aarch64")
  set(_triple aarch64-linux-gnu)
  set(_qemu qemu-aarch64)
elseif(ADAPT3R_CROSS_ARCH STREQUAL "armhf")
  set(_triple arm-linux-gnueabihf)
  set(_qemu qemu-arm)
elseif(ADAPT3R_CROSS_ARCH STREQUAL "s390x")
  set(_triple s390x-linux-gnu)
  set(_qemu qemu-s390x)
else()
  message(FATAL_ERROR "ADAPT3R_CROSS_ARCH must be aarch64, armhf or s390x (got '${ADAPT3R_CROSS_ARCH}')")
endif()
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR ${ADAPT3R_CROSS_ARCH})
set(CMAKE_CXX_COMPILER ${_triple}-g++)
set(CMAKE_CROSSCOMPILING_EMULATOR ${_qemu};-L;/usr/${_triple})
# Header-only dependencies (Eigen, doctest) are architecture-independent: take the host's.
set(CMAKE_FIND_ROOT_PATH /usr/${_triple})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
