#!/usr/bin/env python3
"""Frames after the first over MPI (docs/performance.md § Distributed rendering (MPI)).

    python3 bench/mpi_orbit.py BINARY STORE [RUNS] [FRAMES] [SIZE] [RANKS]

Interleaved runs of `mpirun -n N BINARY orbit STORE …` (1 and 2 ranks, `--threads 1`,
data-driven, `--memory 4GiB` so that every rank's cache holds its region, page cache warm),
512² (or SIZE, e.g. 1024x1024), 1 against 2 ranks (or RANKS, e.g. 2,8: oversubscribed), about
the axis 0,1,0 from the view 1,1,1. From `--stats-json` (one object per frame):
the first frame's time and bytes read, then the median over frames 2.. of rank 0's frame time
(`frame_s`: render of its region, waits, compositing), the slowest rank's render, the
compositing and the bytes read. Prints medians and min–max over the runs, and the speed-up of
frames after the first per interleaved pair.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile


def run(binary, store, n, frames, size):
    with tempfile.TemporaryDirectory() as d:
        stats = os.path.join(d, "s.json")
        cmd = ["mpirun"]
        if os.geteuid() == 0:
            cmd.append("--allow-run-as-root")
        cmd += ["--oversubscribe", "-n", str(n), binary, "orbit", store,
                "-o", os.path.join(d, "frames"), "--frames", str(frames), "--size", size,
                "--threads", "1", "--mode", "data", "--memory", "4GiB", "--view", "1,1,1",
                "--axis", "0,1,0", "--tf", "docs/examples/phantom-u16.tf",
                "--stats-json", stats]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(stats) as f:
            return json.load(f)


def summary(xs, digits=4):
    return f"{statistics.median(xs):.{digits}f} ({min(xs):.{digits}f}–{max(xs):.{digits}f})"


def later(frames, key):
    return statistics.median(f[key] for f in frames[1:])


def main():
    binary, store = sys.argv[1], sys.argv[2]
    runs = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    frames = int(sys.argv[4]) if len(sys.argv) > 4 else 8
    size = sys.argv[5] if len(sys.argv) > 5 else "512x512"
    ranks = [int(x) for x in sys.argv[6].split(",")] if len(sys.argv) > 6 else [1, 2]
    run(binary, store, 1, 2, "64x64")  # page cache warm
    res = {n: [] for n in ranks}
    for _ in range(runs):
        for n in ranks:
            res[n].append(run(binary, store, n, frames, size))
    for n in ranks:
        r = res[n]
        print(f"{n} rank(s) x 1 thread, {size}, {frames} frames: "
              f"first frame {summary([f[0]['frame_s'] for f in r])} s, "
              f"{r[0][0]['bytes_read']} bytes read; later frames: "
              f"frame {summary([later(f, 'frame_s') for f in r])} s, "
              f"render max {summary([later(f, 'render_s_max') for f in r])} s, "
              f"composite {summary([later(f, 'composite_s') for f in r], 5)} s, "
              f"bytes read {max(x['bytes_read'] for f in r for x in f[1:])} at most")
    a, b = ranks[0], ranks[-1]
    speed = [later(x, "frame_s") / later(y, "frame_s") for x, y in zip(res[a], res[b])]
    print(f"speed-up of later frames, {b} ranks / {a} (pairs): {summary(speed, 2)}")


if __name__ == "__main__":
    main()
