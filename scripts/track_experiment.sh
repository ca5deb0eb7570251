#!/usr/bin/env bash
# Tracker accuracy on the seven simulated tasks (default depth noise), 3D tracker vs the 2D
# ablation, scored against ground truth. Writes docs/results-tracking.json and prints the
# markdown table for docs/results.md.
#   bash scripts/track_experiment.sh [EPISODES_PER_TASK] [WORK_DIR]
# HISTPOL_BUILD_DIR=DIR uses (and only builds the histpol target of) an existing build directory.
# An existing WORK_DIR keeps its recordings and stores; every run re-tracks them (--force).
set -euo pipefail
cd "$(dirname "$0")/.."
episodes=${1:-3}
work=${2:-$(mktemp -d)}
build_dir=${HISTPOL_BUILD_DIR:-build}
if [ "$build_dir" = build ]; then bash scripts/build.sh >/dev/null; else cmake --build "$build_dir" --target histpol >/dev/null; fi
mkdir -p "$work"
cp "$build_dir/bin/histpol" "$work/histpol"  # a private copy: rebuilding the tree mid-run cannot disturb it
histpol=$work/histpol
tasks="add_salt one_move three_scoop swap_easy swap_hard guess_easy guess_hard"
for task in $tasks; do
  if [ ! -d "$work/store_$task" ]; then
    "$histpol" sim record --task "$task" --episodes "$episodes" --seed 5000 --depth-noise --threads 2 --out "$work/rec_$task" --quiet >/dev/null
    "$histpol" ingest "$work/rec_$task" --out "$work/store_$task" --quiet >/dev/null
  fi
  for tracker in 3d 2d; do
    "$histpol" track "$work/store_$task" --tracker "$tracker" --force --quiet --json > "$work/track_${task}_$tracker.json"
    "$histpol" track-eval "$work/store_$task" --variant "$tracker" --json > "$work/eval_${task}_$tracker.json"
  done
done
/usr/bin/env python3 - "$work" "$episodes" $tasks <<'PY' 2>/dev/null || awk 'BEGIN{print "(python3 missing: raw JSON in '"$work"')"}'
import json, sys
work, episodes, tasks = sys.argv[1], sys.argv[2], sys.argv[3:]
rows, dump = [], {}
for t in tasks:
    e3 = json.load(open(f"{work}/eval_{t}_3d.json"))["total"]
    e2 = json.load(open(f"{work}/eval_{t}_2d.json"))["total"]
    s3 = json.load(open(f"{work}/track_{t}_3d.json"))
    objects = json.load(open(f"{work}/eval_{t}_3d.json"))["by_object"]
    dump[t] = {"3d": e3, "2d": e2, "track_3d": s3, "3d_by_object": objects}
    rows.append(f"| {t} | {100*e3['within_2cm']:.1f} | {100*e2['within_2cm']:.1f} | {100*e3['within_1cm']:.1f} | {100*e3['within_4cm']:.1f} | "
                f"{100*e3['APD_3D']:.1f} / {100*e2['APD_3D']:.1f} | {100*e3['OA']:.1f} / {100*e2['OA']:.1f} | {100*e3['AJ_3D']:.1f} / {100*e2['AJ_3D']:.1f} |")
print(f"{episodes} episodes per task, 640x480, default depth noise.\n")
print("| task | 3D <2 cm % | 2D <2 cm % | 3D <1 cm % | 3D <4 cm % | APD_3D 3D / 2D | OA 3D / 2D | 3D-AJ 3D / 2D |")
print("|---|---|---|---|---|---|---|---|")
print("\n".join(rows))
json.dump(dump, open("docs/results-tracking.json", "w"), indent=2)
PY
