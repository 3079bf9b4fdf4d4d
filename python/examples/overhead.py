"""The per-frame overhead of Python over the library: the median wall time of
``Renderer.render`` seen from Python against the median ``total_s`` the library measures for
the same frames (same renderer, same view, warm cache), and their difference.

    python python/examples/overhead.py [FRAMES] [SIZE]
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

import brickcast


def main() -> None:
    frames = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    size = int(sys.argv[2]) if len(sys.argv) > 2 else 512
    z, y, x = np.mgrid[-1:1:128j, -1:1:128j, -1:1:128j]
    vol = (255 * np.exp(-3 * (x * x + y * y + z * z))).astype(np.uint8)
    r = brickcast.from_array(vol)
    opts = dict(view=(1, 0.7, 0.4), tf="bone", size=(size, size))
    r.render(**opts)  # warm: every brick resident
    py, lib = [], []
    for _ in range(frames):
        t = time.perf_counter()
        r.render(**opts)
        py.append(time.perf_counter() - t)
        lib.append(r.last_stats["total_s"])
    mp, ml = statistics.median(py), statistics.median(lib)
    diffs = statistics.median(p - l for p, l in zip(py, lib))
    print(f"{frames} frames of {size}x{size}: Python {mp * 1e3:.2f} ms, library {ml * 1e3:.2f} ms "
          f"(median); overhead {diffs * 1e3:.2f} ms per frame (median of differences)")


if __name__ == "__main__":
    main()
