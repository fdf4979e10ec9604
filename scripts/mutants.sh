#!/usr/bin/env bash
# Mutation testing of the CPU modules (issue 13) with cargo-mutants: each mutant of blocking,
# slicing, transfer, camera, reference, residency, scene and volume is built and run against the
# unit tests and the CPU-only integration tests (readers, architecture). The GPU tests would take
# minutes per mutant on lavapipe, so they are not run here; a mutant they would catch counts as
# missed, and the caught share is a lower bound.
#
# Usage: scripts/mutants.sh [SHARD]
#   SHARD, e.g. 0/16, runs one round-robin sixteenth of the ~1900 mutants (about 40 minutes on
#   2 cores); without it, all of them. Results land in mutants.out/ (outcomes.json, caught.txt,
#   missed.txt, timeout.txt, unviable.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
ensure_cargo
ensure_build_tools
command -v cargo-mutants >/dev/null 2>&1 || cargo install --locked cargo-mutants
shard=()
if [ $# -ge 1 ]; then
    shard=(--shard "$1" --sharding round-robin)
fi
cargo mutants --no-shuffle "${shard[@]}" \
    -f 'src/blocking/*.rs' -f src/slicing.rs -f src/transfer.rs -f src/camera.rs \
    -f src/reference.rs -f src/residency.rs -f src/scene.rs -f 'src/volume/*.rs' \
    --timeout 300 \
    -- --lib --test readers --test architecture
