#!/usr/bin/env python3
"""Tables and plot of the raster studies from compare.sh's results.jsonl.

usage: plot.py RESULTS.jsonl OUT.png
Prints the Markdown tables (median over rounds of each run's median frame time, with
llvmpipe from the same rounds) and draws frame time against triangles for both studies.
Needs matplotlib (pip install matplotlib).
"""
import json
import statistics
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    results, out = sys.argv[1], sys.argv[2]
    runs = defaultdict(lambda: defaultdict(list))
    tris, diffs = {}, {}
    for line in open(results):
        r = json.loads(line)
        if r["who"] == "imgdiff":
            diffs[r["input"]] = r["result"]
            continue
        runs[r["input"]][r["who"]].append(r["result"]["median_ms"])
        tris[r["input"]] = r["result"]["tris"]

    def row(name):
        ours = statistics.median(runs[name]["konstrukt"])
        peer = statistics.median(runs[name]["llvmpipe"])
        return tris[name], ours, peer

    series = {}
    for study, label in (("spheres", "spheres"), ("cubes", "cubes")):
        names = sorted((n for n in runs if n.startswith(study + ":")), key=lambda n: int(n.split(":")[1]))
        print(f"\n| {label} | triangles | konstrukt ms | llvmpipe ms | konstrukt / llvmpipe |")
        print("|---:|---:|---:|---:|---:|")
        pts = []
        for n in names:
            t, o, p = row(n)
            pts.append((t, o, p))
            print(f"| {n.split(':')[1]} | {t:,} | {o:.2f} | {p:.2f} | {o / p:.2f} |")
        series[study] = pts
    if "bunny" in runs:
        t, o, p = row("bunny")
        print(f"\n| Stanford bunny | {t:,} | {o:.2f} | {p:.2f} | {o / p:.2f} |")

    print("\n| input | mask IoU | mean abs diff (fg) | max abs diff | pixels > 8 (%) |")
    print("|---|---:|---:|---:|---:|")
    for name, d in diffs.items():
        print(f"| {name} | {d['mask_iou']:.6f} | {d['mean_abs_diff_fg']:.4f} | {d['max_abs_diff']} | {d['pct_pixels_over_8']:.4f} |")

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), dpi=100)
    for ax, (study, pts) in zip(axes, series.items()):
        t = [p[0] for p in pts]
        ax.plot(t, [p[1] for p in pts], "o-", label="konstrukt-raster")
        ax.plot(t, [p[2] for p in pts], "s--", label="Mesa llvmpipe")
        ax.set_xscale("log")
        ax.set_xlabel("triangles")
        ax.set_ylabel("median frame time (ms)")
        ax.set_title(f"{study}, 1280×720")
        ax.set_ylim(bottom=0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(out)


if __name__ == "__main__":
    main()
