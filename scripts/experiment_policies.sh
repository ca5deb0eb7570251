#!/usr/bin/env bash
# The policy experiment of docs/results.md (issue 6): per task, 50 expert demonstrations ->
# ingest -> 3D tracks -> dataset -> train HistACT, ACT and HistACT without random drop -> export
# -> 20 closed-loop trials each on seeds disjoint from the training seeds.
#   Result 1: HistACT vs ACT (synchronous tracking): decision accuracy with and without history.
#   Result 2: asynchronous tracking with and without random-drop augmentation (paper Table III).
# Usage: bash scripts/experiment_policies.sh [OUT]   (env: TASKS, DEMOS, STEPS, TRIALS)
# Reports land in OUT/<task>/reports/*.json; the tables are printed and written to OUT/tables.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/experiment}
tasks=${TASKS:-"add_salt three_scoop swap_hard guess_hard"}
demos=${DEMOS:-50}
steps=${STEPS:-2000}
trials=${TRIALS:-20}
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
    "$histpol" sim record --task "$task" --episodes "$demos" --seed 0 --depth-noise --out "$d/rec" --quiet
    "$histpol" ingest "$d/rec" --out "$d/store" --quiet
    "$histpol" track "$d/store" --quiet
    "$histpol" dataset "$d/store" --out "$d/ds" --val-frac 0.1 --quiet
  fi
  train() {  # name, extra flags...
    local name=$1; shift
    if [ ! -f "$d/bundle_$name/bundle.json" ]; then
      if [ -f "$d/run_$name/checkpoint.safetensors" ]; then resume=--resume; else resume=; fi
      /usr/bin/time -f "$name train wall %e s" "$histpol" train "$d/ds" --out "$d/run_$name" --steps "$steps" $resume "$@" --quiet
      "$histpol" export "$d/run_$name" --out "$d/bundle_$name"
    fi
  }
  train hist_act --policy hist-act
  train act --policy act
  train hist_act_nodrop --policy hist-act --no-drop
  deploy() {  # bundle, tracking, label
    [ -f "$d/reports/$3.json" ] || "$histpol" deploy "$d/bundle_$1" --robot "sim:$task" --trials "$trials" \
      --tracking "$2" --label "$3" --report "$d/reports/$3.json" --quiet
  }
  deploy act sync ACT
  deploy hist_act sync HistACT
  deploy hist_act_nodrop sync "HistACT-no-drop-sync"
  deploy hist_act_nodrop async "HistACT-no-drop-async"
  deploy hist_act async "HistACT-drop-async"
  {
    echo "### $task: Result 1 (synchronous tracking)"
    "$histpol" deploy --compare "$d/reports/ACT.json" "$d/reports/HistACT.json"
    echo "### $task: Result 2 (tracking lag and random drop)"
    "$histpol" deploy --compare "$d/reports/HistACT-no-drop-sync.json" "$d/reports/HistACT-no-drop-async.json" \
      "$d/reports/HistACT-drop-async.json"
  } | tee -a "$out/tables.txt"
done
echo "experiment done: $out/tables.txt"
