#!/usr/bin/env python3
"""Prints, as a Markdown table, the marched and the single-pass rows of `volslice bench
--report` files side by side: for each volume, step and budget, each drawing's wall and GPU
median, the single pass's wall time over the marched one's, and each one's PSNR (frame 0, and
the view turned 30°). Used by docs/benchmarks.md's single-pass table:

    python3 scripts/drawings_table.py REPORT.json…
"""
import json
import os
import sys


def main(paths):
    print("| volume | step | budget | marched wall (GPU) ms | single pass wall (GPU) ms | single / marched (wall) | PSNR marched → single pass dB (30°) |")
    print("|---|---|---|---|---|---|---|")
    for path in paths:
        with open(path) as f:
            rows = json.load(f)
        name = os.path.basename(path).removesuffix(".json")
        by = {}
        for r in rows:
            by[(r["drawing"], r["step"], r["budget_share"])] = r
        keys = sorted({(s, b) for (_, s, b) in by}, key=lambda k: (-k[1], k[0]))
        for step, budget in keys:
            m, s = by.get(("marched", step, budget)), by.get(("single-pass", step, budget))
            if not m or not s:
                continue
            print(
                f"| {name} | {step:g} | {budget * 100:.0f} % "
                f"| {m['wall_ms_median']:.1f} ({m['gpu_ms_median']:.1f}) "
                f"| {s['wall_ms_median']:.1f} ({s['gpu_ms_median']:.1f}) "
                f"| {s['wall_ms_median'] / m['wall_ms_median']:.2f}× "
                f"| {m['psnr_db']:.2f} ({m['psnr_oblique_db']:.2f}) → {s['psnr_db']:.2f} ({s['psnr_oblique_db']:.2f}) |"
            )
            name = ""


if __name__ == "__main__":
    main(sys.argv[1:])
