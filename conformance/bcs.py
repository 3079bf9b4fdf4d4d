"""A tiny, independent reader of a brickcast store's level 0 (docs/format.md).

Geometry and the voxel type come from `brickcast info --json` (which also checks the store as
every reader does); the voxels are read here from the file: the level-0 index entries, each
brick's CRC, then the cores of the bricks, placed at `b·K` per axis. Only uncompressed bricks
(codec 0, what `convert` writes without `--compression`) are read.
"""

import json
import struct
import subprocess
import zlib

import numpy as np

ENTRY = struct.Struct("<QQddII")  # offset, length, min, max, crc, flags (40 bytes)


class StoreError(Exception):
    pass


def info(cli, path, timeout):
    r = subprocess.run(
        [cli, "info", "--json", str(path)], capture_output=True, text=True, timeout=timeout
    )
    if r.returncode != 0:
        raise StoreError(f"info --json exited {r.returncode}: {r.stderr.strip()}")
    return json.loads(r.stdout)


def read_level0(path, meta):
    """Level 0 as a NumPy array indexed [z][y][x] (x fastest, as the file orders voxels)."""
    nx, ny, nz = meta["dims"]
    k, h = meta["brick_size"], meta["halo"]
    try:
        dtype = np.dtype(meta["dtype"]).newbyteorder("<")
    except TypeError as e:
        raise StoreError(f"unknown dtype {meta['dtype']!r} in info --json") from e
    levels = meta.get("level_count", 1)
    version = meta.get("format_version", 2)
    index_offset = 256 + 64 * levels if version >= 2 else 256
    nbx, nby, nbz = (-(-n // k) for n in (nx, ny, nz))
    out = np.empty((nz, ny, nx), dtype=dtype)
    with open(path, "rb") as f:
        f.seek(index_offset)
        index = f.read(ENTRY.size * nbx * nby * nbz)
        for i in range(nbx * nby * nbz):
            off, length, _lo, _hi, crc, flags = ENTRY.unpack_from(index, ENTRY.size * i)
            codec = (flags >> 8) & 0xFF
            if codec != 0:
                raise StoreError(f"brick {i}: codec {codec} (this reader reads codec 0 only)")
            bx, by, bz = i % nbx, (i // nbx) % nby, i // (nbx * nby)
            cx, cy, cz = (min(k, n - b * k) for n, b in ((nx, bx), (ny, by), (nz, bz)))
            px, py, pz = cx + 2 * h, cy + 2 * h, cz + 2 * h
            if length != px * py * pz * dtype.itemsize:
                raise StoreError(f"brick {i}: length {length}, geometry says {px * py * pz * dtype.itemsize}")
            f.seek(off)
            raw = f.read(length)
            if zlib.crc32(raw) != crc:
                raise StoreError(f"brick {i}: CRC mismatch")
            box = np.frombuffer(raw, dtype=dtype).reshape(pz, py, px)
            out[bz * k : bz * k + cz, by * k : by * k + cy, bx * k : bx * k + cx] = box[
                h : h + cz, h : h + cy, h : h + cx
            ]
    return out
