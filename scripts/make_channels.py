#!/usr/bin/env python3
"""Writes N³ MetaImages of 1 to 4 interleaved u8 channels for scripts/channels_bench.sh (a
benchmark fixture, stdlib only): offset balls falling off from their centres and a
Marschner-Lobb, the channels of tests/channels.rs at a benchmark's size.
    python3 scripts/make_channels.py N CHANNELS OUT.mha"""
import math
import sys


def ball(cx, cy, cz, r):
    return lambda x, y, z: 1.0 - math.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) / r


def marschner_lobb(x, y, z):
    rho = math.cos(2 * math.pi * 6 * math.cos(math.pi * math.sqrt(x * x + y * y) / 2))
    return (1 - math.sin(math.pi * z / 2) + 0.25 * (1 + rho)) / 2.5


FIELDS = [ball(-0.3, 0.15, 0.0, 0.8), ball(0.3, -0.15, 0.1, 0.7), marschner_lobb,
          ball(0.0, 0.4, -0.4, 0.5)]


def main():
    n, channels, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    fields = FIELDS[:channels]
    coord = [-1 + 2 * (i + 0.5) / n for i in range(n)]
    data = bytearray()
    for z in coord:
        for y in coord:
            for x in coord:
                for f in fields:
                    data.append(round(255 * min(max(f(x, y, z), 0.0), 1.0)))
    header = (f"ObjectType = Image\nNDims = 3\nDimSize = {n} {n} {n}\n"
              f"ElementNumberOfChannels = {channels}\nElementType = MET_UCHAR\n"
              "ElementDataFile = LOCAL\n")
    with open(out, "wb") as f:
        f.write(header.encode() + bytes(data))


if __name__ == "__main__":
    main()
