#!/usr/bin/env python3
"""Distributed rendering on this machine (docs/performance.md § Distributed rendering (MPI)).

    python3 bench/mpi_scaling.py BINARY STORE [RUNS]

Interleaved runs of `mpirun -n N BINARY render STORE …` with `--threads 1`, data-driven, the
store's page cache warm: 1 rank against 2 ranks at 512², then the compositing of a 1024²
frame over 2 and 8 (oversubscribed) ranks. Prints medians and min–max of rank 0's frame time
(`frame_s`: open, render, composite; `total_s` adds MPI's start-up), the slowest rank's render, compositing and bytes read
from `--stats-json`.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile


def run(binary, store, n, size, extra):
    with tempfile.TemporaryDirectory() as d:
        stats = os.path.join(d, "s.json")
        cmd = ["mpirun"]
        if os.geteuid() == 0:
            cmd.append("--allow-run-as-root")
        cmd += ["--oversubscribe", "-n", str(n), binary, "render", store,
                "-o", os.path.join(d, "x.png"), "--size", size, "--threads", "1",
                "--mode", "data", "--stats-json", stats] + extra
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(stats) as f:
            return json.load(f)


def summary(xs):
    return f"{statistics.median(xs):.4f} ({min(xs):.4f}–{max(xs):.4f})"


def main():
    binary, store = sys.argv[1], sys.argv[2]
    runs = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    extra = ["--view", "1,1,1", "--tf", "docs/examples/phantom-u16.tf"]
    run(binary, store, 1, "512x512", extra)  # page cache warm
    res = {1: [], 2: []}
    for _ in range(runs):
        for n in (1, 2):
            res[n].append(run(binary, store, n, "512x512", extra))
    for n in (1, 2):
        r = res[n]
        print(f"{n} rank(s) x 1 thread, 512²: frame {summary([s['frame_s'] for s in r])} s, total {summary([s['total_s'] for s in r])} s, "
              f"render max {summary([s['render_s_max'] for s in r])} s, "
              f"imbalance {summary([s['imbalance'] for s in r])}, "
              f"composite {summary([s['composite_s'] for s in r])} s, "
              f"bytes read {r[0]['bytes_read']}")
    speed = [a["frame_s"] / b["frame_s"] for a, b in zip(res[1], res[2])]
    render = [a["render_s_max"] / b["render_s_max"] for a, b in zip(res[1], res[2])]
    total = [a["total_s"] / b["total_s"] for a, b in zip(res[1], res[2])]
    print(f"speed-up 2 ranks / 1 rank (pairs): frame {summary(speed)}, render {summary(render)}, "
          f"total {summary(total)}")
    for n in (2, 8):
        r = [run(binary, store, n, "1024x1024", extra) for _ in range(runs)]
        print(f"{n} ranks, 1024²: composite {summary([s['composite_s'] for s in r])} s, "
              f"render max {summary([s['render_s_max'] for s in r])} s, "
              f"total {summary([s['total_s'] for s in r])} s")


if __name__ == "__main__":
    main()
