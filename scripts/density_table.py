#!/usr/bin/env python3
"""The vocabulary-density tables of docs/BENCHMARKS.md from scripts/density_sweep.sh's records.

Per query set, density and method: localized / within (0.25 m, 2 deg) with a known and with an
unknown focal, summed over the methods that differ only by a RANSAC seed (names ending in _s<N>,
configs/density_seed_methods.txt), and the compact model's bytes as a share of the
full-descriptor representation's when the run has a full_descriptors method.
Usage: density_table.py RECORDS.jsonl [RECORDS.jsonl ...]
"""
import json
import re
import sys
from collections import defaultdict


def main(paths):
    counts = defaultdict(lambda: [0, 0, 0])  # (scene, value, method, focal) -> queries, loc, within
    model_bytes = {}  # (scene, value, method) -> bytes
    engines = {}  # method -> engine
    for path in paths:
        with open(path) as f:
            for line in f:
                r = json.loads(line)
                value = float(r["value"])
                method = re.sub(r"_s\d+$", "", r["method"])
                c = counts[(r["scene"], value, method, r["focal"])]
                c[0] += r["num_queries"]
                c[1] += r["num_localized"]
                c[2] += r["num_within_025m_2deg"]
                model_bytes[(r["scene"], value, method)] = r["model_bytes"]
                engines[method] = r["engine"]
    print("| set | per word | method | known focal | unknown focal | model bytes | / full desc. |")
    print("|---|---|---|---|---|---|---|")
    rows = sorted({k[:3] for k in counts})
    for scene, value, method in rows:
        cells = []
        for focal in ("known", "unknown"):
            c = counts.get((scene, value, method, focal))
            cells.append(f"{c[1]} / {c[2]} of {c[0]}" if c else "-")
        own = model_bytes[(scene, value, method)]
        base = next((b for (s, v, m), b in model_bytes.items()
                     if (s, v) == (scene, value) and engines[m] == "full_descriptors"), None)
        share = f"{own / base:.3f}" if base else "-"
        print(f"| {scene} | {value:g} | {method} | {cells[0]} | {cells[1]} | {own:,} | {share} |")
    print("\nCells: localized / within (0.25 m, 2 deg) of the queries (summed over seeds).")


if __name__ == "__main__":
    main(sys.argv[1:])
