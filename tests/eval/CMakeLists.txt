cpfloc_add_test(eval_tests SOURCES pose_error_test.cc LIBS cpfloc_eval)
