#!/usr/bin/env bash
# The policy experiment of docs/results.md (issue 6): per task, 50 expert demonstrations ->
# ingest -> 3D tracks (+ oracle tracks of the same query points) -> datasets -> train HistACT,
# ACT, HistACT without random drop and HistACT on oracle tracks (and, on request, HistDP / DP on
# images and HistRISE / RISE on point clouds) -> export -> 20 closed-loop trials each on seeds
# disjoint from the training seeds.
#   Result 1: HistACT vs ACT (synchronous tracking): decision accuracy with and without history;
#             HistACT on oracle tracks bounds what a perfect tracker would give.
#   Result 2: asynchronous tracking with and without random-drop augmentation (paper Table III),
#             also with LATENCY more frames of lag, truncated or held (track.lag_fill).
# Usage: bash scripts/experiment_policies.sh [OUT]
#   env: TASKS, DEMOS (50), STEPS (8000), DIFFUSION_STEPS (the diffusion policies' steps, default
#        STEPS; they need more: docs/results.md trains HistDP and DP for 20000), TRIALS (20),
#        LR (5e-4), SHIFT (image_shift_px, 4),
#        FIT (histpol dataset --fit-workspace margin in m, 0.05; empty: the fixed RISE box),
#        SE3 (history-aware policies: se3_augment's xy shift in m, no rotation; default 0: off),
#        WARP (1: with SE3, warp the image with the shift, train.se3_warp_image; default 0),
#        START (history-aware policies: train.start_fraction, the share of each batch drawn from
#        the episodes' first horizon samples; default 0: off),
#        THREADS (1 per training; PARALLEL trainings run at once, default 2), POLICIES
#        (default "act hist_act hist_act_nodrop hist_act_oracle"; also "dp hist_dp rise hist_rise
#        hist_rise_nodrop", the diffusion policies, trained without random drop except
#        hist_rise), CLOUD_VOXEL (the cloud dataset's voxel in m, default 0.01), LATENCY (extra tracker lag in
#        frames for the slow-tracker rows of Result 2, default 8), IMAGE (cached image size WxH,
#        default 128x96), BATCH (batch size, default 32). The main job's faster recipe
#        (docs/results.md, "The main job") is IMAGE=96x72 BATCH=16.
#        POINTS (tracked points per object, default 5) and SAMPLING (random | farthest, default
#        random) go to histpol track; NO_IMAGE=1 trains the history-aware image policies without
#        the image (policy.use_image false), SHAPE=1 with track.object_shape, and ANCHORS=1 HistACT
#        with policy.act_object_anchors (its positions as offsets from a chosen object; HistACT
#        only, so not with hist_dp in POLICIES). swap_hard's best
#        50-demonstration run (DA 96.5 %): TASKS=swap_hard STEPS=16000 SE3=0.05 START=0.25 NO_IMAGE=1
#        POINTS=10 SAMPLING=farthest ANCHORS=1 SHAPE=1 POLICIES="hist_act hist_act_nodrop"
#        TRIALS=200. add_salt's best (SR 97 %, DA 98.5 %) and three_scoop's (SR 66 %): TASKS=add_salt
#        (or three_scoop) START=0.25 SE3=0.03 ANCHORS=1 SHAPE=1 POLICIES="hist_act_nodrop"
#        TRIALS=100. REGRASP (sim record
#        --regrasp-probability: the share of the expert's picks that first miss beside the object,
#        then open and take it; default 0). SLIP (sim record --slip-probability: the share of
#        closings that squeeze the object out of the fingers, which the expert then takes again;
#        default 0). Demonstrations that failed their task are left out (dataset --successful-only).
# Reports land in OUT/<task>/reports/*.json; the tables are printed and written to OUT/tables.txt,
# training wall times to OUT/<task>/train_times.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/experiment}
tasks=${TASKS:-"add_salt three_scoop swap_hard guess_hard"}
demos=${DEMOS:-50}
steps=${STEPS:-8000}
diffusion_steps=${DIFFUSION_STEPS:-$steps}
trials=${TRIALS:-20}
lr=${LR:-5e-4}
shift_px=${SHIFT:-4}
se3=${SE3:-0}
warp=$([ "${WARP:-0}" = 1 ] && echo true || echo false)
start_fraction=${START:-0}
threads=${THREADS:-1}
parallel=${PARALLEL:-2}
policies=${POLICIES:-"act hist_act hist_act_nodrop hist_act_oracle"}
latency=${LATENCY:-8}
image=${IMAGE:-128x96}
batch=${BATCH:-32}
points=${POINTS:-5}
sampling=${SAMPLING:-random}
regrasp=${REGRASP:-0}
slip=${SLIP:-0}
policy_keys=()
[ "${NO_IMAGE:-0}" = 1 ] && policy_keys+=('"use_image": false')
[ "${SHAPE:-0}" = 1 ] && policy_keys+=('"track": {"object_shape": true}')
if [ "${ANCHORS:-0}" = 1 ]; then
  case " ${POLICIES:-} " in *" hist_dp "*) echo "ANCHORS=1 applies to HistACT only: leave hist_dp out of POLICIES" >&2; exit 2 ;; esac
  policy_keys+=('"act_object_anchors": true')
