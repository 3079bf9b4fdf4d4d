#!/usr/bin/env python3
"""Writes a synthetic two-channel fluorescence-like volume as two raw u8 files (no numpy):
channel 0 "nuclei" (bright blurred balls), channel 1 "membranes" (thin shells around them
and a few filaments). Deterministic. Used for the README's two-channel image:

    python3 docs/examples/cells_phantom.py /tmp/cells      # writes nuclei.raw, membranes.raw
    brickcast convert /tmp/cells/nuclei.raw /tmp/cells/membranes.raw --dims 192,192,128 \
        --dtype u8 -o cells.bcs
"""

import math
import random
import sys
from pathlib import Path

NX, NY, NZ = 192, 192, 128


def main(out: Path) -> None:
    rnd = random.Random(21)
    n = NX * NY * NZ
    nuc = bytearray(n)
    mem = bytearray(n)
    # Background: a little structured autofluorescence.
    for i in range(0, n, 7):
        nuc[i] = 6
        mem[i] = 8

    def put(buf, x, y, z, v):
        i = (z * NY + y) * NX + x
        if v > buf[i]:
            buf[i] = v

    cells = []
    while len(cells) < 34:
        r = rnd.uniform(9, 15)
        c = (rnd.uniform(r + 8, NX - r - 8), rnd.uniform(r + 8, NY - r - 8), rnd.uniform(r + 6, NZ - r - 6))
        if all(math.dist(c, d[0]) > (r + e) * 1.7 for d, e in ((q, q[1]) for q in cells)):
            cells.append((c, r))
    for (cx, cy, cz), r in cells:
        shell = 1.55 * r
        lo = [int(max(0, v - shell - 3)) for v in (cx, cy, cz)]
        hi = [int(min(m - 1, v + shell + 3)) for v, m in ((cx, NX), (cy, NY), (cz, NZ))]
        for z in range(lo[2], hi[2] + 1):
            for y in range(lo[1], hi[1] + 1):
                for x in range(lo[0], hi[0] + 1):
                    d = math.sqrt((x - cx) ** 2 + (y - cy) ** 2 + ((z - cz) * 1.2) ** 2)
                    if d < r + 3:
                        v = 230.0 / (1.0 + math.exp((d - r) * 1.3))
                        put(nuc, x, y, z, int(v))
                    t = abs(d - shell)
                    if t < 3.0:
                        put(mem, x, y, z, int(200.0 * math.exp(-t * t / 1.4)))
    # Filaments between some cells' membranes.
    for _ in range(14):
        (a, ra), (b, rb) = rnd.sample(cells, 2)
        steps = int(math.dist(a, b) * 2)
        for k in range(steps):
            t = k / steps
            p = [a[i] + (b[i] - a[i]) * t + 3.0 * math.sin(t * 9.0 + i) for i in range(3)]
            for dz in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dx in (-1, 0, 1):
                        x, y, z = int(p[0]) + dx, int(p[1]) + dy, int(p[2]) + dz
                        if 0 <= x < NX and 0 <= y < NY and 0 <= z < NZ:
                            put(mem, x, y, z, 150 if dx == dy == dz == 0 else 90)
    out.mkdir(parents=True, exist_ok=True)
    (out / "nuclei.raw").write_bytes(bytes(nuc))
    (out / "membranes.raw").write_bytes(bytes(mem))


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "."))
