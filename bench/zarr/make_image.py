#!/usr/bin/env python3
"""Writes the OME-Zarr images of `brickcast bench in-place` with zarr-python.

Two images of the same voxels (docs/performance.md § OME-Zarr read in place):

* ``blobs.ome.zarr``: chunks of 64³ voxels;
* ``blobs-planes.ome.zarr``: chunks of one z-plane of up to 512×512 voxels.

Both are uint16, Zstandard-compressed (level 3), with ``--levels`` multiscale levels (each
level the 2×2×2 mean of the one before, rounded half up) and NGFF 0.5 metadata on Zarr v3
(``--ngff 0.4``: NGFF 0.4 on Zarr v2 with ``/`` chunk keys). The content is deterministic
(``--seed``): a camera-like noise floor (about 100 ± 20, transparent under the transfer
function written beside the images) and a sum of Gaussian blobs with a multiplicative texture
(smooth structure with noise inside), so that a transfer function shows structure and most
bricks of the background are transparent. ``blobs-u16.tf`` is written beside the images: the
transfer function the benchmark's figures use.

Usage (the figures' images, 1024×1024×768 voxels, 1.5 GiB at level 0)::

    python3 -m venv /work/bench-data/venv
    /work/bench-data/venv/bin/pip install zarr numpy
    /work/bench-data/venv/bin/python bench/zarr/make_image.py /work/bench-data/zarr

Memory: one slab of 64 z-planes at a time (about 1 GiB of float32 temporaries at 1024²).
"""

import argparse
import json
import os
import shutil
import sys
import time

import numpy as np
import zarr

TF = """# The transfer function of `brickcast bench in-place` (bench/zarr/make_image.py's blobs):
# the noise floor (about 100) and the blobs' outer tails (below about 1800) transparent — a
# plateau of zero opacity, so that bricks whose values all fall on it are skipped —, the
# blobs' tails faint, their cores coloured.
range 1000 40000
0.00 0.000  0.10 0.00 0.30
0.02 0.000  0.10 0.00 0.30
0.06 0.002  0.20 0.10 0.60
0.25 0.008  0.10 0.60 0.70
0.55 0.030  0.90 0.80 0.20
1.00 0.150  1.00 0.30 0.10
"""


def blobs(dims, seed, count):
    """The blobs: centre (x, y, z), sigma (x, y, z), amplitude."""
    rng = np.random.default_rng([seed, 0])
    out = []
    for _ in range(count):
        sigma = rng.uniform(0.02, 0.08) * min(dims) * rng.uniform(0.7, 1.3, size=3)
        centre = rng.uniform(0.1, 0.9, size=3) * np.array(dims)
        amplitude = rng.uniform(3000.0, 30000.0)
        out.append((centre, sigma, amplitude))
    return out


def slab(dims, z0, z1, seed, blob_list):
    """Voxels of z-planes z0..z1 as uint16, shape (z, y, x)."""
    x, y, _ = dims
    nz = z1 - z0
    smooth = np.zeros((nz, y, x), dtype=np.float32)
    for centre, sigma, amplitude in blob_list:
        lo = np.floor(centre - 4 * sigma).astype(int)
        hi = np.ceil(centre + 4 * sigma).astype(int) + 1
        bz0, bz1 = max(lo[2], z0), min(hi[2], z1)
        by0, by1 = max(lo[1], 0), min(hi[1], y)
        bx0, bx1 = max(lo[0], 0), min(hi[0], x)
        if bz0 >= bz1 or by0 >= by1 or bx0 >= bx1:
            continue

        def g(a, b, axis):
            t = (np.arange(a, b, dtype=np.float32) - centre[axis]) / sigma[axis]
            return np.exp(-0.5 * t * t, dtype=np.float32)

        gz = g(bz0, bz1, 2) * np.float32(amplitude)
        gy = g(by0, by1, 1)
        gx = g(bx0, bx1, 0)
        smooth[bz0 - z0 : bz1 - z0, by0:by1, bx0:bx1] += (
            gz[:, None, None] * gy[None, :, None] * gx[None, None, :]
        )
    rng = np.random.default_rng([seed, 1, z0])
    texture = rng.standard_normal((nz, y, x), dtype=np.float32)
    texture *= np.float32(0.15)
    texture += np.float32(1.0)
    smooth *= texture
    del texture
    floor = rng.standard_normal((nz, y, x), dtype=np.float32)
    floor *= np.float32(20.0)
    floor += np.float32(100.0)
    smooth += floor
    del floor
    np.clip(smooth, 0, 65535, out=smooth)
    np.rint(smooth, out=smooth)
    return smooth.astype(np.uint16)


