#!/usr/bin/env bash
# Issue 18's streaming benchmark (not a test): converts Marschner–Lobb at N³ into an OME-Zarr
# store, then renders it headless from the store under a host and a device budget, printing the
# conversion time and peak RSS, the render's residency report (ledger peak, host cache, chunks
# and bytes read, VmHWM) and the orbit's frame times. Usage:
#   bash scripts/stream_bench.sh [N=2048] [WORKDIR=/tmp/volslice-stream] [HOST=1GiB] [BUDGET=512MiB]
set -euo pipefail
n=${1:-2048}
work=${2:-/tmp/volslice-stream}
host=${3:-1GiB}
budget=${4:-512MiB}
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/scripts/lib.sh"
use_lavapipe
cargo build --release --locked --manifest-path "$here/Cargo.toml" >&2
bin="$here/target/release/volslice"
mkdir -p "$work"
store="$work/ml$n.ome.zarr"
if [ ! -d "$store" ]; then
  /usr/bin/time -f "convert: %e s wall, peak RSS %M KiB" "$bin" convert "synthetic:marschner-lobb:$n" "$store"
fi
du -sh "$store"
/usr/bin/time -f "render: %e s wall, peak RSS %M KiB" "$bin" render "$store" -o "$work/ml$n.png" \
  --host-budget "$host" --budget "$budget" --frames 10
