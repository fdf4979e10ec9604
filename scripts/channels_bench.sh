#!/usr/bin/env bash
# Channels drawn together, measured (a benchmark, not a test): N³ volumes of 1, 2 and 3 u8
# channels (scripts/make_channels.py), each drawn with `render --frames FRAMES` (composite,
# 512², TF ramp, --block-size BLOCK) as one channel or `--channel all` in both layouts: packed
# (layout A, the channels as one block image's components) and separate (layout B, one image
# a channel), and three with channel 1 hidden in both, ROUNDS times alternating. Prints a Markdown table of the medians: block bytes
# resident, the ledger's peak, the median frame interval and GPU time, and the wall time of
# the whole command with --frames 1 (read, plan, upload, one frame).
#   bash scripts/channels_bench.sh [BIN]   Environment: N (128), BLOCK (32), FRAMES (20), ROUNDS (3)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/scripts/lib.sh"
use_lavapipe
bin=${1:-"$here/target/release/volslice"}
n=${N:-128}
block=${BLOCK:-32}
frames=${FRAMES:-20}
rounds=${ROUNDS:-3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for c in 1 2 3; do python3 "$here/scripts/make_channels.py" "$n" "$c" "$work/c$c.mha"; done
# The last two cases hide channel 1 of three (a scene's "channels"): layout B frees its images.
printf '{"volume": "%s", "image": [512, 512], "channels": [{}, {"visible": false}, {}]}' "$work/c3.mha" > "$work/hidden.json"
cases="1:one 2:packed 2:separate 3:packed 3:separate 3h:packed 3h:separate"

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
for round in $(seq "$rounds"); do
    for case in $cases; do
        c=${case%%:*} layout=${case#*:}
        input=("$work/c$c.mha" --channel all --channel-layout "$layout")
        [ "$c" = 1 ] && input=("$work/c1.mha")
        [ "$c" = 3h ] && input=(--scene "$work/hidden.json" --channel-layout "$layout")
        out=$("$bin" render "${input[@]}" --block-size "$block" --frames "$frames" --report "$work/r.json" -o "$work/r.png" 2>&1)
        python3 - "$work/r.json" "$out" >> "$work/$c-$layout.rows" <<'PY'
import json, re, sys
r = json.load(open(sys.argv[1]))
line = sys.argv[2]
interval = re.search(r"median interval ([0-9.]+) ms", line).group(1)
gpu = re.search(r"median gpu ([0-9.]+) ms", line).group(1)
print(r["blocks"]["resident_bytes"], r["peak"], interval, gpu)
PY
        start=$(date +%s.%N)
        "$bin" render "${input[@]}" --block-size "$block" -o "$work/r.png" -q
        printf "%.3f\n" "$(echo "$(date +%s.%N) - $start" | bc)" >> "$work/$c-$layout.wall"
    done
done
echo "| channels ($n³ u8, $block³ blocks) | layout | block bytes resident | ledger peak | frame interval (ms) | GPU time (ms) | open to first image (s) |"
echo "|---|---|---|---|---|---|---|"
for case in $cases; do
    c=${case%%:*} layout=${case#*:}
    col() { awk -v k="$1" '{print $k}' "$work/$c-$layout.rows" | median; }
    shown=$c
    [ "$c" = 3h ] && shown="3, channel 1 hidden"
    echo "| $shown | $layout | $(col 1) | $(col 2) | $(col 3) | $(col 4) | $(median < "$work/$c-$layout.wall") |"
done
