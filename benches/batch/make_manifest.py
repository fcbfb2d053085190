#!/usr/bin/env python3
"""Writes a croquis batch manifest (JSON) of N trajectory jobs over the two
CMU clips (limb ends x intervals x offsets), and the same jobs as one
`croquis trajectory` argument list per line, for the per-process loop.

    make_manifest.py DATA_DIR N MANIFEST.json ARGS.txt
"""
import json
import sys

data, n, manifest, args_file = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
ends = ["LeftWrist", "RightWrist", "LeftAnkle", "RightAnkle", "Head"]
clips = [("walk", "bvh/cmu_131_01_start_walk_stop.bvh", [(200, 260), (400, 460), (600, 660)]),
         ("hop", "bvh/cmu_131_03_start_hop_stop.bvh", [(100, 160), (500, 560), (800, 860)])]
offsets = [(0, -40), (15, -25), (-20, 10), (25, 5), (-10, -30), (5, 20), (30, -10)]
jobs, lines = [], []
combos = []
for name, path, intervals in clips:
    for end in ends:
        for first, last in intervals:
            for dx, dy in offsets:
                combos.append((name, path, end, first, last, dx, dy))
for k, (name, path, end, first, last, dx, dy) in enumerate(combos[:n]):
    job_id = f"{k:04d}-{name}-{end}-{first}"
    jobs.append({"id": job_id, "input": f"{data}/{path}", "output": f"{job_id}.bvh",
                 "edits": [{"kind": "trajectory", "controllers": [end], "first": first,
                            "last": last, "offset": [dx, dy]}]})
    lines.append(f"{data}/{path} --controller {end} --first {first} --last {last} --offset {dx},{dy}")
if len(jobs) < n:
    sys.exit(f"only {len(jobs)} distinct jobs")
with open(manifest, "w") as f:
    json.dump({"jobs": jobs}, f, indent=1)
with open(args_file, "w") as f:
    f.write("\n".join(lines) + "\n")
