# tests/leaks/leaks.cmake — registers tests/leaks/test_*.py (valgrind memcheck over the CLI
# and the daemon) with ctest; include()d from tests/CMakeLists.txt after PS_TEST_ENV and
# PYTHON3_SYSTEM are set.
#
# Only in the plain tree: valgrind cannot run an AddressSanitizer binary, and the
# sanitizer tree (PRIMSHADE_SANITIZE=ON) checks memory errors itself. Valgrind is slow,
# hence the long timeout (about 3 minutes on 2 cores).
if(NOT PRIMSHADE_SANITIZE)
  find_program(PS_VALGRIND valgrind REQUIRED)
  # preloaded by test_leaks.py where CPUID does not report RDTSCP (no_rdtscp.c says why)
  add_library(ps_no_rdtscp SHARED ${CMAKE_CURRENT_LIST_DIR}/no_rdtscp.c)
  target_compile_options(ps_no_rdtscp PRIVATE ${PS_C_WARNINGS})
  file(GLOB ps_leak_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_LIST_DIR}/test_*.py)
  foreach(src ${ps_leak_tests})
    get_filename_component(name ${src} NAME_WE)
    add_test(NAME leaks/${name} COMMAND ${PYTHON3_SYSTEM} -u ${src})
    set_tests_properties(leaks/${name} PROPERTIES
      ENVIRONMENT "${PS_TEST_ENV};PS_NO_RDTSCP=$<TARGET_FILE:ps_no_rdtscp>" TIMEOUT 1800 LABELS leaks)
  endforeach()
endif()
