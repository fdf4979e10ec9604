#!/usr/bin/env python3
"""Table 2's analog: median frame time of `volslice render --frames` at budgets that leave the
blocks 100 %, 47 % and 14 % of the raw voxel bytes (plus the fixed resources the plan reports),
in both modes, for each volume given. Prints one row per volume × mode × budget.

    python3 scripts/table2.py [--size 512] [--frames 20] VOLUME...
"""
import argparse, json, re, subprocess, sys, tempfile, os

def render(volume, mode, budget, size, frames, extra):
    with tempfile.TemporaryDirectory() as d:
        report = os.path.join(d, "r.json")
        cmd = ["./target/release/volslice", "render", volume, "--mode", mode, "--size", f"{size}x{size}",
               "--budget", f"{budget}B", "--frames", str(frames), "-o", os.path.join(d, "o.png"), "--report", report] + extra
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            sys.exit(f"{' '.join(cmd)}\n{out.stderr}")
        median = re.search(r"median gpu ([0-9.]+) ms", out.stdout) or re.search(r"median wall ([0-9.]+) ms", out.stdout)
        return float(median.group(1)) if median else None, json.load(open(report))

def main():
    p = argparse.ArgumentParser()
    p.add_argument("volumes", nargs="+")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--tf", default=None)
    a = p.parse_args()
    extra = ["--tf", a.tf] if a.tf else []
    print("volume | mode | blocks budget | total budget | median frame ms | peak | resident block bytes | per level | empty")
    for volume in a.volumes:
        info = subprocess.run(["./target/release/volslice", "info", volume], capture_output=True, text=True).stdout
        raw = int(re.search(r"\(([0-9]+) B\)", info).group(1))
        for mode in ["image", "object"]:
            _, probe = render(volume, mode, 1 << 34, 64, 0, extra)
            fixed = probe["blocks"]["fixed_bytes"]
            # The probe ran at 64×64: swap its target and readback for the real size.
            fixed += (a.size * a.size - 64 * 64) * 16 * 2
            for share in [1.0, 0.47, 0.14]:
                budget = fixed + int(share * raw)
                ms, r = render(volume, mode, budget, a.size, a.frames, extra)
                b = r["blocks"]
                print(f"{os.path.basename(volume)} | {mode} | {share:.0%} | {budget} | {ms} | {r['peak']} | {b['resident_bytes']} | {b['per_level']} | {b['empty']}")
                sys.stdout.flush()

main()
