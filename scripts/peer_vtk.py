#!/usr/bin/env python3
"""The peer of `volslice bench` (issue 15; optional, outside CI): times VTK's
vtkFixedPointVolumeRayCastMapper (`--mapper cpu`) or vtkGPUVolumeRayCastMapper (`--mapper gpu`,
OpenGL: on a machine without a GPU, Mesa's llvmpipe under Xvfb) on the bench scene and writes
VTK's frame 0, after the timed orbit its frame of the bench view turned 30° about +y (`--out`
with `-30` before `.png`), the volslice scene file of frame 0, and (`--json`) the figures that
`volslice bench --peer` scores against the bench's own CPU references and compares its rows with.

    python3 -m venv venv && venv/bin/pip install vtk numpy
    xvfb-run -a venv/bin/python scripts/peer_vtk.py VOLUME.nrrd [--mapper cpu|gpu]
        [--frames 40] [--size 512] [--out vtk.png] [--scene scene.json] [--json vtk.json]
    volslice bench VOLUME.nrrd --peer vtk.json ...
    # or by hand:
    cargo run --release --example reference -- scene.json reference.png 0.25
    cargo run --release --example psnr -- vtk.png reference.png

The scene is the bench's: 512×512, 30° field of view, the eye on +z at h + h/(0.8·tan 15°) (h half
the largest side) looking at the origin with +y up, an orbit about +y; TF `ramp` over the data's
range, its opacity per smallest spacing (ScalarOpacityUnitDistance); one sample per smallest
spacing, one ray per pixel (AutoAdjustSampleDistances off, ImageSampleDistance 1); the volume
centred on the origin with voxel centres where volslice puts them. Reads attached NRRDs (raw or
gzip) with numpy, so that VTK's own reader is not a second variable.
"""

import argparse
import gzip
import json
import math
import os
import statistics
import time

import numpy as np
import vtk
from vtk.util import numpy_support

RAMP = [[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.1, 0.1, 0.1, 0.0], [1.0, 1.0, 1.0, 1.0, 0.6]]
TYPES = {
    "uint8": np.uint8, "unsigned char": np.uint8, "uchar": np.uint8,
    "int16": np.int16, "short": np.int16, "uint16": np.uint16, "unsigned short": np.uint16,
    "float": np.float32, "int8": np.int8, "signed char": np.int8,
}


