#!/usr/bin/env python3
"""Prints criterion results as one Markdown table per group: every bench
with its mean time and throughput, and the ratio to the group's
single-threaded CPU run of the same size (the bench whose name has
`cpu-seq` or `scalar` in place of the backend). Run after
`cargo bench -p croquis-benches`; reads target/criterion (or the folder
given as the argument)."""
import json
import pathlib
import re
import sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/criterion")
BACKEND = re.compile(r"(cpu-seq|cpu-rayon|cpu-simd-rayon|cpu-simd|scalar-seq|scalar|rayon|simd|vulkan-kernel|vulkan)")
groups = {}
for est in sorted(root.glob("**/new/estimates.json")):
    parts = est.relative_to(root).parts[:-2]
    group, name = parts[0], "/".join(parts[1:])
    bench = json.loads((est.parent / "benchmark.json").read_text())
    mean = json.loads(est.read_text())["mean"]["point_estimate"]
    elements = (bench.get("throughput") or {}).get("Elements")
    size = BACKEND.sub("", name).strip("/_-")
    groups.setdefault(group, []).append((size, name, mean, elements))

for group, rows in groups.items():
    print(f"\n### {group}\n\n| bench | mean | Melem/s | × single-thread CPU |\n| --- | --- | --- | --- |")
    base = {}
    for size, name, mean, _ in rows:
        if re.search(r"cpu-seq|scalar", name):
            base.setdefault(size, mean)
    for size, name, mean, elements in sorted(rows):
        t = f"{mean / 1e6:.3f} ms" if mean >= 1e5 else f"{mean / 1e3:.1f} µs"
        rate = f"{elements / mean * 1e3:.1f}" if elements else "-"
        ratio = f"{base[size] / mean:.2f}" if size in base else "-"
        print(f"| {name} | {t} | {rate} | {ratio} |")
