#!/usr/bin/env bash
# Early termination measured (a benchmark, not a test): each volume rendered on the default scene
# (512², ramp TF, step 1) with the default stop (exact to 8 bits), with --early-termination 0.99
# and with --back-to-front, ROUNDS times alternating, `render --frames 5` each. Prints a Markdown
# table: each stop's PSNR against back to front (frame 0), the largest pixel difference, and the
# medians over the rounds of each run's median wall time, with the ratios to back to front.
#   bash scripts/et_bench.sh [VOLUME…]   (default: the four scans in ../shared/data)
#   Environment: ROUNDS (3), BIN (target/release/volslice)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/scripts/lib.sh"
use_lavapipe
bin=${BIN:-"$here/target/release/volslice"}
psnr="$here/target/release/examples/psnr"
[ -x "$psnr" ] || cargo build --release --example psnr >&2
rounds=${ROUNDS:-3}
volumes=("$@")
if [ ${#volumes[@]} -eq 0 ]; then
    data="$here/../shared/data"
    [ -d "$data" ] || { echo "et_bench: no volumes given and no $data: skipped" >&2; exit 0; }
    volumes=("$data"/*.nrrd)
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
median() { sort -g | awk 'NF {v[++n] = $1} END {print (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2}'; }
echo "| volume | default (exact): PSNR vs back to front, max diff | 0.99: PSNR, max diff | frame time default / 0.99 / back to front (ms) | default / back to front | 0.99 / back to front |"
echo "|---|---|---|---|---|---|"
for volume in "${volumes[@]}"; do
    name=$(basename "$volume" .nrrd)
    for _ in $(seq "$rounds"); do
        for run in exact:"" et99:"--early-termination 0.99" btf:"--back-to-front"; do
            tag=${run%%:*}
            # shellcheck disable=SC2086
            "$bin" render "$volume" --frames 5 ${run#*:} -o "$work/$tag.png" 2> "$work/err.txt" \
                | sed -n 's/.*median wall \([0-9.]*\) ms.*/\1/p' >> "$work/$tag.ms" \
                || { cat "$work/err.txt" >&2; exit 1; }
        done
    done
    e=$(median < "$work/exact.ms"); n=$(median < "$work/et99.ms"); b=$(median < "$work/btf.ms")
    printf '| %s | %s dB, %s/255 | %s dB, %s/255 | %s / %s / %s | %.2f× | %.2f× |\n' "$name" \
        "$("$psnr" "$work/exact.png" "$work/btf.png")" "$("$psnr" --max "$work/exact.png" "$work/btf.png")" \
        "$("$psnr" "$work/et99.png" "$work/btf.png")" "$("$psnr" --max "$work/et99.png" "$work/btf.png")" \
        "$e" "$n" "$b" "$(echo "$e / $b" | bc -l)" "$(echo "$n / $b" | bc -l)"
    rm -f "$work"/*.ms
done
