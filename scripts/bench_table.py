#!/usr/bin/env python3
"""Prints criterion results (target/criterion) as one Markdown table per
group: each size's backends side by side, with throughput and the ratio to
the single-threaded CPU reference. Run after `cargo bench -p croquis-benches`."""
import json
import pathlib
import sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/criterion")
rows = {}
for est in sorted(root.glob("*/*/*/new/estimates.json")):
    group, backend, size = est.parts[-5], est.parts[-4], est.parts[-3]
    bench = json.loads((est.parent / "benchmark.json").read_text())
    mean_ns = json.loads(est.read_text())["mean"]["point_estimate"]
    elements = (bench.get("throughput") or {}).get("Elements")
    rows.setdefault(group, {}).setdefault(size, {})[backend] = (mean_ns, elements)

for group, sizes in rows.items():
    print(f"\n### {group}\n")
    print("| size | backend | time | Melem/s | × cpu-seq |")
    print("| --- | --- | --- | --- | --- |")
    for size, backends in sizes.items():
        base = backends.get("cpu-seq", (None, None))[0]
        for backend, (ns, elements) in sorted(backends.items()):
            rate = f"{elements / ns * 1e3:.1f}" if elements else "-"
            ratio = f"{base / ns:.2f}" if base else "-"
            t = f"{ns / 1e6:.3f} ms" if ns >= 1e5 else f"{ns / 1e3:.1f} µs"
            print(f"| {size} | {backend} | {t} | {rate} | {ratio} |")
