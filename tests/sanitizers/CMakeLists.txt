# The sanitizer runtimes' own behaviour that our tests depend on (and the suppressions beside).
cpfloc_add_test(sanitizer_tests SOURCES vptr_at_descriptor_limit_test.cc)
if(CPFLOC_SANITIZE MATCHES "undefined")
  target_compile_definitions(sanitizer_tests PRIVATE CPFLOC_UBSAN_VPTR=1)
endif()
