#!/usr/bin/env bash
# Times `histpol sim record` for 50 episodes of each task (docs/benchmarks.md, "Recording 50
# episodes"). Usage: tests/benchmarks/sim/bench_record.sh [BUILD_DIR] [TASK...]
set -euo pipefail
build=${1:-build}
shift || true
tasks=("$@")
[ ${#tasks[@]} -eq 0 ] && tasks=(one_move add_salt swap_easy guess_easy guess_hard swap_hard three_scoop)
out=$(mktemp -d /tmp/histpol_bench_record.XXXXXX)
trap 'rm -rf "$out"' EXIT
printf "%-12s %8s %9s %9s %12s\n" task frames wall_s cpu_s cpu_ms/frame
for t in "${tasks[@]}"; do
  log="$out/$t.log"
  /usr/bin/time -f "%e %U %S" -o "$out/$t.time" "$build/bin/histpol" sim record --task "$t" --episodes 50 \
    --seed 0 --out "$out/$t" --quiet --json > "$log"
  frames=$(grep '"frames"' "$log" | tr -dc '0-9')
  read -r wall user sys < "$out/$t.time"
  awk -v t="$t" -v f="$frames" -v w="$wall" -v u="$user" -v s="$sys" \
    'BEGIN { printf "%-12s %8d %9.1f %9.1f %12.1f\n", t, f, w, u + s, 1000 * (u + s) / f }'
  rm -rf "${out:?}/$t"
done
