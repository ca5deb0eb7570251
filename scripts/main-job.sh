#!/usr/bin/env bash
# README command 1: installs, builds and runs the main job end to end on the embedded default,
# the built-in simulator, on one memory task (add_salt: pour salt exactly once; the scene after
# the pour looks like the scene before it, so only the history tells whether to start or stop):
# record expert demonstrations -> ingest -> validate -> inspect -> track objects in 3D -> score
# the tracks against ground truth -> build the track dataset -> train HistACT and ACT (at once,
# one core each) -> export both -> deploy both closed-loop on unseen seeds with asynchronous
# tracking -> print the comparison table (paper Table I layout). Plus ingest of the committed
# real-format RISE sample.
# The recipe (docs/results.md, "The main job"): 96x72 images, no random drop, batch 16, lr 5e-4,
# 4-px image shifts, start_fraction 0.25, and for HistACT a 3 cm SE(3) shift, object anchors and
# the object shape feature; HistACT is deployed
# with the "hold" lag fill, which keeps the history's clock while the asynchronous tracker lags
# (docs/policies.md, "Tracker lag").
# Env: HISTPOL_OUT (out/main-job), HISTPOL_TASK (add_salt), HISTPOL_DEMOS (50),
#      HISTPOL_STEPS (8000), HISTPOL_TRIALS (20).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
out=${HISTPOL_OUT:-out/main-job}
task=${HISTPOL_TASK:-add_salt}
demos=${HISTPOL_DEMOS:-50}
steps=${HISTPOL_STEPS:-8000}
trials=${HISTPOL_TRIALS:-20}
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
"$histpol" dataset "$out/store" --out "$out/dataset" --val-frac 0.1 --fit-workspace 0.05 \
  --image-width 96 --image-height 72
# Both draw a quarter of each batch from the reach out of the ready pose (start_fraction). HistACT
# also trains with the 3 cm SE(3) shift; ACT does not, since its image cannot move with the shift.
echo '{"train": {"batch_size": 16, "lr": 5e-4, "image_shift_px": 4, "threads": 1, "start_fraction": 0.25}}' \
  > "$out/train_config_act.json"
# HistACT predicts its positions as offsets from an object it chooses and reads each object's
# current shape (act_object_anchors, track.object_shape: histpol's additions to the paper's
# HistACT, docs/policies.md; with this recipe, over 100 held-out trials: SR 78 -> 98 %).
echo '{"policy": {"act_object_anchors": true, "track": {"object_shape": true}},
  "train": {"batch_size": 16, "lr": 5e-4, "image_shift_px": 4, "threads": 1, "start_fraction": 0.25,
  "se3_augment": true, "se3_max_shift_m": 0.03, "se3_max_yaw_deg": 0}}' > "$out/train_config.json"
echo "== 5. train HistACT (with point-track history) and ACT (without), one core each, $steps steps"
"$histpol" train "$out/dataset" --policy act --no-drop --steps "$steps" --config "$out/train_config_act.json" \
  --out "$out/run_act" --quiet > "$out/train_act.log" 2>&1 &
act_pid=$!
"$histpol" train "$out/dataset" --policy hist-act --no-drop --steps "$steps" --config "$out/train_config.json" \
  --out "$out/run_hist_act"
if ! wait "$act_pid"; then
  echo "ACT training failed; its log:" >&2
  cat "$out/train_act.log" >&2
  exit 1
fi
echo "== 6. export both as self-contained bundles"
"$histpol" export "$out/run_hist_act" --out "$out/bundle_hist_act"
"$histpol" export "$out/run_act" --out "$out/bundle_act"
echo "== 7. deploy both closed-loop on $trials unseen layouts (asynchronous tracking)"
"$histpol" deploy "$out/bundle_act" --robot "sim:$task" --trials "$trials" --tracking async --label ACT \
  --report "$out/report_act.json" --quiet
"$histpol" deploy "$out/bundle_hist_act" --robot "sim:$task" --trials "$trials" --tracking async --lag-fill hold \
  --label HistACT+anchors --report "$out/report_hist_act.json" --quiet
echo "== 8. the committed real-format sample (RISE layout, real Kinect frame, real numpy pickles)"
"$histpol" ingest sample_data/rise --out "$out/sample_store" --quiet
"$histpol" validate "$out/sample_store" --quiet
echo "== results: $task, $demos demonstrations, $steps training steps, $trials trials ($(( $(date +%s) - start )) s)"
"$histpol" deploy --compare "$out/report_act.json" "$out/report_hist_act.json"
echo "main job done: $out (contact_sheet.png, store/episodes/*/tracks_3d.png, run_*/loss_curve.png, report_*.json)"
