#!/usr/bin/env bash
# Runs every cargo-fuzz target (fuzz/fuzz_targets), or the TARGETs named, for SECONDS each
# (default 600) on nightly: scripts/fuzz.sh [SECONDS [TARGET...]],
# with libFuzzer's limits set to the issue's: an input may take at most 10 s and the process at
# most 2 GiB. New inputs are kept in fuzz/corpus/TARGET, crashes in fuzz/artifacts/TARGET (the
# stable test tests/fuzz_corpus.rs replays both). Prints each target's executions.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
ensure_cargo
ensure_build_tools
seconds="${1:-600}"
shift || true
rustup toolchain list | grep -q nightly || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null 2>&1 || cargo install --locked cargo-fuzz
targets="$*" failed=""
[ -n "$targets" ] || targets="$(cargo +nightly fuzz list)"
for target in $targets; do
    log="fuzz/${target}.log"
    echo "fuzzing ${target} for ${seconds} s (log: ${log})"
    cargo +nightly fuzz run "$target" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        >"$log" 2>&1 || { echo "fuzz target ${target} failed: see ${log}" >&2; tail -30 "$log" >&2; failed="$failed $target"; }
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$log" | sed "s/^/  ${target}: /"
done
[ -z "$failed" ] || { echo "failed:$failed" >&2; exit 1; }
