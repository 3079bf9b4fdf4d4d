#!/usr/bin/env python3
"""Render time of orbit frames, several brickcast binaries side by side.

    python3 bench/orbit_ab.py BIN[,BIN...] STORE [orbit options...]

For 1 and 2 threads, twice (the binaries' order reversed the second time), runs
`brickcast orbit STORE --frames 90 --view 1,1,1 --size 512x512 --mode conventional` with each
binary and prints the median render time of the frames after the first two (the first reads
the store; a renderer may build per-session data on the second), with its ratio to the first
binary's. Used for the fused-brick experiment of issue 23 (docs/performance.md § Long segments).
"""
import json
import os
import statistics as st
import subprocess
import sys
import tempfile

bins = sys.argv[1].split(",")
store = sys.argv[2]
extra = sys.argv[3:]
tmp = tempfile.mkdtemp()
gif, stats = os.path.join(tmp, "o.gif"), os.path.join(tmp, "o.json")
res = {}
for rep in range(2):
    for t in ["1", "2"]:
        for b in bins if rep % 2 == 0 else bins[::-1]:
            subprocess.run([b, "orbit", store, "-o", gif, "--frames", "90", "--view", "1,1,1",
                            "--size", "512x512", "--mode", "conventional", "--threads", t,
                            "--stats-json", stats] + extra, check=True, capture_output=True)
            frames = json.load(open(stats))[2:]
            res.setdefault((b, t), []).extend(f["render_s"] for f in frames)
for t in ["1", "2"]:
    base = st.median(res[(bins[0], t)])
    for b in bins:
        m = st.median(res[(b, t)])
        print("threads %s  %s  median %.1f ms  ratio to the first %.3f" % (t, b, m * 1e3, m / base))
