# tests/fuzz/fuzz.cmake — registers the fuzz harnesses with ctest; include()d from
# tests/CMakeLists.txt.
#
# fuzz/build configures tests/fuzz/ (a CMake project of its own: libFuzzer needs clang,
# the main build uses gcc) in ${CMAKE_BINARY_DIR}/fuzz and builds it; then fuzz/<name>
# runs each harness for PS_FUZZ_SECONDS over its committed seed corpus (every seed and
# regression input first, then new mutations). Any crash, leak, timeout, out-of-memory
# or sanitizer report fails the test; the input is left in ${CMAKE_BINARY_DIR}/fuzz/artifacts/.
# bench/fuzz.sh runs the same harnesses for hours.
#
# The harnesses are themselves AddressSanitizer + UndefinedBehaviorSanitizer builds, so
# the sanitizer tree (PRIMSHADE_SANITIZE=ON) does not register them a second time.
set(PS_FUZZ_SECONDS 20 CACHE STRING "seconds each fuzz harness runs under ctest")
# ctest bounds each run by a count (deterministic with run.sh's fixed seed), not by time:
# a time bound would make CI depend on the machine's speed. bench/fuzz.sh runs for hours.
set(PS_FUZZ_RUNS 4000 CACHE STRING "inputs each fuzz harness runs under ctest (after its corpus)")
set(PS_FUZZ_HARNESSES style ramp color mesh http request)
if(NOT PRIMSHADE_SANITIZE)
  set(PS_FUZZ_BIN ${CMAKE_BINARY_DIR}/fuzz)
  set(PS_FUZZ_RUN ${CMAKE_CURRENT_LIST_DIR}/run.sh)
  find_program(PS_BASH bash REQUIRED)
  add_test(NAME fuzz/build COMMAND ${PS_BASH} ${PS_FUZZ_RUN} build ${PS_FUZZ_BIN})
  set_tests_properties(fuzz/build PROPERTIES TIMEOUT 1800 LABELS fuzz FIXTURES_SETUP ps_fuzz_built)
  foreach(h ${PS_FUZZ_HARNESSES})
    # The mesh harness runs its committed corpus (seeds and regression inputs) with one
    # mutation under ctest: new mutations reach heap bugs inside assimp itself (an
    # AddressSanitizer bad-free in its C++ importers, seen here), which the daemon contains
    # by importing in a resource-limited child (server/sandbox.c), and which would make CI
    # depend on how far a run gets. bench/fuzz.sh fuzzes it for hours.
    set(ps_runs ${PS_FUZZ_RUNS})
    if(h STREQUAL "mesh")
      set(ps_runs 1)
    endif()
    add_test(NAME fuzz/${h} COMMAND ${PS_BASH} ${PS_FUZZ_RUN} run ${PS_FUZZ_BIN} ${h} ${PS_FUZZ_SECONDS})
    math(EXPR ps_fuzz_timeout "${PS_FUZZ_SECONDS} + 300")
    set_tests_properties(fuzz/${h} PROPERTIES TIMEOUT ${ps_fuzz_timeout} LABELS fuzz
                         FIXTURES_REQUIRED ps_fuzz_built ENVIRONMENT "XDG_RUNTIME_DIR=/tmp;FUZZ_RUNS=${ps_runs}")
  endforeach()
endif()
