# SPDX-License-Identifier: MIT
# Loaded models shared by several threads; tools/run_tests.sh also builds this area with
# clang -fsanitize=thread (stage "tsan"), where a data race fails the test.
find_package(Threads REQUIRED)
adapt3r_add_test(test_threads test_shared_model.cpp LIBS Threads::Threads)

# The TSan stage's self-check: a racy program that must be reported (see tsan_canary.cpp).
if(ADAPT3R_SANITIZE MATCHES "thread")
  add_executable(tsan_canary tsan_canary.cpp)
  target_link_libraries(tsan_canary PRIVATE adapt3r_dev_flags Threads::Threads)
  target_compile_options(tsan_canary PRIVATE -O0)
  add_test(NAME tsan_detects_a_deliberate_race COMMAND tsan_canary)
  set_tests_properties(tsan_detects_a_deliberate_race PROPERTIES WILL_FAIL TRUE)
endif()
