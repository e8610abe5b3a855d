#!/usr/bin/env python3
"""The vocabulary-density table of docs/BENCHMARKS.md from scripts/density_sweep.sh's records.

Per query set and density: the default method's and the paper preset's localized / (0.25 m, 2 deg)
counts in both focal modes, the full-descriptor baseline's, and the compact model's bytes as a
share of the full-descriptor representation's (the memory each method reports).
Usage: density_table.py RECORDS.jsonl [RECORDS.jsonl ...]
"""
import json
import sys
from collections import defaultdict


def main(paths):
    cells = defaultdict(dict)
    for path in paths:
        with open(path) as f:
            for line in f:
                r = json.loads(line)
                cells[(r["scene"], float(r["value"]))][(r["method"], r["focal"])] = r
    print("| set | per word | full known | full unknown | paper known | paper unknown "
          "| full desc. unknown | CPF bytes | full-desc. bytes | CPF / full desc. |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (scene, value), row in sorted(cells.items()):
        def hits(method, focal):
            r = row.get((method, focal))
            return f'{r["num_localized"]} / {r["num_within_025m_2deg"]}' if r else "-"
        cpf = row[("full", "known")]["model_bytes"]
        full_desc = row[("full_descriptors", "known")]["model_bytes"]
        print(f"| {scene} | {value:g} | {hits('full', 'known')} | {hits('full', 'unknown')} "
              f"| {hits('paper', 'known')} | {hits('paper', 'unknown')} "
              f"| {hits('full_descriptors', 'unknown')} | {cpf:,} | {full_desc:,} "
              f"| {cpf / full_desc:.3f} |")
    print("\nCells: localized / within (0.25 m, 2 deg); queries: castle-P30 6, castle-P19 9, "
          "fountain 2, south_building 32.")


if __name__ == "__main__":
    main(sys.argv[1:])
