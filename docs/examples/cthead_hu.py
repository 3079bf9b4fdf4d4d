#!/usr/bin/env python3
"""CThead as a scanner would export it in Hounsfield units: int16 `v − 1024` inside a circular
field of view of radius 120 pixels, −2000 outside it (the README's CT with padding).

    python3 docs/examples/cthead_hu.py ../shared/data/raw/cthead_256x256x113_uint16.raw ct-hu.raw
    brickcast convert ct-hu.raw --dims 256,256,113 --dtype i16 --spacing 1,1,2 -o ct-hu.bcs
"""

import array
import sys

src, dst = sys.argv[1], sys.argv[2]
n, slices = 256, 113
a = array.array("H")
with open(src, "rb") as f:
    a.frombytes(f.read())
assert len(a) == n * n * slices, "expected CThead's 256×256×113 u16 voxels"
if sys.byteorder != "little":
    a.byteswap()
inside = [(x - 127.5) ** 2 + (y - 127.5) ** 2 <= 120**2 for y in range(n) for x in range(n)]
out = array.array("h", [0]) * len(a)
for z in range(slices):
    base = z * n * n
    for i in range(n * n):
        out[base + i] = a[base + i] - 1024 if inside[i] else -2000
if sys.byteorder != "little":
    out.byteswap()
with open(dst, "wb") as f:
    f.write(out.tobytes())
