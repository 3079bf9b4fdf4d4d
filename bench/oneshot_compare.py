#!/usr/bin/env python3
"""Compares two brickcast binaries on one render, each run as a fresh process, in interleaved
pairs: wall time of the whole process and the renderer's `total time`, median (min-max), and
the per-pair ratio B/A.

Usage: oneshot_compare.py BIN_A BIN_B STORE PAIRS [render options...]
e.g.   oneshot_compare.py brickcast-base target/release/brickcast big.bcs 11 \
           --size 512x512 --view 1,1,1 --tf docs/examples/phantom-u16.tf
Run it under bench/quiet.py on a shared machine."""
import re, statistics, subprocess, sys, time

a, b, store, pairs, *extra = sys.argv[1:]
bins = {"A": a, "B": b}
args = ["render", store, "-o", "/tmp/oneshot_compare.png", "--stats", *extra]
res = {k: {"wall": [], "total": []} for k in bins}
for i in range(int(pairs)):
    for k in ("A", "B") if i % 2 == 0 else ("B", "A"):
        t = time.perf_counter()
        p = subprocess.run([bins[k], *args], capture_output=True, text=True)
        wall = time.perf_counter() - t
        if p.returncode != 0:
            sys.exit(f"{bins[k]} failed: {p.stderr.strip()}")
        m = re.search(r"total time\s+([\d.]+)", p.stdout + p.stderr)
        res[k]["wall"].append(wall)
        res[k]["total"].append(float(m.group(1)))
for k in bins:
    for q in ("wall", "total"):
        v = res[k][q]
        print(f"{k} {q}: median {statistics.median(v):.3f} s (min {min(v):.3f}, max {max(v):.3f})")
r = [y / x for x, y in zip(res["A"]["wall"], res["B"]["wall"])]
print(f"ratio B/A of wall per pair: median {statistics.median(r):.3f} (min {min(r):.3f}, max {max(r):.3f})")
