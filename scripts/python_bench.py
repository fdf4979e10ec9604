"""The Python bindings' costs, measured (issue 37): the time a `Renderer.render` call takes
against the command line's `render --frames` median on the same voxels and scene, and the peak
resident set of a 1 GiB array rendered from Python.

    target/pyenv/bin/python scripts/python_bench.py [--frames 20] [--sides 256 512] [--big 1024]

Prints a Markdown table for docs/benchmarks.md. Run it with the venv that scripts/test.sh
makes (it has volslice installed) and the release binary built.
"""

import argparse
import json
import os
import pathlib
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
BINARY = REPO / "target" / "release" / "volslice"


def ball_and_noise(n, dtype=np.uint8, seed=0):
    """A ball of 200 in noise of 0..40, (n, n, n), made a slab at a time (no n³ temporaries)."""
    out = np.empty((n, n, n), dtype=dtype)
    rng = np.random.default_rng(seed)
    c = (n - 1) / 2
    y, x = np.ogrid[:n, :n]
    for k in range(n):
        r2 = ((x - c) ** 2 + (y - c) ** 2 + (k - c) ** 2) / n ** 2
        out[k] = np.where(r2 < 0.35 ** 2, 200, 0) + rng.integers(0, 40, (n, n))
    return out


def write_nrrd(path, a):
    z, y, x = a.shape
    with open(path, "wb") as f:
        f.write(f"NRRD0004\ntype: uint8\ndimension: 3\nsizes: {x} {y} {z}\nencoding: raw\n\n".encode())
        f.write(a.tobytes())


def cli_median(path, frames, budget, size):
    out = subprocess.run([str(BINARY), "render", str(path), "--tf", "ramp", "--budget", budget,
                          "--size", size, "--frames", str(frames), "-o",
                          str(pathlib.Path(tempfile.gettempdir()) / "pybench.png")],
                         capture_output=True, text=True, check=True)
    return float(re.search(r"median wall ([0-9.]+) ms", out.stdout).group(1))


def python_medians(volume, frames, budget, size):
    import volslice
    w, h = map(int, size.split("x"))
    with volslice.Renderer(budget) as r:
        r.render(volume, tf="ramp", size=(w, h))  # planned and resident first, as the CLI's
        times = []
        for k in range(frames):
            t = time.perf_counter()
            r.render(volume, tf="ramp", size=(w, h), azimuth=360.0 * k / frames)
            times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def big_rss(n, budget):
    """Peak RSS (MiB) after making an n³ u8 array, and after rendering it (in a fresh process)."""
    code = f"""
import resource, sys, numpy as np
sys.path.insert(0, {str(REPO / 'scripts')!r})
from python_bench import ball_and_noise
import volslice
a = ball_and_noise({n})
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
v = volslice.Volume(a)
with volslice.Renderer({budget!r}) as r:
    r.render(v, tf="ramp", size=(512, 512))
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(before // 1024, after // 1024, v._inner.shares_array)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.split()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--sides", type=int, nargs="*", default=[256, 512])
    p.add_argument("--big", type=int, default=1024)
    p.add_argument("--budget", default="1GiB")
    p.add_argument("--size", default="512x512")
    a = p.parse_args()
    import volslice
    print(f"| volume | `render --frames {a.frames}` median wall (ms) | `Renderer.render` median (ms) | per call over the CLI (ms) | ratio |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.sides:
            array = ball_and_noise(n)
            path = pathlib.Path(tmp) / f"ball{n}.nrrd"
            write_nrrd(path, array)
            cli = cli_median(path, a.frames, a.budget, a.size)
            py = python_medians(volslice.Volume(array), a.frames, a.budget, a.size)
            print(f"| {n}³ u8 ball in noise | {cli:.1f} | {py:.1f} | {py - cli:+.1f} | {py / cli:.2f} |")
    if a.big:
        before, after, shared = big_rss(a.big, "256MiB")
        gib = a.big ** 3 / 2 ** 30
        with tempfile.TemporaryDirectory() as tmp:
            path, report = pathlib.Path(tmp) / "big.nrrd", pathlib.Path(tmp) / "report.json"
            write_nrrd(path, ball_and_noise(a.big))
            subprocess.run([str(BINARY), "render", str(path), "--tf", "ramp", "--budget", "256MiB",
                            "--size", "512x512", "-o", str(pathlib.Path(tmp) / "big.png"),
                            "--report", str(report)], capture_output=True, check=True)
            cli_rss = json.loads(report.read_text())["peak_rss"] // 2 ** 20
        print(f"\n| {a.big}³ u8 ({gib:.2f} GiB), 512x512 under 256MiB | peak RSS (MiB) |")
        print("|---|---|")
        print(f"| Python: after making the array | {before} |")
        print(f"| Python: after `Volume(array)` and a render (read in place: {shared}) | {after} |")
        print(f"| `volslice render` of the same voxels as NRRD | {cli_rss} |")


if __name__ == "__main__":
    main()
