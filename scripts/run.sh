#!/usr/bin/env bash
# Starts the shading-preview service on its embedded defaults: built-in meshes, the web
# editor, 127.0.0.1:8080, the best GL backend found. Installs and builds what it needs
# first. Extra arguments go to `primshade serve` (see `primshade serve --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j "$(nproc)" --target primshade
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
exec build/primshade serve "$@"
