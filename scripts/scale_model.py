"""The compositing model of docs/scale.md (issue 38): frame time of sort-last rendering at N
ranks, as render + composite, for volslice's ordered tree reduce and for binary swap with a
gather, taken to 1,024 ranks and 8K images. Every input is a flag; the defaults are said in
docs/scale.md (the per-pixel cost of "over" is measured by scripts/distributed_bench.sh).

    python3 scripts/scale_model.py --over-ns 1.6 --render-s 10 --bandwidth-gbs 25
"""

import argparse
import math

IMAGES = {"1080p": (1920, 1080), "4K": (3840, 2160), "8K": (7680, 4320)}


def tree(n, pixels, bytes_px, over_s, bw, lat):
    """MPI_Reduce as a binomial tree: ⌈log2 N⌉ rounds, each a whole image sent and composited."""
    rounds = math.ceil(math.log2(n)) if n > 1 else 0
    return rounds * (lat + pixels * bytes_px / bw + pixels * over_s)


def binary_swap(n, pixels, bytes_px, over_s, bw, lat, active=1.0):
    """Binary swap (log2 N rounds of halving tiles) and a gather of the tiles to rank 0;
    `active` is the share of a round's pixels that are not empty, which are all that an
    active-pixel encoding sends and composites (1 without compression)."""
    rounds = math.ceil(math.log2(n)) if n > 1 else 0
    swap = sum(lat + active * pixels * (bytes_px / bw + over_s) / 2 ** (k + 1)
               for k in range(rounds))
    gather = (n - 1) / n * pixels * 4 / bw + (lat if n > 1 else 0)  # the tiles as RGBA8
    return swap + gather


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--over-ns", type=float, required=True, help="'over' per pixel, ns (measured)")
    p.add_argument("--render-s", type=float, default=10.0, help="one rank's render of the whole frame, s")
    p.add_argument("--bandwidth-gbs", type=float, default=25.0, help="per link, GB/s (HDR InfiniBand)")
    p.add_argument("--latency-us", type=float, default=2.0)
    p.add_argument("--bytes-per-pixel", type=int, default=16, help="16: f32 RGBA, as volslice sends")
    a = p.parse_args()
    bw, lat, over = a.bandwidth_gbs * 1e9, a.latency_us * 1e-6, a.over_ns * 1e-9
    print(f"| image | ranks | render (s) | tree reduce (s) | binary swap (s) | binary swap, empty pixels compressed (s) |")
    print("|---|---|---|---|---|---|")
    for name, (w, h) in IMAGES.items():
        px = w * h
        for n in (2, 8, 64, 256, 1024):
            render = a.render_s / n
            # A region's screen footprint is about N^(-2/3) of the image: the share a round's
            # active-pixel encoding sends, at most all of it.
            active = min(1.0, n ** (-2 / 3) * 4)
            print(f"| {name} | {n} | {render:.3f} | {tree(n, px, a.bytes_per_pixel, over, bw, lat):.3f} | "
                  f"{binary_swap(n, px, a.bytes_per_pixel, over, bw, lat):.3f} | "
                  f"{binary_swap(n, px, a.bytes_per_pixel, over, bw, lat, active):.3f} |")
    for name, (w, h) in IMAGES.items():
        px = w * h
        cross = lambda f: next((n for n in (2 ** k for k in range(1, 21)) if a.render_s / n < f(n)), None)
        t = cross(lambda n: tree(n, px, a.bytes_per_pixel, over, bw, lat))
        b = cross(lambda n: binary_swap(n, px, a.bytes_per_pixel, over, bw, lat))
        print(f"\n{name}: compositing sets the frame time from {t} ranks (tree reduce), "
              f"{b} ranks (binary swap)", end="")
    print()


if __name__ == "__main__":
    main()
