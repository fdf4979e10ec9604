#!/usr/bin/env bash
# A time series played in the viewer, measured (a benchmark, not a test): a 5D NIfTI (FORMAT=nii)
# or an OME-Zarr with t and c axes written by zarr-python (FORMAT=zarr) or by `volslice convert`
# from that NIfTI (FORMAT=convert: its default chunks of the block size and per-image statistics, so each time point
# streams), of T time points and C u8 channels of N³ (scripts/make_series.py), drawn with
# `--channel all`, played by
# a script under Xvfb (`play on`, FRAMES frames, `play off`) at --fps 30 with the next time
# point read ahead and staged, and with --no-prefetch, ROUNDS times alternating; and stepped with
# `.` every 15 frames while paused (read ahead, and staged where the budget has room beside the
# shown one). Prints a
# Markdown table of the medians: the frame interval while playing, the time steps a session
# showed (a step waits for its time point's read, so frames can outpace steps), each step's time
# from being asked for to its first frame, the ledger's peak and the process's peak RSS.
#   bash scripts/series_bench.sh [BIN]
#   Environment: N (256), T (10), C (2), FORMAT (nii), BUDGET (256MiB), SIZE (512x512),
#   FRAMES (60), ROUNDS (3)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/scripts/lib.sh"
use_lavapipe
bin=${1:-"$here/target/release/volslice"}
n=${N:-256}
times=${T:-10}
channels=${C:-2}
budget=${BUDGET:-256MiB}
size=${SIZE:-512x512}
frames=${FRAMES:-60}
rounds=${ROUNDS:-3}
format=${FORMAT:-nii}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [ "$format" = convert ]; then
    python3 "$here/scripts/make_series.py" "$n" "$times" "$channels" "$work/series.nii"
    start=$(date +%s.%N)
    "$bin" convert "$work/series.nii" "$work/series.ome.zarr" > /dev/null
    echo "convert: $(echo "$(date +%s.%N) - $start" | bc) s, store $(du -sh "$work/series.ome.zarr" | cut -f1)" >&2
    rm "$work/series.nii"
    opened="$work/series.ome.zarr"
else
    python3 "$here/scripts/make_series.py" "$n" "$times" "$channels" "$work/series.$format"
    opened="$work/series.$format"
fi
printf 'fps 30\nplay on\nwait %s\nplay off\nwait 2\nquit\n' "$frames" > "$work/play.txt"
: > "$work/step.txt"
for _ in $(seq "$times"); do printf 'key .\nwait 15\n' >> "$work/step.txt"; done
echo quit >> "$work/step.txt"

median() { sort -g | awk 'NF {v[++n] = $1} END {if (!n) print "–"; else print (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2}'; }
run() { # NAME SCRIPT FLAGS...: one session; its figures appended to NAME.rows
    local name=$1 script=$2
    shift 2
    xvfb-run -a -s "-screen 0 1280x1024x24" "$bin" view "$opened" --channel all \
        --size "$size" --budget "$budget" --fps 30 --script "$script" "$@" > "$work/out.txt" 2> "$work/err.txt" \
        || { cat "$work/err.txt" >&2; exit 1; }
    python3 - "$work/out.txt" >> "$work/$name.rows" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
def find(pattern):
    m = re.search(pattern, text)
    return m.group(1) if m else ""
playing = find(r"frame interval while playing: median ([0-9.]+) ms")
staged = find(r"time steps staged ahead: \d+ steps, asked to first frame median ([0-9.]+) ms")
unstaged = find(r"time steps read or uploaded when asked: \d+ steps, asked to first frame median ([0-9.]+) ms")
peak = find(r"ledger peak (\d+) of budget")
rss = find(r"process peak RSS ([0-9.]+ [KMG]iB)")
steps = sum(int(n) for n in re.findall(r"time steps (?:staged ahead|read or uploaded when asked): (\d+) steps", text))
print(playing or "-", staged or "-", unstaged or "-", peak, rss.replace(" ", ""), steps)
PY
}
for _ in $(seq "$rounds"); do
    run prefetch "$work/play.txt"
    run none "$work/play.txt" --no-prefetch
    run step "$work/step.txt"
done
col() { awk -v k="$2" '$k != "-" {print $k}' "$work/$1.rows" | sed 's/[KMG]iB$//' | median; }
unit() { awk '{print $5}' "$work/$1.rows" | head -1 | sed 's/^[0-9.]*//'; }
echo "| session ($format: $times × $channels channels of $n³ u8, $size, budget $budget) | frame interval playing (ms) | time steps shown | step, staged: asked to first frame (ms) | step, not staged (ms) | ledger peak (bytes) | peak RSS |"
echo "|---|---|---|---|---|---|---|"
for name in prefetch none step; do
    case $name in
        prefetch) what="play, read ahead and staged" ;;
        none) what="play, --no-prefetch" ;;
        step) what="step with \`.\`, paused" ;;
    esac
    echo "| $what | $(col $name 1) | $(col $name 6) | $(col $name 2) | $(col $name 3) | $(col $name 4) | $(col $name 5) $(unit $name) |"
done
