# SPDX-License-Identifier: MIT
adapt3r_add_test(test_camera test_camera.cpp)
