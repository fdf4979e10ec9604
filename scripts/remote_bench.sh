#!/usr/bin/env bash
# What a render over HTTP costs (issue 39), from one scan stored twice: in chunks (one object a
# chunk) and in shards (`convert --shard`, read a chunk at a time by Range requests). For each:
# the files stored, their bytes, the reads the render made and the bytes they took (its
# report's host cache), the render's wall time, and whether the two images are the same.
# Served by tests/fixtures/faulty_http.py on loopback. Prints Markdown for docs/benchmarks.md.
#   VOLUME=../shared/data/ct_head_invesalius.nrrd CHUNK=32 SHARD=256 BUDGET=16MiB bash scripts/remote_bench.sh
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
use_lavapipe
BIN=target/release/volslice
VOLUME=${VOLUME:-../shared/data/ct_head_invesalius.nrrd}
CHUNK=${CHUNK:-32}
SHARD=${SHARD:-256}
BUDGET=${BUDGET:-16MiB}
WORK=target/remote-bench
rm -rf "$WORK" && mkdir -p "$WORK"
"$BIN" convert "$VOLUME" "$WORK/chunked.ome.zarr" --chunk "$CHUNK" >/dev/null 2>&1
"$BIN" convert "$VOLUME" "$WORK/sharded.ome.zarr" --chunk "$CHUNK" --shard "$SHARD" >/dev/null 2>&1
python3 tests/fixtures/faulty_http.py "$WORK" >"$WORK/port" 2>/dev/null &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
until [ -s "$WORK/port" ]; do sleep 0.1; done
port=$(head -n 1 "$WORK/port")
echo "| store | files | stored bytes | reads | bytes read | render s |"
echo "|---|---|---|---|---|---|"
for store in chunked sharded; do
    files=$(find "$WORK/$store.ome.zarr" -type f | wc -l)
    stored=$(du -sb "$WORK/$store.ome.zarr" | cut -f 1)
    start=$(date +%s.%N)
    "$BIN" render "http://127.0.0.1:$port/ok/$store.ome.zarr" -o "$WORK/$store.png" \
        --size 512x512 --budget "$BUDGET" --report "$WORK/$store.json" -q
    end=$(date +%s.%N)
    python3 - "$WORK/$store.json" "$store" "$files" "$stored" "$start" "$end" <<'PY'
import json, sys
report, store, files, stored, start, end = sys.argv[1:]
cache = json.load(open(report))["host_cache"]
print(f"| {store} | {files} | {stored} | {cache['chunks_read']} | {cache['bytes_read']} | {float(end) - float(start):.2f} |")
PY
done
python3 - "$WORK/chunked.png" "$WORK/sharded.png" <<'PY'
import sys
from pathlib import Path
# The same pixels give the same PNG from the same encoder; say so either way.
a, b = (Path(p).read_bytes() for p in sys.argv[1:])
print(f"\nsame image: {'yes' if a == b else 'no'} ({len(a)} and {len(b)} bytes of PNG)")
PY
