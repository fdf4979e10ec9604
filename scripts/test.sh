#!/usr/bin/env bash
# Runs the whole test suite on lavapipe with the validation layer, installing what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
ensure_cargo
ensure_build_tools
ensure_packages "the GPU tests" libvulkan1 mesa-vulkan-drivers vulkan-validationlayers
use_lavapipe
cargo test --release --locked "$@"
