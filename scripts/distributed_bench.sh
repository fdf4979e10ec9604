#!/usr/bin/env bash
# Sort-last rendering's costs (issue 38), on this machine's ranks: (1) a streamed OME-Zarr store
# at a per-rank budget for N = 1, 2, 4: PSNR against the full-resolution render, each rank's
# render, wait and composite times, and the image bytes each contributes; (2) compositing alone
# (a small volume) for 512² and 1024² images at N = 2..8; (3) with BENCH_VOLUME set, `bench
# --distributed` on it at BENCH_SHARE of its bytes a rank for N in RANKS: the composited
# orbit's frame time split into render, wait and composite, at its PSNR. Prints Markdown for
# docs/benchmarks.md. Needs a `--features mpi` build (cargo build --release --features mpi).
#   SIDE=512 BUDGET=64MiB RANKS="1 2 4" COMPOSITE_RANKS="2 3 4 6 8" bash scripts/distributed_bench.sh
#   BENCH_VOLUME=../shared/data/mri_mni152_2009a_t1.nrrd BENCH_SHARE=14 BENCH_ONLY=1 bash scripts/distributed_bench.sh
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
use_lavapipe
BIN=target/release/volslice
SIDE=${SIDE:-512}
BUDGET=${BUDGET:-64MiB}
RANKS=${RANKS:-1 2 4}
COMPOSITE_RANKS=${COMPOSITE_RANKS:-2 3 4 6 8}
WORK=target/distributed-bench
mkdir -p "$WORK"
MPIRUN=(mpirun --oversubscribe)
[ "$(id -u)" -eq 0 ] && MPIRUN+=(--allow-run-as-root)
STORE="$WORK/ml$SIDE.ome.zarr"
[ -d "$STORE" ] || "$BIN" convert "synthetic:marschner-lobb:$SIDE" "$STORE" >/dev/null 2>&1
SCENE=(--tf ramp --size 512x512 --block-size 32 -q)
bench_table() {
    echo "| ranks | split by | share a rank | PSNR dB (30°) | frame ms | render ms (max over ranks) | wait ms (max) | composite ms (max) | held MiB a rank (max) | image bytes a rank |"
    echo "|---|---|---|---|---|---|---|---|---|---|"
    # Each rank count twice in a row, split by the plan's cost and by voxels alone, so that the
    # two are compared within one run.
    for n in $RANKS; do for by in cost voxels; do
        "${MPIRUN[@]}" -np "$n" "$BIN" bench "$BENCH_VOLUME" --distributed --split "$by" --budgets "$BENCH_SHARE" \
            --frames "${BENCH_FRAMES:-10}" --report "$WORK/bench$n-$by.json" >/dev/null 2>&1
        python3 - "$WORK/bench$n-$by.json" "$n $by" <<'PY'
import json, sys
for row in json.load(open(sys.argv[1])):
    if row.get("note"):
        print(f"| {' | '.join(sys.argv[2].split())} | {row['budget_share'] * 100:g} % | {row['note']} |"); continue
    ranks = row["ranks"]
    top = lambda k: max(r[k] for r in ranks)
    print(f"| {' | '.join(sys.argv[2].split())} | {row['budget_share'] * 100:g} % | {row['psnr_db']:.2f} ({row['psnr_oblique_db']:.2f}) | "
          f"{row['wall_ms_median']:.1f} | {top('render_ms_median'):.1f} | {top('wait_ms_median'):.1f} | "
          f"{top('composite_ms_median'):.1f} | {top('resident_bytes') / 2**20:.1f} | {ranks[0]['sent_bytes_per_frame']} |")
PY
    done; done
}
if [ -n "${BENCH_VOLUME:-}" ]; then
    bench_table
    [ -n "${BENCH_ONLY:-}" ] && exit 0
    echo
fi
"$BIN" render "$STORE" "${SCENE[@]}" --budget 4GiB -o "$WORK/full.png" 2>/dev/null
echo "| ranks | budget per rank | PSNR vs full resolution (dB) | render ms (max over ranks) | wait ms (max) | composite ms (max) | image bytes per rank |"
echo "|---|---|---|---|---|---|---|"
for n in $RANKS; do
    "${MPIRUN[@]}" -np "$n" "$BIN" render "$STORE" "${SCENE[@]}" --budget "$BUDGET" --distributed \
        -o "$WORK/n$n.png" --report "$WORK/n$n.json" 2>/dev/null
    python3 - "$WORK/full.png" "$WORK/n$n.png" "$WORK/n$n.json" "$n" "$BUDGET" <<'PY'
import json, sys, zlib, struct, math
def png(path):
    # An 8-bit RGB PNG as written by volslice (no interlace), decoded with zlib only.
    data = open(path, "rb").read()
    pos, chunks, (w, h) = 8, b"", (0, 0)
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            chunks += body
        pos += 12 + n
    raw, stride, rows, prev = zlib.decompress(chunks), w * 3, [], bytearray(w * 3)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - 3] if i >= 3 else 0
            b, c = prev[i], prev[i - 3] if i >= 3 else 0
            if f == 1: line[i] = (line[i] + a) & 255
            elif f == 2: line[i] = (line[i] + b) & 255
            elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c; pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line)); prev = line
    return b"".join(rows)
full, mine = png(sys.argv[1]), png(sys.argv[2])
mse = sum((x - y) ** 2 for x, y in zip(full, mine)) / len(full)
psnr = float("inf") if mse == 0 else 10 * math.log10(255 ** 2 / mse)
ranks = json.load(open(sys.argv[3]))["distributed"]["ranks"]
top = lambda k: max(r[k] for r in ranks)
print(f"| {sys.argv[4]} | {sys.argv[5]} | {psnr:.2f} | {top('render_ms'):.0f} | {top('wait_ms'):.0f} | "
      f"{top('composite_ms'):.1f} | {ranks[0]['image_bytes']} |")
PY
done
echo
echo "| image | ranks | composite ms (max over ranks) | image bytes per rank |"
echo "|---|---|---|---|"
for size in 512x512 1024x1024; do
    for n in $COMPOSITE_RANKS; do
        "${MPIRUN[@]}" -np "$n" "$BIN" render synthetic:marschner-lobb:64 --tf ramp --size "$size" \
            --block-size 16 -q --budget 256MiB --distributed -o "$WORK/c.png" --report "$WORK/c.json" 2>/dev/null
        python3 -c "
import json,sys; r=json.load(open('$WORK/c.json'))['distributed']['ranks']
print(f\"| $size | $n | {max(x['composite_ms'] for x in r):.1f} | {r[0]['image_bytes']} |\")"
    done
done
