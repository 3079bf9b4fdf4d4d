"""Shared helpers: the CLI binary to compare with, a PNG decoder, generated volumes."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

import brickcast

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"
IN_CI = bool(os.environ.get("CI"))


def cli_path() -> Path | None:
    """The `brickcast` binary cargo built (BRICKCAST_CLI, else target/release, target/debug)."""
    env = os.environ.get("BRICKCAST_CLI")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "brickcast"
        if p.is_file() and os.access(p, os.X_OK):
            return p
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs the CLI; skips (fails under CI) when no binary was built."""
    path = cli_path()
    if path is None:
        msg = "no brickcast binary (cargo build -p brickcast, or set BRICKCAST_CLI)"
        if IN_CI:
            pytest.fail(msg)
        pytest.skip(msg)

    def run(*args: object) -> subprocess.CompletedProcess:
        r = subprocess.run(
            [str(path), *map(str, args)], capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, f"brickcast {' '.join(map(str, args))}: {r.stderr}"
        return r

    return run


def shared_volume(name: str) -> dict:
    """A volume of ../shared/data by file-name prefix; skips (fails under CI) when absent."""
    index = SHARED / "volumes.json"
    if index.is_file():
        for v in json.loads(index.read_text()):
            if Path(v["file"]).name.startswith(name):
                v = dict(v, path=SHARED / v["file"])
                if v["path"].is_file():
                    return v
    msg = f"skipped: shared dataset {name} not in {SHARED}"
    if IN_CI:
        pytest.fail(msg)
    pytest.skip(msg)


def read_png(path: Path) -> np.ndarray:
    """An 8-bit, non-interlaced grey / RGB / RGBA PNG as (H, W, 4) uint8 RGBA (grey g is
    (g, g, g, 255), RGB gets alpha 255: what a PNG decoder converting to RGBA gives)."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
    w, h, depth, colour, _, _, interlace = ihdr
    assert depth == 8 and interlace == 0, ihdr
    ch = {0: 1, 2: 3, 6: 4}[colour]
    raw = zlib.decompress(idat)
    stride = w * ch
    out = np.zeros((h, stride), dtype=np.int32)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        else:
            cur = np.zeros(stride, dtype=np.int32)
            for i in range(stride):
                a = cur[i - ch] if i >= ch else 0
                b = prev[i]
                c = prev[i - ch] if i >= ch else 0
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[i] = (line[i] + p) & 255
        out[y] = cur
        prev = cur
    img = out.astype(np.uint8).reshape(h, w, ch)
    if ch == 1:
        return np.concatenate([img, img, img, np.full_like(img, 255)], axis=2)
    if ch == 3:
        return np.concatenate([img, np.full_like(img[:, :, :1], 255)], axis=2)
    return img


def phantom(shape=(40, 48, 56), dtype=np.uint8, seed=0) -> np.ndarray:
    """A (z, y, x) volume with structure (a ball, a slab, noise) in the range of `dtype`."""
    rng = np.random.default_rng(seed)
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n) for n in shape], indexing="ij")
    r = np.sqrt(x * x + y * y + z * z)
    v = 0.7 * (r < 0.75) + 0.3 * (np.abs(y - 0.2 * x) < 0.15) + 0.1 * rng.random(shape)
    v = v / v.max()
    if np.dtype(dtype) == np.float32:
        return (v * 1000.0 - 100.0).astype(np.float32)
    if np.dtype(dtype) == np.int16:
        return (v * 3000.0 - 1000.0).astype(np.int16)
    info = np.iinfo(dtype)
    return (v * info.max).astype(dtype)


@pytest.fixture
def vol():
    return phantom()
