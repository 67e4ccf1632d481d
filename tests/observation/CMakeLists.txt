# SPDX-License-Identifier: MIT
adapt3r_add_test(test_observation test_observation.cpp)
