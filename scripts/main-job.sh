#!/usr/bin/env bash
# README command 1: installs, builds and runs the main job end to end on the embedded default,
# the built-in simulator, on one memory task (guess_easy: a simulated human hides a toy in one of
# two identical boxes before the robot starts; only the pre-loaded history tells which):
# record expert demonstrations -> ingest -> validate -> inspect -> track objects in 3D -> score
# the tracks against ground truth -> build the track dataset -> train HistACT and ACT -> export
# both -> deploy both closed-loop on unseen seeds -> print the comparison table (paper Table I
# layout). Plus ingest of the committed real-format RISE sample.
# Env: HISTPOL_OUT (out/main-job), HISTPOL_TASK (guess_easy), HISTPOL_DEMOS (20),
#      HISTPOL_STEPS (600), HISTPOL_TRIALS (10).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
out=${HISTPOL_OUT:-out/main-job}
task=${HISTPOL_TASK:-guess_easy}
demos=${HISTPOL_DEMOS:-20}
steps=${HISTPOL_STEPS:-600}
trials=${HISTPOL_TRIALS:-10}
rm -rf "$out"
mkdir -p "$out"
histpol=build/bin/histpol
start=$(date +%s)
echo "== 1. record $demos expert demonstrations of $task in the simulator (RISE layout + ground truth)"
"$histpol" sim record --task "$task" --episodes "$demos" --seed 0 --depth-noise --out "$out/recording"
echo "== 2. ingest, validate, inspect"
"$histpol" ingest "$out/recording" --out "$out/store"
"$histpol" validate "$out/store" --quiet
"$histpol" inspect "$out/store" --sheet "$out/contact_sheet.png" | tail -1
echo "== 3. track the task objects in 3D and score the tracks against ground truth"
"$histpol" track "$out/store" --render
"$histpol" track-eval "$out/store" --variant 3d
echo "== 4. build the track dataset (cached observations, track histories, action chunks)"
"$histpol" dataset "$out/store" --out "$out/dataset" --val-frac 0.1
echo "== 5. train HistACT (with point-track history) and ACT (without)"
"$histpol" train "$out/dataset" --policy hist-act --steps "$steps" --out "$out/run_hist_act"
"$histpol" train "$out/dataset" --policy act --steps "$steps" --out "$out/run_act"
echo "== 6. export both as self-contained bundles"
"$histpol" export "$out/run_hist_act" --out "$out/bundle_hist_act"
"$histpol" export "$out/run_act" --out "$out/bundle_act"
echo "== 7. deploy both closed-loop on $trials unseen layouts (asynchronous tracking)"
"$histpol" deploy "$out/bundle_act" --robot "sim:$task" --trials "$trials" --tracking async --label ACT \
  --report "$out/report_act.json" --quiet
"$histpol" deploy "$out/bundle_hist_act" --robot "sim:$task" --trials "$trials" --tracking async --label HistACT \
  --report "$out/report_hist_act.json" --quiet
echo "== 8. the committed real-format sample (RISE layout, real Kinect frame, real numpy pickles)"
"$histpol" ingest sample_data/rise --out "$out/sample_store" --quiet
"$histpol" validate "$out/sample_store" --quiet
echo "== results: $task, $demos demonstrations, $steps training steps, $trials trials ($(( $(date +%s) - start )) s)"
"$histpol" deploy --compare "$out/report_act.json" "$out/report_hist_act.json"
echo "main job done: $out (contact_sheet.png, store/episodes/*/tracks_3d.png, run_*/loss_curve.png, report_*.json)"
