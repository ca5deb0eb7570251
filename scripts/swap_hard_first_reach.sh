#!/usr/bin/env bash
# swap_hard: where each trial's first reach went, against how clear-cut the first choice was.
#
#   bash scripts/swap_hard_first_reach.sh REPORT.json [REPORT.json ...]
#
# The expert takes first the toy nearer the table's top-left corner (0.30, -0.30)
# (libcore/sim/tasks_swap.cpp); a trial's margin is how much farther from the corner the other toy
# is. For each trial the first grasp attempt of the deploy report gives where the TCP closed: its
# offset toward the other toy (along the line from the expert's first toy to the other one) says
# whether the reach committed to one toy or went between the two. Attempts closing 25 mm or more
# above or below the grasp point are left out of the offsets (a closing in the air measures no reach).
# Prints the table of docs/results.md ("the first reach hedges between the two toys"), pooled over
# the reports given, then the same trials by the SE(3) shift that flips the rule: the smallest
# half-width S of the training shift square (train.se3_max_shift_m) for which some shift makes
# the other toy the nearer one, to first order, margin / (|du_x| + |du_y|) with du the difference
# of the two unit vectors from the corner. The corner does not move with the shifted scene, so
# trials whose layout a shift of S can flip were trained, near their layout, on both reaches. Needs reports with `objects_at_start` and `offset_base_mm` (written since
# 2026-12-22) and jq (scripts/install-deps.sh installs it).
set -euo pipefail
if [ $# -eq 0 ]; then
  echo "usage: $0 REPORT.json [REPORT.json ...]" >&2
  exit 2
fi
for f in "$@"; do
  # One pass per file: what, if anything, makes it unusable.
  problem=$(jq -r 'if .format != "histpol-deploy-report" or .task != "swap_hard" then "task"
                   elif (.trials | length > 0 and all((.objects_at_start // []) | map(select(.name | startswith("toy"))) | length == 2)) | not then "layout"
                   else "ok" end' "$f" 2>/dev/null || true)
  case "$problem" in
    ok) ;;
    layout) echo "$f: its trials have no objects_at_start with two toys (reports written before 2026-12-22 lack it); deploy the bundle again with this histpol" >&2; exit 1 ;;
    *) echo "$f: not a swap_hard deploy report (histpol deploy --robot sim:swap_hard --report FILE)" >&2; exit 1 ;;
  esac
done
jq -r -s '
  def dist_to_corner: ((.[0] - 0.30) * (.[0] - 0.30) + (.[1] + 0.30) * (.[1] + 0.30)) | sqrt;
  def mean: if length == 0 then 0 else add / length end;
  def sd: mean as $m | if length == 0 then 0 else (map((. - $m) * (. - $m)) | add / length) | sqrt end;
  [ .[].trials[]
    | ([.objects_at_start[] | select(.name | startswith("toy"))] | sort_by(.position_m | dist_to_corner)) as $toys
    | ($toys[0].position_m) as $a | ($toys[1].position_m) as $b
    | ([$b[0] - $a[0], $b[1] - $a[1]]) as $ab
    | (($ab[0] * $ab[0] + $ab[1] * $ab[1]) | sqrt) as $nab
    | (.grasp_attempts[0] // null) as $g
    | (($b | dist_to_corner) - ($a | dist_to_corner)) as $margin
    | ([($b[0] - 0.30) / ($b | dist_to_corner) - ($a[0] - 0.30) / ($a | dist_to_corner),
        ($b[1] + 0.30) / ($b | dist_to_corner) - ($a[1] + 0.30) / ($a | dist_to_corner)]) as $du
    | (($du[0] | fabs) + ($du[1] | fabs)) as $slope
    | { margin: $margin,
        flip: (if $slope > 1e-9 then $margin / $slope else 1e9 end),
        grasped: ($g != null and $g.grasped),
        expert_toy: ($g != null and $g.object_name == $toys[0].name),
        toward: (if $g != null and $g.object_name == $toys[0].name and (($g.offset_tcp_mm[2] | fabs) < 25)
                 then -($g.offset_base_mm[0] * $ab[0] + $g.offset_base_mm[1] * $ab[1]) / $nab
                 else null end) } ] as $rows
  | "| margin (m) | trials | first attempt grasps | nearest toy is the expert'"'"'s | at grasp height: offset toward the other toy, n: mean ± sd |",
    "|---|---|---|---|---|",
    ( [[0, 0.10], [0.10, 0.15], [0.15, 0.20], [0.20, 0.25], [0.25, 1.00]][] as [$lo, $hi]
      | [$rows[] | select(.margin >= $lo and .margin < $hi)] as $in
      | [$in[] | .toward | select(. != null)] as $t
      | ([$in[] | select(.grasped)] | length) as $g
      # + 0 turns a mean that rounds to -0 into 0, which would otherwise print as "+-0".
      | "| \($lo * 100 | round / 100)–\($hi * 100 | round / 100) | \($in | length) | \($g) (\(if ($in | length) > 0 then ($g * 100 / ($in | length) | round) else 0 end) %) | \([$in[] | select(.expert_toy)] | length) | "
        + (if ($t | length) > 0 then (($t | mean | round) + 0) as $m | "\($t | length): \(if $m >= 0 then "+" else "" end)\($m) ± \($t | sd | round) mm" else "–" end) + " |" ),
    "",
    "| shift that flips the rule (m) | trials | first attempt grasps | nearest toy is the expert'"'"'s |",
    "|---|---|---|---|",
    ( [[0, 0.01], [0.01, 0.02], [0.02, 0.03], [0.03, 0.05], [0.05, 0.10], [0.10, 1e10]][] as [$lo, $hi]
      | [$rows[] | select(.flip >= $lo and .flip < $hi)] as $in
      | ([$in[] | select(.grasped)] | length) as $g
      | "| \(if $hi > 1 then "≥ 0.1 or none" else "\($lo * 100 | round / 100)–\($hi * 100 | round / 100)" end) | \($in | length) | \($g) (\(if ($in | length) > 0 then ($g * 100 / ($in | length) | round) else 0 end) %) | \([$in[] | select(.expert_toy)] | length) |" )
' "$@"
