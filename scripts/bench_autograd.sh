#!/usr/bin/env bash
# Autograd training-step benchmark (docs/benchmarks.md, "Autograd training step"): histpol's
# C++ engine against PyTorch on the same three shapes, threads and machine. The two run in
# alternation, ROUNDS times, so background load hits both alike; each round reports the median
# of STEPS steps after WARMUP, and the table shows the median over rounds.
#
#   scripts/bench_autograd.sh                 # build/ tree, 2 threads, 5 rounds
#   BUILD_DIR=build-ag ROUNDS=3 THREADS=2 SHAPES=a,b,c scripts/bench_autograd.sh
#   SHAPES=c,c-nchw ...     # c-nchw: the same CNN through the NCHW convolution (ours only)
#
# PyTorch comes from Debian's python3-torch (benchmark only; apt-get install python3-torch
# libopenblas0-pthread). OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE are unset for the PyTorch runs so
# it uses its best OpenBLAS kernels (see ../shared/reference/performance-notes.md), and glibc's
# mmap/trim thresholds are raised: PyTorch's CPU allocator takes every tensor from malloc, and
# with the defaults a step of (c) run on its own returns its large blocks to the kernel and
# page-faults them back in every step (measured: 133 -> 47 ms CPU per step on one thread), a
# cost PyTorch only escapes when an earlier, larger shape has moved glibc's thresholds up.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
ROUNDS=${ROUNDS:-5}
THREADS=${THREADS:-2}
STEPS=${STEPS:-15}
WARMUP=${WARMUP:-3}
SHAPES=${SHAPES:-a,b,c}
TORCH_PYTHON=${TORCH_PYTHON:-/usr/bin/python3}

if [[ ! -f "$BUILD_DIR/build.ninja" ]]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
ninja -C "$BUILD_DIR" -j2 bench_autograd >/dev/null
BENCH=$(find "$BUILD_DIR" -name bench_autograd -type f -perm -u+x | head -1)

have_torch=1
"$TORCH_PYTHON" -c 'import torch' 2>/dev/null || have_torch=0

echo "# $(date -u +%FT%TZ)  $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)," \
     "$(nproc) cores, threads $THREADS, rounds $ROUNDS, steps $STEPS (+$WARMUP warm-up)"
echo "# load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for ((r = 1; r <= ROUNDS; r++)); do
  "$BENCH" --shapes "$SHAPES" --steps "$STEPS" --warmup "$WARMUP" --threads "$THREADS" \
    | tee -a "$tmp/ours.txt" | sed "s/^/# round $r ours: /"
  if ((have_torch)); then
    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE OMP_NUM_THREADS="$THREADS" \
      MALLOC_MMAP_THRESHOLD_=268435456 MALLOC_TRIM_THRESHOLD_=1073741824 \
      "$TORCH_PYTHON" scripts/bench_autograd_torch.py --threads "$THREADS" --steps "$STEPS" \
      --warmup "$WARMUP" --shapes "$SHAPES" | tee -a "$tmp/torch.txt" | sed "s/^/# round $r torch: /"
  fi
done
echo "# load average after: $(cut -d' ' -f1-3 /proc/loadavg)"

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
printf '| shape | histpol ms/step | GFLOP/step | histpol GFLOP/s | %% of peak | PyTorch ms/step | speed-up | histpol CPU ms/step | PyTorch CPU ms/step |\n'
printf '|---|---|---|---|---|---|---|---|---|\n'
for s in ${SHAPES//,/ }; do
  ours=$(awk -v s="$s" '$1 == s {print $2}' "$tmp/ours.txt" | median)
  gflop=$(awk -v s="$s" '$1 == s {print $4; exit}' "$tmp/ours.txt")
  peak=$(awk -v s="$s" '$1 == s {for (i = 1; i <= NF; i++) if ($i == "of") {print $(i + 1); exit}}' "$tmp/ours.txt")
  rate=$(awk -v g="$gflop" -v t="$ours" 'BEGIN {printf "%.1f", g / (t / 1000)}')
  pct=$(awk -v r="$rate" -v p="$peak" 'BEGIN {printf "%.1f", 100 * r / p}')
  ours_cpu=$(awk -v s="$s" '$1 == s {for (i = 1; i <= NF; i++) if ($i == "cpu") {print $(i + 1); break}}' "$tmp/ours.txt" | median)
  if ((have_torch)); then
    theirs=$(awk -v s="$s" '$1 == s {print $2}' "$tmp/torch.txt" | median)
    theirs_cpu=$(awk -v s="$s" '$1 == s {print $3}' "$tmp/torch.txt" | median)
    speedup=$(awk -v a="$ours" -v b="$theirs" 'BEGIN {printf "%.2fx", b / a}')
  else
    theirs="n/a"; theirs_cpu="n/a"; speedup="n/a"
  fi
  printf '| %s | %.1f | %s | %s | %s%% of %s | %s | %s | %s | %s |\n' "$s" "$ours" "$gflop" "$rate" \
    "$pct" "$peak" "$theirs" "$speedup" "$ours_cpu" "$theirs_cpu"
done
