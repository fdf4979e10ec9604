#!/usr/bin/env bash
# Channels drawn together, measured (a benchmark, not a test): N³ volumes of 1, 2 and 3 u8
# channels (scripts/make_channels.py), each drawn with `render --frames FRAMES` (composite,
# 512², TF ramp) as one channel or `--channel all` (layout A: the channels are one block
# image's components), ROUNDS times alternating. Prints a Markdown table of the medians: block
# bytes resident, the ledger's peak, the median frame interval and GPU time, and the wall time
# of the whole command with --frames 1 (read, plan, upload, one frame).
#   bash scripts/channels_bench.sh [BIN]      Environment: N (128), FRAMES (20), ROUNDS (3)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/scripts/lib.sh"
use_lavapipe
bin=${1:-"$here/target/release/volslice"}
n=${N:-128}
frames=${FRAMES:-20}
rounds=${ROUNDS:-3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for c in 1 2 3; do python3 "$here/scripts/make_channels.py" "$n" "$c" "$work/c$c.mha"; done

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
for round in $(seq "$rounds"); do
    for c in 1 2 3; do
        flag=(--channel all)
        [ "$c" = 1 ] && flag=()
        out=$("$bin" render "$work/c$c.mha" "${flag[@]}" --frames "$frames" --report "$work/r.json" -o "$work/r.png" 2>&1)
        python3 - "$work/r.json" "$out" >> "$work/c$c.rows" <<'PY'
import json, re, sys
r = json.load(open(sys.argv[1]))
line = sys.argv[2]
interval = re.search(r"median interval ([0-9.]+) ms", line).group(1)
gpu = re.search(r"median gpu ([0-9.]+) ms", line).group(1)
print(r["blocks"]["resident_bytes"], r["peak"], interval, gpu)
PY
        start=$(date +%s.%N)
        "$bin" render "$work/c$c.mha" "${flag[@]}" -o "$work/r.png" -q
        printf "%.3f\n" "$(echo "$(date +%s.%N) - $start" | bc)" >> "$work/c$c.wall"
    done
done
echo "| channels ($n³ u8) | block bytes resident | ledger peak | frame interval (ms) | GPU time (ms) | open to first image (s) |"
echo "|---|---|---|---|---|---|"
for c in 1 2 3; do
    col() { awk -v k="$1" '{print $k}' "$work/c$c.rows" | median; }
    echo "| $c | $(col 1) | $(col 2) | $(col 3) | $(col 4) | $(median < "$work/c$c.wall") |"
done
