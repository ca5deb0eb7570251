#!/usr/bin/env bash
# Configures and builds histpol (Release) into ./build. Used by the README commands and CI.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build build -j "$jobs"
