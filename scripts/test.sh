#!/usr/bin/env bash
# The whole test suite: installs what it needs (scripts/setup.sh), builds, and runs
# every tier under ctest; then, with --sanitize or in CI (CI=true), builds a second tree
# with AddressSanitizer + UndefinedBehaviorSanitizer and runs the suite again there.
# Warnings are errors. Usage: scripts/test.sh [--sanitize|--no-sanitize] [ctest args...]
set -euo pipefail
cd "$(dirname "$0")/.."

sanitize=${CI:-false}
args=()
for a in "$@"; do
  case "$a" in
    --sanitize) sanitize=true ;;
    --no-sanitize) sanitize=false ;;
    *) args+=("$a") ;;
  esac
done

bash scripts/setup.sh
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}

run_tree() {  # run_tree DIR [cmake options...]
  local dir=$1; shift
  cmake -S . -B "$dir" -DPRIMSHADE_WERROR=ON "$@" >/dev/null
  cmake --build "$dir" -j "$(nproc)"
  ctest --test-dir "$dir" --output-on-failure --timeout 900 "${args[@]}"
}

echo "== build and test (RelWithDebInfo)"
run_tree build
if [ "$sanitize" = true ]; then
  echo "== build and test under AddressSanitizer + UndefinedBehaviorSanitizer"
  run_tree build-asan -DPRIMSHADE_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug
fi