def halve(v):
    """The 2×2×2 mean (rounded half up) of a (z, y, x) block with even z; odd y or x keep
    their last row/column on its own (averaged with itself)."""
    z, y, x = v.shape
    if y % 2:
        v = np.concatenate([v, v[:, -1:, :]], axis=1)
    if x % 2:
        v = np.concatenate([v, v[:, :, -1:]], axis=2)
    s = v.astype(np.uint32)
    s = s[0::2] + s[1::2]
    s = s[:, 0::2] + s[:, 1::2]
    s = s[:, :, 0::2] + s[:, :, 1::2]
    return ((s + 4) // 8).astype(np.uint16)


def level_dims(dims, levels):
    out = [tuple(dims)]
    for _ in range(1, levels):
        x, y, z = out[-1]
        out.append(((x + 1) // 2, (y + 1) // 2, z // 2))
    return out


def create(path, ngff, dims_per_level, chunks_of, name):
    """The group and its empty arrays; returns the arrays, level 0 first."""
    if os.path.exists(path):
        shutil.rmtree(path)
    zarr_format = 3 if ngff == "0.5" else 2
    root = zarr.open_group(path, mode="w", zarr_format=zarr_format)
    axes = [
        {"name": "z", "type": "space", "unit": "micrometer"},
        {"name": "y", "type": "space", "unit": "micrometer"},
        {"name": "x", "type": "space", "unit": "micrometer"},
    ]
    datasets = []
    arrays = []
    for level, (x, y, z) in enumerate(dims_per_level):
        f = 2.0**level
        datasets.append(
            {
                "path": str(level),
                "coordinateTransformations": [
                    {"type": "scale", "scale": [f, f, f]},
                    {"type": "translation", "translation": [(f - 1) / 2] * 3},
                ],
            }
        )
        kw = dict(
            name=str(level),
            shape=(z, y, x),
            chunks=chunks_of((x, y, z)),
            dtype="uint16",
            fill_value=0,
            overwrite=True,
            config={"write_empty_chunks": True},
        )
        if zarr_format == 3:
            kw["compressors"] = zarr.codecs.ZstdCodec(level=3)
            kw["dimension_names"] = ["z", "y", "x"]
        else:
            import numcodecs

            kw["compressors"] = numcodecs.Zstd(level=3)
            kw["chunk_key_encoding"] = {"name": "v2", "separator": "/"}
        arrays.append(root.create_array(**kw))
    multiscale = {"name": name, "axes": axes, "datasets": datasets, "type": "mean"}
    if zarr_format == 3:
        root.attrs["ome"] = {"version": "0.5", "multiscales": [multiscale]}
    else:
        multiscale["version"] = "0.4"
        root.attrs["multiscales"] = [multiscale]
    return arrays


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", help="directory for the images (created)")
    p.add_argument("--dims", default="1024,1024,768", help="x,y,z of level 0")
    p.add_argument("--levels", type=int, default=4)
    p.add_argument("--blobs", type=int, default=40)
    p.add_argument("--seed", type=int, default=20)
    p.add_argument("--ngff", choices=["0.4", "0.5"], default="0.5")
    p.add_argument("--chunk", type=int, default=64, help="edge of the cubic chunks")
    p.add_argument("--plane", type=int, default=512, help="edge of the plane chunks")
    p.add_argument("--no-planes", action="store_true", help="write the cubic image only")
    a = p.parse_args()
    dims = tuple(int(v) for v in a.dims.split(","))
    if len(dims) != 3 or min(dims) < 1:
        sys.exit("--dims takes x,y,z")
    step = a.chunk * 2 ** (a.levels - 1)
    if dims[2] % 2 ** (a.levels - 1):
        sys.exit(f"--dims: z must be a multiple of {2 ** (a.levels - 1)} for {a.levels} levels")
    os.makedirs(a.out, exist_ok=True)
    per_level = level_dims(dims, a.levels)
    c = a.chunk
    images = [
        create(
            os.path.join(a.out, "blobs.ome.zarr"),
            a.ngff,
            per_level,
            lambda d: (min(c, d[2]), min(c, d[1]), min(c, d[0])),
            "blobs",
        )
    ]
    if not a.no_planes:
        q = a.plane
        images.append(
            create(
                os.path.join(a.out, "blobs-planes.ome.zarr"),
                a.ngff,
                per_level,
                lambda d: (1, min(q, d[1]), min(q, d[0])),
                "blobs-planes",
            )
        )
    blob_list = blobs(dims, a.seed, a.blobs)
    # Slabs of `step` level-0 planes, so that every level gets whole chunk depths.
    started = time.time()
    for z0 in range(0, dims[2], step):
        z1 = min(z0 + step, dims[2])
        parts = [slab(dims, s, min(s + c, z1), a.seed, blob_list) for s in range(z0, z1, c)]
        v = np.concatenate(parts, axis=0)
        del parts
        for level in range(a.levels):
            lz0 = z0 >> level
            for arrays in images:
                arrays[level][lz0 : lz0 + v.shape[0]] = v
            if level + 1 < a.levels:
                v = halve(v)
        print(
            f"planes {z0}..{z1} of {dims[2]} written ({time.time() - started:.0f} s)",
            flush=True,
        )
    with open(os.path.join(a.out, "blobs-u16.tf"), "w") as f:
        f.write(TF)
    info = {
        "dims": dims,
        "levels": a.levels,
        "seed": a.seed,
        "blobs": a.blobs,
        "ngff": a.ngff,
        "zarr": zarr.__version__,
        "numpy": np.__version__,
        "level0_bytes": dims[0] * dims[1] * dims[2] * 2,
    }
    print(json.dumps(info))


if __name__ == "__main__":
    main()
