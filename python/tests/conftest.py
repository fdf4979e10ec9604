"""Fixtures for the Python bindings' tests: the validation layer on (any message fails the
test that drew it), lavapipe where no other driver is named, and the `volslice` binary the
comparisons with the command line run."""

import os
import pathlib
import subprocess

# Before volslice is imported anywhere: every device a test opens has the validation layer.
os.environ["VOLSLICE_VALIDATION"] = "1"
LAVAPIPE = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"
if "VK_DRIVER_FILES" not in os.environ and os.path.exists(LAVAPIPE):
    os.environ["VK_DRIVER_FILES"] = LAVAPIPE

import numpy as np
import pytest

import volslice

REPO = pathlib.Path(__file__).resolve().parents[2]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(autouse=True)
def no_validation_messages():
    """Fails a test during which the validation layer said anything serious."""
    before = volslice._volslice.validation_message_count()
    yield
    after = volslice._volslice.validation_message_count()
    assert after == before, f"{after - before} Vulkan validation messages (printed above)"


@pytest.fixture(scope="session")
def cli():
    """Runs the `volslice` binary (VOLSLICE_BIN, else target/release/volslice)."""
    binary = os.environ.get("VOLSLICE_BIN", str(REPO / "target" / "release" / "volslice"))
    if not os.path.exists(binary):
        pytest.fail(f"{binary} is missing: run `cargo build --release` first")

    def run(*args):
        done = subprocess.run([binary, *map(str, args)], capture_output=True, text=True,
                              env={**os.environ, "VOLSLICE_VALIDATION": "1"})
        assert done.returncode == 0, f"volslice {' '.join(map(str, args))}:\n{done.stderr}"
        return done

    return run


def write_nrrd(path, array, spacing_zyx=(1.0, 1.0, 1.0)):
    """A (z, y, x) array as a raw little-endian NRRD, written by hand (no volslice code)."""
    types = {np.uint8: "uint8", np.uint16: "uint16", np.int16: "int16", np.float32: "float"}
    a = np.ascontiguousarray(array)
    z, y, x = a.shape
    sz, sy, sx = spacing_zyx
    header = (f"NRRD0004\ntype: {types[a.dtype.type]}\ndimension: 3\nsizes: {x} {y} {z}\n"
              f"spacings: {sx} {sy} {sz}\nendian: little\nencoding: raw\n\n")
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(a.astype(a.dtype.newbyteorder("<")).tobytes())


def read_png(path):
    """A PNG as a uint8 array (H, W, C), decoded by Pillow."""
    from PIL import Image
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def ball_and_noise(shape=(40, 36, 32), dtype=np.float32, seed=7):
    """A solid ball of value 200 in noise of 0..40: the example's synthetic volume."""
    z, y, x = np.indices(shape, dtype=np.float32)
    c = [(n - 1) / 2 for n in shape]
    r = np.sqrt(((z - c[0]) / shape[0]) ** 2 + ((y - c[1]) / shape[1]) ** 2 +
                ((x - c[2]) / shape[2]) ** 2)
    noise = np.random.default_rng(seed).random(shape, dtype=np.float32) * 40
    return (np.where(r < 0.35, 200.0, 0.0) + noise).astype(dtype)


def assert_not_blank(image, background=(0, 0, 0), share=0.05):
    """Guards a comparison against an empty picture: at least `share` of the pixels differ from
    the background."""
    rgb = np.asarray(image)[..., :3]
    drawn = np.any(rgb != np.array(background, dtype=np.uint8), axis=-1).mean()
    assert drawn >= share, f"only {drawn:.1%} of the image is drawn"
