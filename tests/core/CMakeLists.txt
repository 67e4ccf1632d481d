adapt3r_add_test(test_core test_float16.cpp test_result.cpp test_span.cpp)
