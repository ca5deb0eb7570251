#!/usr/bin/env bash
# README command 1: installs, builds and runs the main job end to end on the embedded default.
# Today that is ingest -> validate -> inspect on sample_data/; it grows as stages land.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
out=${HISTPOL_OUT:-out/main-job}
rm -rf "$out"
mkdir -p "$out"
histpol=build/bin/histpol
"$histpol" ingest sample_data/rise --out "$out/store"
"$histpol" validate "$out/store"
"$histpol" inspect "$out/store" --sheet "$out/contact_sheet.png"
echo "main job done: store in $out/store, contact sheet in $out/contact_sheet.png"
