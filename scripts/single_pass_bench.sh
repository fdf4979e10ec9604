#!/usr/bin/env bash
# The three drawings measured against each other and against VTK's CPU ray caster (a benchmark,
# not a test): for each scan, VTK's vtkFixedPointVolumeRayCastMapper on the bench scene
# (scripts/peer_vtk.py), then in the same sequence `volslice bench` over the marched and the
# single-pass drawing (and slices with SLICES=1) at several steps and budgets, frame 0 scored
# against the CPU reference at step 0.25 and VTK's frame against the same reference.
#   bash scripts/single_pass_bench.sh [VOLUME…]   (default: the four scans in ../shared/data)
#   Environment: PEER_PYTHON (a python with vtk and numpy, e.g. venv/bin/python; without it
#   no peer is run), FRAMES (10), STEPS (1,1.5,2,3), BUDGETS (100,14), SIZE (512),
#   BIN (target/release/volslice), OUT (a folder for the JSON reports; default: a temporary one)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/scripts/lib.sh"
use_lavapipe
bin=${BIN:-"$here/target/release/volslice"}
frames=${FRAMES:-10}
steps=${STEPS:-1,1.5,2,3}
budgets=${BUDGETS:-100,14}
size=${SIZE:-512}
drawings=marched,single-pass
[ "${SLICES:-0}" = 1 ] && drawings=slices,$drawings
volumes=("$@")
if [ ${#volumes[@]} -eq 0 ]; then
    data="$here/../shared/data"
    [ -d "$data" ] || { echo "single_pass_bench: no volumes given and no $data: skipped" >&2; exit 0; }
    volumes=("$data"/*.nrrd)
fi
out=${OUT:-$(mktemp -d)}
mkdir -p "$out"
echo "# $(date -u +%F) commit $(git -C "$here" rev-parse --short HEAD), $(nproc) cores, size $size, frames $frames"
for volume in "${volumes[@]}"; do
    name=$(basename "$volume" .nrrd)
    peer=()
    if [ -n "${PEER_PYTHON:-}" ]; then
        xvfb-run -a "$PEER_PYTHON" "$here/scripts/peer_vtk.py" "$volume" --mapper cpu \
            --frames "$frames" --size "$size" --out "$out/$name-vtk.png" --json "$out/$name-vtk.json" >&2
        peer=(--peer "$out/$name-vtk.json")
    fi
    echo "## $name"
    "$bin" bench "$volume" "${peer[@]}" --modes image --drawing "$drawings" --culling blocks \
        --samplings per-block --steps "$steps" --budgets "$budgets" --block-sizes 32 \
        --frames "$frames" --size "${size}x${size}" --report "$out/$name.json"
done
