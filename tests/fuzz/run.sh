#!/usr/bin/env bash
# Builds and runs the libFuzzer harnesses of tests/fuzz/ (used by ctest through
# tests/fuzz/fuzz.cmake, and by bench/fuzz.sh).
#
#   run.sh build BUILD_DIR                configure (clang) and build the harnesses
#   run.sh run BUILD_DIR HARNESS SECONDS [libFuzzer options...]
#       runs fuzz_HARNESS for SECONDS over its committed seeds (tests/fuzz/corpus/HARNESS,
#       regression inputs included: every one of them is executed first), writing new
#       inputs to BUILD_DIR/work/HARNESS (never into the source tree) and crashes to
#       BUILD_DIR/artifacts/. Exit status non-zero on any crash, leak, timeout, OOM or
#       sanitizer report. Set FUZZ_KEEP_WORK=1 to keep the work corpus between runs.
#
# The limits match the daemon's sandbox (server/config.h): 2.5 GB of RSS, 20 s per input.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cmd=${1:?usage: run.sh build|run BUILD_DIR ...}
bin=${2:?usage: run.sh build|run BUILD_DIR ...}

case "$cmd" in
build)
  cc=$(command -v clang-14 || command -v clang || true)
  cxx=$(command -v clang++-14 || command -v clang++ || true)
  if [ -z "$cc" ] || [ -z "$cxx" ]; then
    echo "run.sh: clang is needed for the fuzz harnesses (scripts/setup.sh installs it)" >&2
    exit 1
  fi
  cmake -S "$here" -B "$bin" -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" >/dev/null
  cmake --build "$bin" -j "${FUZZ_BUILD_JOBS:-2}"
  ;;
run)
  h=${3:?usage: run.sh run BUILD_DIR HARNESS SECONDS}
  secs=${4:?usage: run.sh run BUILD_DIR HARNESS SECONDS}
  shift 4
  exe="$bin/fuzz_$h"
  [ -x "$exe" ] || { echo "run.sh: $exe is not built (run.sh build $bin)" >&2; exit 1; }
  work="$bin/work/$h"
  [ "${FUZZ_KEEP_WORK:-0}" = 1 ] || rm -rf "$work"
  mkdir -p "$work" "$bin/artifacts"
  dict=()
  case "$h" in
    style|ramp) dict=(-dict="$here/style.dict") ;;
    mesh) dict=(-dict="$here/mesh.dict") ;;
    http|request) dict=(-dict="$here/http.dict") ;;
  esac
  export LSAN_OPTIONS="suppressions=$here/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:allocator_may_return_null=1"
  export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
  # A fixed seed by default: the same run every time (ctest), so a short run finds
  # something only when the code or the corpus changed; FUZZ_SEED=0 picks one at random.
  # FUZZ_RUNS bounds the run by a count instead (ctest): with the fixed seed the same
  # inputs every time, whatever the machine's speed, so CI cannot be flaky.
  bound="-max_total_time=$secs"
  [ -n "${FUZZ_RUNS:-}" ] && bound="-runs=$FUZZ_RUNS"
  exec "$exe" -seed="${FUZZ_SEED:-1}" "$bound" -timeout=20 -rss_limit_mb=2560 -print_final_stats=1 \
    -artifact_prefix="$bin/artifacts/$h-" "${dict[@]}" "$@" "$work" "$here/corpus/$h"
  ;;
*)
  echo "run.sh: unknown command $cmd" >&2
  exit 2
  ;;
esac
