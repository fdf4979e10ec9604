#!/usr/bin/env bash
# Renders a fixed set of scenes and records each PNG's SHA-256, so that a refactor can prove it
# draws the same images.
#
#   bash scripts/golden.sh record DIR    render into DIR and write DIR/SHA256SUMS
#   bash scripts/golden.sh check OLD NEW render into NEW, then compare with OLD: identical, or
#                                        the PSNR of each image that changed (≥ 60 dB passes)
#
# scripts/golden.sha256 holds the hashes the renderer of e7f2d4a (before the restructure) drew,
# but for demo.png: the demo has since changed on purpose (the phantom anti-aliased, drawn
# pre-integrated front to back; then, in issue 34, shaded, cut open by a plane and framed;
# then, in issue 36, stopped by early termination exact to 8 bits instead of at 0.99),
# and its hash is the one recorded when it last did. Scenes without
# --early-termination name --back-to-front, the order they were drawn in before it stopped
# being the default, and marched scenes at a small budget name --sampling uniform, which every
# block took before per-block sampling became the default.
# Synthetic volumes only, so it runs on any machine; lavapipe, as the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
ensure_cargo
ensure_build_tools
ensure_packages "rendering on Vulkan" libvulkan1 mesa-vulkan-drivers
use_lavapipe
cargo build --release --locked --bin volslice --example psnr >&2
bin=./target/release/volslice

render_all() {
    local out=$1
    mkdir -p "$out"
    local ml=synthetic:marschner-lobb:64 common="--size 192x192 --eye 150,-210,120 --tf band"
    # name | arguments
    while IFS='|' read -r name args; do
        [ -z "$name" ] && continue
        # shellcheck disable=SC2086
        $bin render $ml $common $args -o "$out/$name.png" >/dev/null 2>"$out/$name.log" || {
            echo "golden: $name failed:" >&2; cat "$out/$name.log" >&2; exit 1; }
    done <<'EOF'
image-marched|--mode image --drawing marched --back-to-front
image-slices|--mode image --drawing slices --back-to-front
object-marched|--mode object --drawing marched --back-to-front
object-slices|--mode object --drawing slices --back-to-front
object-inter0-slices|--mode object --drawing slices --inter 0 --back-to-front
image-shaded-marched|--mode image --drawing marched --shading on --back-to-front
object-shaded-slices|--mode object --drawing slices --shading on --back-to-front
image-budget-marched|--mode image --drawing marched --block-size 16 --budget 1300KiB --back-to-front --sampling uniform
object-budget-slices|--mode object --drawing slices --block-size 16 --budget 4MiB --back-to-front
object-2n|--mode object --drawing slices --blocking 2n --block-size 16 --budget 7MiB --back-to-front
object-2n-et|--mode object --drawing slices --blocking 2n --block-size 16 --early-termination 0.95
image-et-slices|--mode image --drawing slices --early-termination 0.95 --no-occlusion-culling
image-cull-slices|--mode image --drawing slices --early-termination 0.95
image-cull-marched|--mode image --drawing marched --early-termination 0.95
object-cull-marched|--mode object --drawing marched --early-termination 0.95
image-whole-slices|--mode image --drawing slices --block-size 0 --back-to-front
EOF
    $bin demo -o "$out/demo.png" >/dev/null 2>"$out/demo.log"
    (cd "$out" && sha256sum ./*.png > SHA256SUMS)
}

case "${1:-}" in
record)
    render_all "$2"
    cat "$2/SHA256SUMS"
    ;;
check)
    old=$2 new=$3
    render_all "$new"
    failed=0
    while read -r hash file; do
        name=${file#./}
        if grep -q "^$hash  ./$name\$" "$new/SHA256SUMS"; then
            echo "$name: identical"
        else
            db=$(./target/release/examples/psnr "$old/$name" "$new/$name")
            echo "$name: changed, $db dB"
            awk -v d="$db" 'BEGIN { exit !(d == "inf" || d + 0 >= 60) }' || failed=1
        fi
    done < "$old/SHA256SUMS"
    exit $failed
    ;;
*)
    echo "usage: $0 record DIR | check OLD_DIR NEW_DIR" >&2
    exit 2
    ;;
esac
