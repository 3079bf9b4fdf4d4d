"""Bytes read and time per z-step of napari's 2-D slicing of a brickcast store: the store opened
with the plugin's reader in napari's viewer model (napari's own slicing code, no Qt, no
canvas), each level shown in turn (``locked_data_level``), ``STEPS`` z-steps through the
volume timed, and ``Renderer.region_reads`` counting the bricks read. ``--eager`` measures the
old level arrays, which read every selection when indexed (napari takes the on-screen part of
a level before the plane, so that read the whole level each step).

    python python/examples/napari_slicing.py STORE [STEPS] [--eager]    # needs napari
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

import brickcast
from brickcast import _napari


class Eager:
    """A level array that reads what it is indexed with at once (the arrays before lazy
    views)."""

    def __init__(self, level: brickcast.LevelArray) -> None:
        self.level, self.shape, self.dtype, self.ndim = level, level.shape, level.dtype, 3
        self.size = level.size

    def __getitem__(self, key):  # noqa: ANN001
        return np.asarray(self.level[key])

    def __array__(self, dtype=None, copy=None):  # noqa: ANN001
        return np.asarray(self.level)


def main() -> None:
    from napari.components import ViewerModel

    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    eager = "--eager" in sys.argv
    path = args[0]
    steps = int(args[1]) if len(args) > 1 else 10
    [(data, meta, _)] = _napari.read_store(path)
    r = data[0].renderer
    levels = [Eager(d) for d in data] if eager else data
    viewer = ViewerModel()
    layer = viewer.add_image(levels, **{k: v for k, v in meta.items() if k != "name"})
    nz = data[0].shape[0]
    for level in range(len(data)):
        layer.locked_data_level = level
        times, nbytes = [], []
        for i in range(steps + 1):
            z = (i * 997) % nz  # scattered planes: each step a new one
            before = r.region_reads["bytes"]
            t = time.perf_counter()
            viewer.dims.set_current_step(0, z)
            dt = time.perf_counter() - t
            if i:  # the first step of a level also reads the thumbnail's coarsest plane
                times.append(dt)
                nbytes.append(r.region_reads["bytes"] - before)
        shape = data[level].shape
        print(
            f"level {level} {shape[2]}x{shape[1]}x{shape[0]}: "
            f"{statistics.median(nbytes) / 2**20:.2f} MiB per step "
            f"(min {min(nbytes) / 2**20:.2f}, max {max(nbytes) / 2**20:.2f}), "
            f"{statistics.median(times) * 1e3:.1f} ms per step "
            f"(min {min(times) * 1e3:.1f}, max {max(times) * 1e3:.1f}) over {steps} steps"
            + (" [eager]" if eager else "")
        )


if __name__ == "__main__":
    main()
