#!/usr/bin/env bash
# README command 1: installs, builds and runs the main job end to end on the embedded default,
# the built-in simulator. Today that is: record expert demonstrations of a memory task (with the
# pre-loaded human-hand phase) -> ingest -> validate -> inspect -> track objects in 3D -> score
# the tracks against ground truth -> build the track dataset; plus ingest of the committed RISE
# sample. It grows as the
# dataset, training and deploy stages land.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
out=${HISTPOL_OUT:-out/main-job}
task=${HISTPOL_TASK:-guess_easy}
rm -rf "$out"
mkdir -p "$out"
histpol=build/bin/histpol
echo "== 1. record $task in the simulator (RISE layout + ground truth)"
"$histpol" sim record --task "$task" --episodes 2 --seed 0 --depth-noise --out "$out/recording"
echo "== 2. ingest, validate, inspect"
"$histpol" ingest "$out/recording" --out "$out/store"
"$histpol" validate "$out/store" --quiet
"$histpol" inspect "$out/store" --sheet "$out/contact_sheet.png"
echo "== 3. track task objects in 3D (and the 2D ablation), score against ground truth"
"$histpol" track "$out/store" --render
"$histpol" track "$out/store" --tracker 2d
"$histpol" track-eval "$out/store" --variant 3d
"$histpol" track-eval "$out/store" --variant 2d
echo "== 4. build the track dataset (cached observations, track histories, action chunks)"
"$histpol" dataset "$out/store" --out "$out/dataset" --val-frac 0.5
echo "== 5. the committed real-format sample (RISE layout, real Kinect frame, real numpy pickles)"
"$histpol" ingest sample_data/rise --out "$out/sample_store" --quiet
"$histpol" validate "$out/sample_store" --quiet
echo "main job done: $out (contact_sheet.png, store/episodes/*/tracks_3d.png)"
