#!/usr/bin/env bash
# Frames in flight, measured (a benchmark, not a test): for each volslice binary given, in one
# run window and alternating between them ROUNDS times,
#   - `render SCAN --frames FRAMES` on the bench scene (TF ramp, 512², eye on +z as `bench`
#     places it): the median interval between frames and the median GPU time;
#   - the viewer on SCAN at rest (60 frames) and orbiting (a 60-frame drag): the interval
#     between presented frames, median and 90th percentile;
#   - the viewer streaming STORE (an OME-Zarr store; a 1024³ Marschner–Lobb one is converted
#     when it is missing) until the plan is resident: the frames while it streams.
# Each cell is the median over the rounds of each round's figure. Prints a Markdown table.
#   bash scripts/frames_bench.sh [BIN...]        (default: target/release/volslice)
# Environment: ROUNDS (3), FRAMES (40), SCANS (the CT and colin27 from ../shared/data),
# STORE (/tmp/volslice-stream/ml1024.ome.zarr), STORE_BUDGET (256MiB).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/scripts/lib.sh"
use_lavapipe
ensure_packages "the viewer's window" xvfb
bins=("$@")
[ ${#bins[@]} -gt 0 ] || bins=("$here/target/release/volslice")
rounds=${ROUNDS:-3}
frames=${FRAMES:-40}
data="$here/../shared/data"
scans=${SCANS:-"$data/ct_head_invesalius.nrrd $data/mri_colin27_hires.nrrd"}
store=${STORE:-/tmp/volslice-stream/ml1024.ome.zarr}
store_budget=${STORE_BUDGET:-256MiB}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

if [ ! -d "$store" ]; then
    mkdir -p "$(dirname "$store")"
    "${bins[0]}" convert synthetic:marschner-lobb:1024 "$store" >&2
fi
cat > "$work/orbit.txt" <<'EOF'
wait 60
drag 60 360 0
wait 5
quit
EOF
cat > "$work/stream.txt" <<'EOF'
wait-streamed
wait 5
quit
EOF

# The bench's eye for a volume: on +z at h + h / (0.8 tan 15°), h half the largest side.
bench_eye() {
    "${bins[0]}" info "$1" | awk '/^extent:/ {
        m = $2; if ($4 > m) m = $4; if ($6 > m) m = $6; h = m / 2;
        printf "0,0,%.6f", h + h / (0.8 * 0.2679491924) }'
}

# One figure per line into $work/<bin>/<key>, one line a round.
record() { mkdir -p "$work/$1"; echo "$3" >> "$work/$1/$2"; }
median() { sort -g | awk '{ v[NR] = $1 } END { if (NR) print (NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2); else print "n/a" }'; }
field() { sed -n "s/.*$1 \([0-9.]*\) ms.*/\1/p" | head -n 1; }

for round in $(seq "$rounds"); do
    for b in "${!bins[@]}"; do
        bin=${bins[$b]}
        for scan in $scans; do
            [ -f "$scan" ] || { echo "frames_bench: $scan is missing: skipped" >&2; continue; }
            name=$(basename "$scan" .nrrd)
            line=$("$bin" render "$scan" -o "$work/r.png" --tf ramp --size 512x512 --up 0,1,0 \
                --fov 30 --eye "$(bench_eye "$scan")" --frames "$frames" 2>/dev/null | grep '^frames')
            record "$b" "$name.render.interval" "$(echo "$line" | field 'median interval')"
            record "$b" "$name.render.gpu" "$(echo "$line" | field 'median gpu')"
            out=$(xvfb-run -a -s "-screen 0 1024x768x24" "$bin" view "$scan" --tf ramp \
                --script "$work/orbit.txt" 2>/dev/null)
            rest=$(echo "$out" | grep 'frame interval at rest')
            drag=$(echo "$out" | grep 'frame interval while dragging')
            record "$b" "$name.rest.median" "$(echo "$rest" | field 'median')"
            record "$b" "$name.rest.p90" "$(echo "$rest" | field 'p90')"
            record "$b" "$name.drag.median" "$(echo "$drag" | field 'median')"
            record "$b" "$name.drag.p90" "$(echo "$drag" | field 'p90')"
        done
        out=$(xvfb-run -a -s "-screen 0 1024x768x24" "$bin" view "$store" --budget "$store_budget" \
            --script "$work/stream.txt" 2>/dev/null)
        streaming=$(echo "$out" | grep 'frames while streaming')
        record "$b" "stream.median" "$(echo "$streaming" | sed -n 's/.*median \([0-9.]*\) ms.*/\1/p')"
        record "$b" "stream.p90" "$(echo "$streaming" | sed -n 's/.*percentile \([0-9.]*\) ms.*/\1/p')"
        record "$b" "stream.frames" "$(echo "$streaming" | sed -n 's/.*: \([0-9]*\) frames while.*/\1/p')"
        echo "frames_bench: round $round, $bin done" >&2
    done
done

cell() { median < "$work/$1/$2"; }
header="| measure |"
rule="|---|"
for b in "${!bins[@]}"; do
    header+=" ${bins[$b]} |"
    rule+="---|"
done
echo "$header"
echo "$rule"
rows=()
for scan in $scans; do
    [ -f "$scan" ] || continue
    name=$(basename "$scan" .nrrd)
    rows+=("$name.render.interval|$name: render --frames $frames, median interval (ms)"
        "$name.render.gpu|$name: render --frames $frames, median GPU time (ms)"
        "$name.rest.median|$name: viewer at rest, median interval (ms)"
        "$name.rest.p90|$name: viewer at rest, p90 interval (ms)"
        "$name.drag.median|$name: viewer orbiting, median interval (ms)"
        "$name.drag.p90|$name: viewer orbiting, p90 interval (ms)")
done
rows+=("stream.median|$(basename "$store"), $store_budget: frames while streaming, median (ms)"
    "stream.p90|$(basename "$store"), $store_budget: frames while streaming, p90 (ms)"
    "stream.frames|$(basename "$store"), $store_budget: frames drawn while streaming")
for row in "${rows[@]}"; do
    key=${row%%|*}
    line="| ${row#*|} |"
    for b in "${!bins[@]}"; do line+=" $(cell "$b" "$key") |"; done
    echo "$line"
done
