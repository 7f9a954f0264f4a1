# tests/sanitizers/sanitizers.cmake — in the sanitizer tree (PRIMSHADE_SANITIZE=ON), makes
# any AddressSanitizer or UndefinedBehaviorSanitizer report fail the suite, from whichever
# process it comes: a test binary, the CLI, the daemon (also while it shuts down, after
# a test's last assertion), or a mesh-import child of the daemon (whose crash the daemon
# turns into a 422, so a test would otherwise pass). include() it at the END of
# tests/CMakeLists.txt, after every add_test.
#
# How: every test gets ASAN_OPTIONS/UBSAN_OPTIONS with log_path= in one folder (appended
# to its ENVIRONMENT, so these values win over PS_TEST_ENV's); sanitizers/clear empties the
# folder first and sanitizers/reports, run after every other test, fails listing each
# report found there (tests/sanitizers/check_reports.py). PS_SANITIZED=1 tells a test that
# its binaries run on ASan's allocator (for the one that measures glibc malloc's page faults).
#
# Leaks are not checked here (detect_leaks=0): LeakSanitizer reports every block that a
# library which glvnd or OpenImageIO dlclose()s at exit still pointed to (its globals are
# unmapped before the check), with the module gone from the stack, so no suppression can
# name it. tests/leaks/ checks leaks with valgrind instead, in the plain tree.
if(PRIMSHADE_SANITIZE)
  set(PS_SAN_REPORTS ${CMAKE_BINARY_DIR}/sanitizer-reports)
  get_property(ps_san_tests DIRECTORY PROPERTY TESTS)
  add_test(NAME sanitizers/clear
           COMMAND ${PYTHON3_SYSTEM} ${CMAKE_CURRENT_LIST_DIR}/check_reports.py --clear ${PS_SAN_REPORTS})
  add_test(NAME sanitizers/reports
           COMMAND ${PYTHON3_SYSTEM} ${CMAKE_CURRENT_LIST_DIR}/check_reports.py ${PS_SAN_REPORTS})
  set_tests_properties(sanitizers/clear PROPERTIES FIXTURES_SETUP ps_sanitizer_reports LABELS sanitizers)
  set_tests_properties(sanitizers/reports PROPERTIES FIXTURES_CLEANUP ps_sanitizer_reports LABELS sanitizers)
  foreach(t ${ps_san_tests})
    set_property(TEST ${t} APPEND PROPERTY FIXTURES_REQUIRED ps_sanitizer_reports)
    set_property(TEST ${t} APPEND PROPERTY ENVIRONMENT
      "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:log_path=${PS_SAN_REPORTS}/asan"
      "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:log_path=${PS_SAN_REPORTS}/ubsan"
      "PS_SANITIZED=1")
  endforeach()
endif()
