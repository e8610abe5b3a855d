#!/usr/bin/env python3
# Usage: python3 scripts/compare_hard_records.py OLD_DIR NEW_DIR [MERGED.jsonl OLD_LABEL NEW_LABEL
#        [METHOD ...]]  (two CPFLOC_HARD_DIR of scripts/hard_benchmarks.sh, e.g. a build-flag A/B;
# docs/BENCHMARKS.md "Integer centroids", "Vocabulary density"). With MERGED.jsonl: the common
# cells' records of both runs (of METHOD ... only, when given) with the run's label appended to
# each method name, for `cpfloc curves --records MERGED.jsonl` (one curve per method and run).
"""Hard-benchmark records of two runs side by side, matched by cell (scene, knob, value, focal)
and method: the cells where full CPF is more than 2 points below the full-descriptor baseline in
each run, and per method the mean change of the localized share, the cells that moved by more
than 2 points and the largest changes either way."""
import json, sys, collections
def load(d):
    cells = {}
    for name in ("records_synth.jsonl", "records_south.jsonl"):
        try:
            for line in open(f"{d}/{name}"):
                r = json.loads(line)
                cells[(r["scene"], r["knob"], r["value"], r["focal"], r["method"])] = r
        except FileNotFoundError:
            pass
    return cells
old, new = load(sys.argv[1]), load(sys.argv[2])
common = sorted(set(old) & set(new), key=str)
if len(sys.argv) > 3:
    merged_path, labels, keep = sys.argv[3], sys.argv[4:6], set(sys.argv[6:])
    with open(merged_path, "w") as merged:
        for cells, label in zip((old, new), labels):
            for k in common:
                if keep and k[4] not in keep: continue
                r = dict(cells[k], method=f"{k[4]}_{label}")
                merged.write(json.dumps(r) + "\n")
print(f"records: old {len(old)}, new {len(new)}, common {len(common)}")
def below(cells, keys):
    out = []
    for k in keys:
        if k[4] != "full": continue
        b = cells.get(k[:4] + ("full_descriptors",))
        if b is None: continue
        gap = 100 * (b["localized_share"] - cells[k]["localized_share"])
        if gap > 2: out.append((k[:4], 100 * cells[k]["localized_share"], 100 * b["localized_share"]))
    return out
newkeys = [k for k in new]
oldkeys = [k for k in common]
print("cells where full CPF is > 2 points below the baseline:")
print("  old (common cells):", below(old, oldkeys) or "none")
print("  new (all cells):   ", below(new, newkeys) or "none")
n_full = sum(1 for k in new if k[4] == "full" and k[:4] + ("full_descriptors",) in new)
print(f"  new cells with both methods: {n_full}")
deltas = collections.defaultdict(list)
for k in common:
    d = 100 * (new[k]["localized_share"] - old[k]["localized_share"])
    deltas[k[4]].append((d, k[:4], 100 * old[k]["localized_share"], 100 * new[k]["localized_share"]))
print("per method: cells, mean change (points), cells up / down by > 2, largest changes")
for m, ds in sorted(deltas.items()):
    mean = sum(d for d, *_ in ds) / len(ds)
    up = sum(1 for d, *_ in ds if d > 2); down = sum(1 for d, *_ in ds if d < -2)
    ds.sort(key=lambda t: t[0])
    print(f"  {m:22s} {len(ds):4d} {mean:+6.2f}  up {up:3d} down {down:3d}  worst {ds[0][0]:+.0f} {ds[0][1]} ({ds[0][2]:.0f}->{ds[0][3]:.0f})  best {ds[-1][0]:+.0f} {ds[-1][1]} ({ds[-1][2]:.0f}->{ds[-1][3]:.0f})")
# The within share too, for full and baseline.
for m in ("full", "full_descriptors"):
    ds = [100 * (new[k]["within_share"] - old[k]["within_share"]) for k in common if k[4] == m]
    if ds: print(f"within share, {m}: mean change {sum(ds)/len(ds):+.2f} points over {len(ds)} cells")
