#!/usr/bin/env python3
"""Two brickcast binaries' memory-resident kernel speed, in interleaved rounds.

    python3 bench/kernel_ab.py BEFORE AFTER ROUNDS [brickcast bench kernel options...]

e.g. `python3 bench/quiet.py python3 bench/kernel_ab.py /tmp/before target/release/brickcast 5
--phantoms 256 --kernels avx2,avx2-loads --threads 1 --runs 5 --data ../shared/data`. Both
binaries need the `bench` feature. Each round runs `brickcast bench kernel --json` with
each binary (the order alternating), takes each case's fastest run, and prints per case the
medians over rounds and the per-round ratio before/after: median (min-max); above 1, AFTER is
faster.
"""
import collections
import json
import os
import statistics as st
import subprocess
import sys
import tempfile

A, B, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
extra = sys.argv[4:]
OUT = os.path.join(tempfile.mkdtemp(), "o.json")
res = collections.defaultdict(lambda: collections.defaultdict(list))
for r in range(rounds):
    for b in [A, B] if r % 2 == 0 else [B, A]:
        subprocess.run([b, "bench", "kernel", "--json", OUT] + extra, check=True,
                       capture_output=True)
        for row in json.load(open(OUT)):
            key = (row["volume"], tuple(row["view"]), row["kernel"], row["threads"])
            res[key][b].append(row["seconds"]["min"])
for key, v in res.items():
    a, b = v[A], v[B]
    ratios = [x / y for x, y in zip(a, b)]
    print("%-10s %-16s %-10s t%d  before %.1f ms  after %.1f ms  before/after median %.3f "
          "(%.3f-%.3f)" % (key[0], key[1], key[2], key[3], st.median(a) * 1e3,
                           st.median(b) * 1e3, st.median(ratios), min(ratios), max(ratios)))
