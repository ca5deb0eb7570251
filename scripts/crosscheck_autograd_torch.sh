#!/usr/bin/env bash
# Cross-checks histpol's autograd against PyTorch (docs/autograd_torch_crosscheck.md): the same
# small modules, weights (via safetensors) and inputs on both sides; outputs and gradients
# compared in float64 and float32. Benchmark-style, not part of ctest: PyTorch (Debian's
# python3-torch) is never a dependency of histpol or of its tests.
#
#   scripts/crosscheck_autograd_torch.sh                # build/ tree
#   BUILD_DIR=build-ag scripts/crosscheck_autograd_torch.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
TORCH_PYTHON=${TORCH_PYTHON:-/usr/bin/python3}
if [[ ! -f "$BUILD_DIR/build.ninja" ]]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
ninja -C "$BUILD_DIR" -j2 autograd_torch_crosscheck >/dev/null
BIN=$(find "$BUILD_DIR" -name autograd_torch_crosscheck -type f -perm -u+x | head -1)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "# $(date -u +%FT%TZ), histpol $(git rev-parse --short HEAD)"
status=0
for dtype in f64 f32; do
  tol=1e-9
  [[ $dtype == f32 ]] && tol=1e-5
  "$BIN" "$tmp/$dtype" "$dtype" >/dev/null
  echo
  echo "## $dtype"
  echo
  "$TORCH_PYTHON" scripts/crosscheck_autograd_torch.py "$tmp/$dtype" --tol "$tol" || status=1
done
exit $status