def read_nrrd(path):
    """(voxels as a (z, y, x) array, spacing (x, y, z)) of an attached NRRD."""
    raw = open(path, "rb").read()
    end = raw.index(b"\n\n")
    fields = {}
    for line in raw[:end].decode("latin-1").splitlines()[1:]:
        if line.startswith("#") or ":=" in line or ":" not in line:
            continue
        key, value = line.split(":", 1)
        fields[key.strip()] = value.strip()
    sizes = [int(s) for s in fields["sizes"].split()]
    spacing = [float(s) for s in fields.get("spacings", "1 1 1").split()]
    data = raw[end + 2:]
    if fields.get("encoding") == "gzip":
        data = gzip.decompress(data)
    dtype = np.dtype(TYPES[fields["type"]])
    dtype = dtype.newbyteorder(">" if fields.get("endian") == "big" else "<")
    voxels = np.frombuffer(data, dtype=dtype, count=int(np.prod(sizes)))
    return voxels.reshape(sizes[::-1]).astype(dtype.newbyteorder("=")), spacing


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("volume")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--out", default="vtk.png")
    parser.add_argument("--scene", default="scene.json")
    parser.add_argument("--mapper", choices=["cpu", "gpu"], default="cpu")
    parser.add_argument("--json", help="write the figures for `volslice bench --peer` here")
    args = parser.parse_args()

    voxels, spacing = read_nrrd(args.volume)
    dims = voxels.shape[::-1]
    lo, hi = float(voxels.min()), float(voxels.max())
    extent = [d * s for d, s in zip(dims, spacing)]
    image = vtk.vtkImageData()
    image.SetDimensions(*dims)
    image.SetSpacing(*spacing)
    # volslice's contract: the box [-E/2, E/2], voxel i's centre at -E/2 + (i + 1/2) s.
    image.SetOrigin(*[-e / 2 + s / 2 for e, s in zip(extent, spacing)])
    array = numpy_support.numpy_to_vtk(voxels.ravel(order="C"), deep=True)
    image.GetPointData().SetScalars(array)

    colour = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    for v, r, g, b, a in RAMP:
        x = lo + v * (hi - lo)
        colour.AddRGBPoint(x, r, g, b)
        opacity.AddPoint(x, a)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(colour)
    prop.SetScalarOpacity(opacity)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    smallest = min(spacing)
    prop.SetScalarOpacityUnitDistance(smallest)

    if args.mapper == "cpu":
        mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    else:
        mapper = vtk.vtkGPUVolumeRayCastMapper()
        # Jittering would add noise that the reference does not have.
        mapper.SetUseJittering(0)
    mapper.SetInputData(image)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetSampleDistance(smallest)
    mapper.SetImageSampleDistance(1.0)
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    renderer = vtk.vtkRenderer()
    renderer.AddVolume(volume)
    renderer.SetBackground(0, 0, 0)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(args.size, args.size)
    window.AddRenderer(renderer)
    h = max(extent) / 2
    d = h + h / (0.8 * math.tan(math.radians(15)))
    camera = renderer.GetActiveCamera()
    camera.SetPosition(0, 0, d)
    camera.SetFocalPoint(0, 0, 0)
    camera.SetViewUp(0, 1, 0)
    camera.SetViewAngle(30)
    renderer.ResetCameraClippingRange()

    def grab(path):
        grabber = vtk.vtkWindowToImageFilter()
        grabber.SetInput(window)
        grabber.Update()
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(path)
        writer.SetInputConnection(grabber.GetOutputPort())
        writer.Write()

    times = []
    for k in range(args.frames):
        start = time.perf_counter()
        window.Render()
        # The GPU mapper returns before OpenGL has drawn: the frame ends when it has.
        window.WaitForCompletion()
        times.append((time.perf_counter() - start) * 1000)
        if k == 0:
            grab(args.out)
        camera.Azimuth(360 / args.frames)
        renderer.ResetCameraClippingRange()
    # The bench's second view (bench::OBLIQUE_DEG): the eye turned 30° about +y, towards +x.
    turn = math.radians(30)
    camera.SetPosition(d * math.sin(turn), 0, d * math.cos(turn))
    camera.SetFocalPoint(0, 0, 0)
    camera.SetViewUp(0, 1, 0)
    renderer.ResetCameraClippingRange()
    window.Render()
    window.WaitForCompletion()
    oblique = os.path.splitext(args.out)[0] + "-30.png"
    grab(oblique)
    scene = {
        "volume": args.volume,
        "tf": "ramp",
        "image": [args.size, args.size],
        "camera": {"eye": [0, 0, d], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y_deg": 30},
        "step_voxels": 1.0,
    }
    with open(args.scene, "w") as f:
        json.dump(scene, f, indent=2)
    # Frame 0 builds the mapper's tables (and uploads the volume): the median is over the
    # frames after it.
    median = statistics.median(times[1:] or times)
    name = f"VTK {vtk.vtkVersion.GetVTKVersion()} {mapper.GetClassName()}"
    print(
        f"{name} on {args.volume}: {dims[0]}x{dims[1]}x{dims[2]}, "
        f"{args.frames} frames at {args.size}², median {median:.1f} ms "
        f"(frame 0 {times[0]:.1f} ms); frame 0 in {args.out}, its scene in {args.scene}"
    )
    if args.json:
        out_dir = os.path.dirname(os.path.abspath(args.json))
        figures = {
            "peer": name,
            "volume": args.volume,
            "size": args.size,
            "median_ms": median,
            "frame0": os.path.relpath(os.path.abspath(args.out), out_dir),
            "frame_oblique": os.path.relpath(os.path.abspath(oblique), out_dir),
        }
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)


if __name__ == "__main__":
    main()
