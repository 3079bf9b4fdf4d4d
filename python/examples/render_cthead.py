"""Renders the Stanford CThead from ../shared/data (or a generated volume when it is absent)
through brickcast's Python API: convert to a store, render, refine progressively, slice.

    python python/examples/render_cthead.py [OUT_DIR]
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import brickcast

HERE = Path(__file__).resolve()
SHARED = HERE.parents[3] / "shared" / "data"


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="brickcast-"))
    out.mkdir(parents=True, exist_ok=True)
    store = out / "cthead.bcs"
    index = SHARED / "volumes.json"
    entry = None
    if index.is_file():
        entry = next((v for v in json.loads(index.read_text()) if "cthead" in v["file"]), None)
    if entry and (SHARED / entry["file"]).is_file():
        t = time.perf_counter()
        brickcast.convert(SHARED / entry["file"], store, dims=tuple(entry["dims"]), dtype="u16",
                          spacing=(1, 1, 2), halo=2,
                          progress=lambda d, n: d % 16 == 0 and print(f"converting: {d}/{n} slices"))
        print(f"converted {entry['file']} in {time.perf_counter() - t:.2f} s")
        view = dict(view=(0, 1, 0.15), up=(0, 0, -1), tf_range=(400, 3272))
    else:
        print(f"no CThead in {SHARED}: rendering a generated volume instead")
        z, y, x = np.mgrid[-1:1:113j, -1:1:256j, -1:1:256j]
        vol = (3000 * np.exp(-4 * (x * x + y * y + 4 * z * z))).astype(np.uint16)
        brickcast.write_store(vol, store, spacing=(1, 1, 2), halo=2)
        view = dict(view=(0, 1, 0.15), up=(0, 0, -1))

    r = brickcast.open(store, memory="256MiB")
    print(r, r.info["levels"][0]["dims"])
    img = r.render(tf="bone", size=(512, 512), **view)
    brickcast.show(img).save(out / "cthead.png")
    print(f"rendered in {r.last_stats['total_s'] * 1e3:.1f} ms -> {out / 'cthead.png'}")
    lit = r.render(tf="bone", shading=True, size=(512, 512), **view)
    brickcast.show(lit).save(out / "cthead-shaded.png")
    for level, image in r.render_progressive(tf="bone", size=(512, 512), azimuth=40, **view):
        brickcast.show(image).save(out / f"pass-{level}.png")
    print("progressive passes:", [(p["level"], round(p["s"] * 1e3, 1)) for p in r.last_stats["passes"]])
    plane = r.level(0)[56].read()
    print(f"slice z=56: {plane.shape} {plane.dtype}, max {plane.max()}")


if __name__ == "__main__":
    main()
