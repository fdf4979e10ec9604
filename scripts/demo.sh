#!/usr/bin/env bash
# Renders the embedded phantom to demo.png, installing the Vulkan loader and lavapipe if missing.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
ensure_cargo
ensure_build_tools
ensure_packages "rendering on Vulkan" libvulkan1 mesa-vulkan-drivers
cargo build --release --locked
./target/release/volslice demo "$@"
