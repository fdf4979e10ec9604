"""Renders a numpy array (a ball in noise) and a NIfTI file, and writes an orbit of PNGs of each.

    python examples/orbit.py [--nifti FILE.nii] [--frames 12] [--out orbit] [--budget 256MiB]

Without --nifti it writes a small NIfTI-1 file of its own first (a shell in a gradient), so
that it runs anywhere. Each frame turns the camera 360/N degrees about its up axis, as
`volslice render --orbit N` does; the volume's blocks stay resident between frames.
"""

import argparse
import pathlib
import struct

import numpy as np

import volslice


def ball_and_noise(n=96, seed=0):
    """A solid ball of value 200 in uniform noise of 0..40, shape (z, y, x) = (n, n, n)."""
    z, y, x = np.indices((n, n, n), dtype=np.float32) / (n - 1) - 0.5
    noise = np.random.default_rng(seed).random((n, n, n), dtype=np.float32) * 40
    return np.where(x * x + y * y + z * z < 0.35 ** 2, 200.0, 0.0).astype(np.float32) + noise


def write_nifti(path, array, spacing_zyx):
    """A (z, y, x) int16 array as a NIfTI-1 file (.nii), header and voxels, by hand."""
    z, y, x = array.shape
    header = bytearray(352)
    struct.pack_into("<i", header, 0, 348)                        # sizeof_hdr
    struct.pack_into("<8h", header, 40, 3, x, y, z, 1, 1, 1, 1)   # dim
    struct.pack_into("<hh", header, 70, 4, 16)                    # datatype int16, bitpix
    struct.pack_into("<8f", header, 76, 1, spacing_zyx[2], spacing_zyx[1], spacing_zyx[0],
                     1, 1, 1, 1)                                  # pixdim
    struct.pack_into("<f", header, 108, 352.0)                    # vox_offset
    header[344:348] = b"n+1\0"                                    # magic
    with open(path, "wb") as f:
        f.write(bytes(header))
        f.write(np.ascontiguousarray(array, dtype="<i2").tobytes())


def shell_in_gradient(n=80):
    """A spherical shell over a linear gradient, as int16 (a second, file-borne volume)."""
    z, y, x = np.indices((n, n, n), dtype=np.float32) / (n - 1) - 0.5
    r = np.sqrt(x * x + y * y + z * z)
    shell = np.where(np.abs(r - 0.3) < 0.05, 1000.0, 0.0)
    return (shell + 300.0 * (x + 0.5)).astype(np.int16)


def orbit(renderer, volume, folder, frames, **look):
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(frames):
        image = renderer.render(volume, azimuth=360.0 * k / frames, **look)
        image.save(folder / f"frame{k:03}.png")
    return image


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nifti", type=pathlib.Path, help="a NIfTI file (default: one made here)")
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("orbit"))
    parser.add_argument("--budget", default="256MiB")
    parser.add_argument("--size", type=int, nargs=2, default=(384, 384), metavar=("W", "H"))
    args = parser.parse_args()

    nifti = args.nifti
    if nifti is None:
        args.out.mkdir(parents=True, exist_ok=True)
        nifti = args.out / "shell.nii"
        write_nifti(nifti, shell_in_gradient(), spacing_zyx=(1.0, 1.0, 1.0))

    with volslice.Renderer(args.budget) as renderer:
        array = volslice.Volume(ball_and_noise())
        orbit(renderer, array, args.out / "array", args.frames, tf="ramp", shading=True,
              size=tuple(args.size))
        loaded = volslice.load(nifti)
        print(loaded)
        orbit(renderer, loaded, args.out / "nifti", args.frames, tf="viridis",
              size=tuple(args.size), clip_plane=(0, -1, 0, 0))
        report = renderer.report()
        print(f"resident: {report['held']} of {report['budget']} bytes "
              f"(peak {report['peak']}); gpu-allocator reserves {report['allocator_reserved']}")
    print(f"wrote {args.frames} frames each to {args.out / 'array'} and {args.out / 'nifti'}")


if __name__ == "__main__":
    main()