fi
# The history-aware image policies' "policy" block (empty without NO_IMAGE, SHAPE and ANCHORS).
hist_policy=$(IFS=,; [ ${#policy_keys[@]} -gt 0 ] && printf '"policy": {%s}, ' "${policy_keys[*]}" || true)
image_flags="--image-width ${image%x*} --image-height ${image#*x}"
fit_m=${FIT-0.05}
fit=${fit_m:+--fit-workspace $fit_m}
cloud_voxel=${CLOUD_VOXEL:-0.01}
histpol=build/bin/histpol
[ -x "$histpol" ] || bash scripts/build.sh
mkdir -p "$out"
: > "$out/tables.txt"
for task in $tasks; do
  d="$out/$task"
  mkdir -p "$d/reports"
  echo "== $task: $demos demonstrations"
  if [ ! -f "$d/ds/dataset.json" ]; then
    rm -rf "$d/rec" "$d/store"
    "$histpol" sim record --task "$task" --episodes "$demos" --seed 0 --depth-noise --regrasp-probability "$regrasp" --slip-probability "$slip" --out "$d/rec" --quiet
    "$histpol" ingest "$d/rec" --out "$d/store" --quiet
    "$histpol" track "$d/store" -K "$points" --sampling "$sampling" --quiet
    "$histpol" dataset "$d/store" --out "$d/ds" --val-frac 0.1 --successful-only $fit $image_flags --quiet
  fi
  if [ ! -f "$d/ds_oracle/dataset.json" ]; then
    "$histpol" track-eval "$d/store" --write-oracle oracle
    "$histpol" dataset "$d/store" --out "$d/ds_oracle" --tracks oracle --val-frac 0.1 --successful-only $fit $image_flags --quiet
  fi
  # FIT fits the action box for clouds too; the clouds stay cropped to the fixed workspace box.
  if [[ " $policies " == *rise* ]] && [ ! -f "$d/ds_cloud/dataset.json" ]; then
    "$histpol" dataset "$d/store" --out "$d/ds_cloud" --obs cloud --voxel-m "$cloud_voxel" --val-frac 0.1 --successful-only $fit --quiet
  fi
  "$histpol" track-eval "$d/store" --json > "$d/track_eval_3d.json"
  # ACT: no tracks, so no SE(3) augmentation (its image cannot move with the actions). The
  # history-aware policies shift tracks, proprioception and actions together in xy, so they take
  # positions from the object tokens (docs/policies.md, "Augmentation").
  printf '{"train": {"lr": %s, "image_shift_px": %s, "batch_size": %s}}\n' "$lr" "$shift_px" "$batch" > "$d/train_config_act.json"
  hist_extra=
  [ "$se3" != 0 ] && hist_extra+=$(printf ', "se3_augment": true, "se3_max_shift_m": %s, "se3_max_yaw_deg": 0, "se3_warp_image": %s' "$se3" "$warp")
  [ "$start_fraction" != 0 ] && hist_extra+=$(printf ', "start_fraction": %s' "$start_fraction")
  printf '{%s"train": {"lr": %s, "image_shift_px": %s, "batch_size": %s%s}}\n' "$hist_policy" "$lr" "$shift_px" "$batch" "$hist_extra" \
    > "$d/train_config.json"
  printf '{"train": {"lr": %s, "batch_size": %s}}\n' "$lr" "$batch" > "$d/train_config_cloud.json"
  train() {  # name, dataset, config, extra flags...
    local name=$1 ds=$2 config=$3 steps=$steps; shift 3
    case $name in *dp|*rise*) steps=$diffusion_steps ;; esac
    if [ ! -f "$d/bundle_$name/bundle.json" ]; then
      if [ -f "$d/run_$name/checkpoint.safetensors" ]; then resume=--resume; else resume=; fi
      /usr/bin/time -o "$d/time_$name.txt" -f "$name train wall %e s" "$histpol" train "$d/$ds" --out "$d/run_$name" \
        --steps "$steps" --threads "$threads" --config "$d/$config" $resume "$@" --quiet
      "$histpol" export "$d/run_$name" --out "$d/bundle_$name"
    fi
  }
  running=0
  for name in $policies; do
    case $name in
      act) train act ds train_config_act.json --policy act & ;;
      hist_act) train hist_act ds train_config.json --policy hist-act & ;;
      hist_act_nodrop) train hist_act_nodrop ds train_config.json --policy hist-act --no-drop & ;;
      hist_act_oracle) train hist_act_oracle ds_oracle train_config.json --policy hist-act & ;;
      dp) train dp ds train_config_act.json --policy dp & ;;
      hist_dp) train hist_dp ds train_config.json --policy hist-dp --no-drop & ;;
      rise) train rise ds_cloud train_config_cloud.json --policy rise & ;;
      hist_rise) train hist_rise ds_cloud train_config_cloud.json --policy hist-rise & ;;
      hist_rise_nodrop) train hist_rise_nodrop ds_cloud train_config_cloud.json --policy hist-rise --no-drop & ;;
      *) echo "unknown policy $name" >&2; exit 2 ;;
    esac
    running=$((running + 1))
    if [ "$running" -ge "$parallel" ]; then wait -n; running=$((running - 1)); fi
  done
  wait
  cat "$d"/time_*.txt > "$d/train_times.txt" 2>/dev/null || true
  # Open-loop errors on the held-out episodes (mm / deg), next to the closed-loop trials.
  for name in $policies; do
    ds=ds; [ "$name" = hist_act_oracle ] && ds=ds_oracle
    [[ "$name" == *rise* ]] && ds=ds_cloud
    [ -f "$d/bundle_$name/bundle.json" ] && "$histpol" evaluate "$d/bundle_$name" --dataset "$d/$ds" --quiet --json \
      > "$d/reports/evaluate_$name.json"
  done
  deploy() {  # bundle, tracking, label, extra deploy flags...
    local bundle=$1 tracking=$2 label=$3; shift 3
    [ -f "$d/bundle_$bundle/bundle.json" ] || return 0
    [ -f "$d/reports/$label.json" ] || "$histpol" deploy "$d/bundle_$bundle" --robot "sim:$task" --trials "$trials" \
      --tracking "$tracking" --label "$label" --report "$d/reports/$label.json" --quiet "$@"
  }
  deploy act sync ACT
  deploy hist_act sync HistACT
  deploy hist_act_oracle sync "HistACT-oracle"
  deploy hist_act_nodrop sync "HistACT-no-drop-sync"
  deploy hist_act_nodrop async "HistACT-no-drop-async"
  deploy hist_act async "HistACT-drop-async"
  # A slower tracker (the paper's): LATENCY more frames of lag, with the history truncated (the
  # paper's) or held (track.lag_fill "hold": the same weights, docs/policies.md).
  deploy hist_act_nodrop async "HistACT-no-drop-async+$latency" --track-latency "$latency" --lag-fill truncate
  deploy hist_act async "HistACT-drop-async+$latency" --track-latency "$latency" --lag-fill truncate
  deploy hist_act_nodrop async "HistACT-no-drop-hold-async+$latency" --track-latency "$latency" --lag-fill hold
  deploy dp sync DP
  deploy hist_dp sync HistDP
  deploy rise sync RISE
  deploy hist_rise_nodrop sync "HistRISE-no-drop-sync"
  deploy hist_rise sync "HistRISE-drop-sync"
  deploy hist_rise_nodrop async "HistRISE-no-drop-async+$latency" --track-latency "$latency" --lag-fill truncate
  deploy hist_rise async "HistRISE-drop-async+$latency" --track-latency "$latency" --lag-fill truncate
  reports() { for r in "$@"; do [ -f "$d/reports/$r.json" ] && echo "$d/reports/$r.json"; done; return 0; }
  table() {  # title, report labels... (skipped when none of them ran)
    local title=$1 found; shift
    found=$(reports "$@")
    # shellcheck disable=SC2086
    if [ -n "$found" ]; then echo "### $task: $title"; "$histpol" deploy --compare $found; fi
  }
  {
    table "Result 1 (synchronous tracking)" ACT HistACT HistACT-oracle
    # HistACT is the drop-trained policy in sync, so it heads the drop rows here too.
    table "Result 2 (tracking lag and random drop)" HistACT-no-drop-sync HistACT HistACT-no-drop-async HistACT-drop-async \
      "HistACT-no-drop-async+$latency" "HistACT-drop-async+$latency" "HistACT-no-drop-hold-async+$latency"
    table "Result 1, image diffusion policies" DP HistDP
    table "Results 1 and 2, point-cloud policies" RISE HistRISE-no-drop-sync HistRISE-drop-sync \
      "HistRISE-no-drop-async+$latency" "HistRISE-drop-async+$latency"
    cat "$d/train_times.txt"
  } | tee -a "$out/tables.txt"
done
echo "experiment done: $out/tables.txt"
