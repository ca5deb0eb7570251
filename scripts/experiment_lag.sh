#!/usr/bin/env bash
# Result 2 at a chosen number of trials (docs/results.md, "Result 2 with 100 trials per
# condition"): a policy trained without random drop and one trained with it, deployed in sync,
# async, and async with LATENCIES more frames of tracker lag (truncated history); the no-drop one
# also with the lag filled by holding the last tracked frame. Prints the table and Fisher's exact
# test of each row's SR against the no-drop policy in sync, then the pairs at equal lag.
# Usage: bash scripts/experiment_lag.sh NODROP_BUNDLE DROP_BUNDLE TASK OUT
#   env: TRIALS (100), LATENCIES ("4 8"), HOLD_LATENCIES ("8 16"), HISTPOL (build/bin/histpol),
#        EXTRA ("NAME=BUNDLE ..."): more policies deployed like the drop-trained one
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 4 ] || { echo "usage: $0 NODROP_BUNDLE DROP_BUNDLE TASK OUT" >&2; exit 2; }
nodrop=$1 drop=$2 task=$3 out=$4
trials=${TRIALS:-100}
histpol=${HISTPOL:-build/bin/histpol}
mkdir -p "$out"
run() {  # name bundle flags...
  local name=$1 bundle=$2
  shift 2
  [ -f "$out/$name.json" ] || "$histpol" deploy "$bundle" --robot "sim:$task" --trials "$trials" "$@" \
    --label "$name" --report "$out/$name.json" --quiet > /dev/null
}
declare -A bundles=([nodrop]=$nodrop [drop]=$drop)
names=(nodrop drop)
for e in ${EXTRA:-}; do
  [[ $e == *=* ]] || { echo "EXTRA entry '$e' is not NAME=BUNDLE" >&2; exit 2; }
  bundles[${e%%=*}]=${e#*=}
  names+=("${e%%=*}")
done
for p in "${names[@]}"; do
  bundle=${bundles[$p]}
  run "${p}_sync" "$bundle" --tracking sync
  run "${p}_async" "$bundle" --tracking async
  for l in ${LATENCIES:-4 8}; do run "${p}_async$l" "$bundle" --tracking async --track-latency "$l"; done
done
for l in ${HOLD_LATENCIES:-8 16}; do run "nodrop_hold_async$l" "$nodrop" --tracking async --track-latency "$l" --lag-fill hold; done
reports=("$out/nodrop_sync.json")
for f in "$out"/*.json; do [ "$f" = "$out/nodrop_sync.json" ] || reports+=("$f"); done
"$histpol" deploy --compare "${reports[@]}" | tee "$out/table.txt"
echo "== at equal lag: each against no drop" | tee -a "$out/table.txt"
for p in "${names[@]:1}"; do
  for c in sync async $(for l in ${LATENCIES:-4 8}; do echo async$l; done); do
    "$histpol" deploy --compare "$out/nodrop_$c.json" "$out/${p}_$c.json" | tail -1 | tee -a "$out/table.txt"
  done
done
