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
ensure_packages "the viewer test (a real X window, captured with xwd)" xvfb x11-apps libxkbcommon-x11-0 libx11-xcb1 libxcursor1 libxi6 libxrandr2
ensure_packages "the HTTP store test (python3 -m http.server)" python3
ensure_packages "the HTTPS store test (a private CA made by openssl)" openssl ca-certificates
ensure_packages "sort-last rendering over MPI (--features mpi, tests/distributed.rs)" openmpi-bin libopenmpi-dev libclang-dev
use_lavapipe
# One test at a time within each test binary: every GPU test opens its own instance and device
# with the validation layer, and the layer (1.3.239 on Debian 12) once crashed inside itself
# while two tests ran devices side by side.
export RUST_TEST_THREADS="${RUST_TEST_THREADS:-1}"
# moto's S3 server, for tests/remote_stores.rs's s3:// store (it looks in target/pyenv).
ensure_python_venv target/pyenv
target/pyenv/bin/python -m pip install --quiet --disable-pip-version-check "moto[server]"
cargo test --release --locked --features mpi "$@"

# The Python bindings, installed into a venv the way a user installs them (`pip install
# ./python`: maturin builds them against the crate just built), then their pytest suite on
# lavapipe with the validation layer. VOLSLICE_SKIP_PYTHON=1 leaves them out.
if [ "${VOLSLICE_SKIP_PYTHON:-0}" != 1 ]; then
    ensure_python_venv target/pyenv
    target/pyenv/bin/python -m pip install --quiet --disable-pip-version-check numpy pytest pillow pydicom nibabel
    target/pyenv/bin/python -m pip install --quiet --disable-pip-version-check ./python
    VOLSLICE_BIN="$PWD/target/release/volslice" target/pyenv/bin/python -m pytest -q python/tests
fi
