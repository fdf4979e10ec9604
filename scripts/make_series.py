#!/usr/bin/env python3
"""Writes T time points and C channels of N³ u8 voxels (unit spacing) for scripts/series_bench.sh
(a benchmark fixture; numpy): channel c is a ball falling off from its centre that orbits the
volume's centre, a quarter turn apart per channel, one T-th of a turn a time point. OUT.nii: a
5D NIfTI-1, dim[4] time and dim[5] the channels, as nibabel writes a vector series. OUT.zarr: an
OME-Zarr (NGFF 0.4 on Zarr v2, zarr-python), axes t, c, z, y, x, chunks of 1 × 1 × 64³.
    python3 scripts/make_series.py N T C OUT.nii|OUT.zarr"""
import struct
import sys

import numpy as np


def ball(n, times, c, t):
    coord = -1 + 2 * (np.arange(n) + 0.5) / n
    z, y, x = np.meshgrid(coord, coord, coord, indexing="ij")
    angle = 2 * np.pi * (t / times + c / 4)
    cx, cy = 0.35 * np.cos(angle), 0.35 * np.sin(angle)
    rho = 1 - np.sqrt((x - cx) ** 2 + (y - cy) ** 2 + z ** 2) / 0.5
    return np.round(255 * np.clip(rho, 0, 1)).astype(np.uint8)


def ome_zarr(n, times, channels, out):
    import shutil
    import zarr
    shutil.rmtree(out, ignore_errors=True)
    root = zarr.open_group(out, mode="w", zarr_format=2)
    array = root.create_array("0", shape=(times, channels, n, n, n), dtype=np.uint8,
                              chunks=(1, 1, 64, 64, 64))
    for t in range(times):
        for c in range(channels):
            array[t, c] = ball(n, times, c, t)
    space = {"type": "space", "unit": "micrometer"}
    root.attrs["multiscales"] = [{
        "version": "0.4",
        "name": "series",
        "axes": [{"name": "t", "type": "time", "unit": "second"}, {"name": "c", "type": "channel"},
                 {"name": "z", **space}, {"name": "y", **space}, {"name": "x", **space}],
        "datasets": [{"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [1.0, 1.0, 1.0, 1.0, 1.0]}]}],
    }]


def main():
    n, times, channels, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    if out.endswith(".zarr"):
        return ome_zarr(n, times, channels, out)
    header = bytearray(352)
    struct.pack_into("<i", header, 0, 348)
    for i, d in enumerate([5, n, n, n, times, channels, 1, 1]):
        struct.pack_into("<h", header, 40 + 2 * i, d)
    struct.pack_into("<hh", header, 70, 2, 8)  # DT_UNSIGNED_CHAR, 8 bits
    for i in range(8):
        struct.pack_into("<f", header, 76 + 4 * i, 1.0)
    struct.pack_into("<ff", header, 108, 352.0, 1.0)  # vox_offset, scl_slope
    header[344:348] = b"n+1\0"
    with open(out, "wb") as f:
        f.write(header)
        # NIfTI order: x fastest, then y, z, t, and the channels slowest.
        for c in range(channels):
            for t in range(times):
                f.write(ball(n, times, c, t).tobytes())


if __name__ == "__main__":
    main()
