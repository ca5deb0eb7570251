#!/usr/bin/env bash
# Ingest throughput at 640x480 RGB-D (RISE layout, real TUM frames), --jobs 1 vs --jobs 2,
# median of 5 runs each, plus the colour-encoding comparison. Prints markdown for
# docs/benchmarks.md. Usage: bash scripts/bench_ingest.sh [EPISODES] [FRAMES_PER_EPISODE]
set -euo pipefail
cd "$(dirname "$0")/.."
episodes=${1:-3}
frames=${2:-200}
bash scripts/build.sh >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
build/bench/make_ingest_source "$work/src" "$episodes" "$frames" >/dev/null
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load before: $(cut -d' ' -f1 /proc/loadavg)"
echo "Source: $episodes episodes x $frames frames, 640x480 colour PNG + 16-bit depth PNG, $(du -sh "$work/src" | cut -f1)"
echo
echo "| jobs | median frames/s | runs (frames/s) |"
echo "|---|---|---|"
declare -A result
for jobs in 1 2; do
  runs=()
  for run in 1 2 3 4 5; do
    rm -rf "$work/store"
    fps=$(build/bin/histpol ingest "$work/src" --out "$work/store" --jobs "$jobs" --quiet --json |
          sed -n 's/.*"frames_per_s": \([0-9.]*\).*/\1/p')
    runs+=("$(printf '%.0f' "$fps")")
  done
  result[$jobs]=$(printf '%s\n' "${runs[@]}" | median)
  echo "| $jobs | ${result[$jobs]} | ${runs[*]} |"
done
echo
echo "Speed-up of --jobs 2 over --jobs 1: $(awk -v a="${result[2]}" -v b="${result[1]}" 'BEGIN {printf "%.2fx", a / b}')"
echo
build/bench/bench_color_encoding 90 2>/dev/null
