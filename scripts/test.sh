#!/usr/bin/env bash
# Runs the whole test suite on lavapipe with the validation layer (and the viewer under Xvfb),
# installing what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
ensure_cargo
ensure_build_tools
ensure_packages "the GPU tests" libvulkan1 mesa-vulkan-drivers vulkan-validationlayers
ensure_packages "the bench plot's labels" fonts-dejavu-core
ensure_packages "the viewer test (a real X window)" xvfb libxkbcommon-x11-0 libx11-xcb1 libxcursor1 libxi6 libxrandr2
use_lavapipe
cargo test --release --locked "$@"
