# SPDX-License-Identifier: MIT
adapt3r_add_test(test_camera test_camera.cpp)
adapt3r_add_test(test_sensor_frame test_sensor_frame.cpp)
adapt3r_add_fixture_check(sensor_frames)
