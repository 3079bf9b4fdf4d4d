"""Errors are Python exceptions with the library's one-line message."""

from __future__ import annotations

import numpy as np
import pytest

import brickcast
from conftest import phantom


@pytest.fixture
def store(tmp_path):
    p = tmp_path / "v.bcs"
    brickcast.write_store(phantom((20, 20, 20)), p, brick=8)
    return p


def one_line(e: pytest.ExceptionInfo) -> str:
    msg = str(e.value)
    assert "\n" not in msg and msg
    return msg


def test_missing_files_are_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        brickcast.open(tmp_path / "nope.bcs")
    assert str(tmp_path / "nope.bcs") in one_line(e)
    with pytest.raises(FileNotFoundError):
        brickcast.convert(tmp_path / "nope.raw", tmp_path / "o.bcs", dims=(2, 2, 2), dtype="u8")
    with pytest.raises(FileNotFoundError):
        brickcast.write_store(np.zeros((4, 4, 4), np.uint8), tmp_path / "no" / "dir" / "o.bcs")


def test_corrupt_stores_are_store_errors(tmp_path, store):
    bad = tmp_path / "bad.bcs"
    bad.write_bytes(b"not a store" * 40)
    with pytest.raises(brickcast.StoreError) as e:
        brickcast.open(bad)
    assert isinstance(e.value, OSError)
    assert one_line(e) == f"{bad}: not a brickcast store (bad magic)"
    data = store.read_bytes()
    trunc = tmp_path / "trunc.bcs"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(brickcast.StoreError, match="truncated"):
        brickcast.open(trunc)
    flipped = bytearray(data)
    flipped[-5] ^= 1
    corrupt = tmp_path / "corrupt.bcs"
    corrupt.write_bytes(bytes(flipped))
    r = brickcast.open(corrupt)
    with pytest.raises(brickcast.StoreError) as e:
        r.render(size=(16, 16), mode="conventional", level=r.level_count - 1)
    assert "checksum mismatch" in one_line(e) and str(corrupt) in str(e.value)
    # Raw input whose size does not match its dims.
    raw = tmp_path / "v.raw"
    raw.write_bytes(bytes(100))
    with pytest.raises(brickcast.StoreError, match="v.raw"):
        brickcast.convert(raw, tmp_path / "o.bcs", dims=(4, 4, 4), dtype="u8")
    assert not (tmp_path / "o.bcs").exists()


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(mode="fast"), "unknown mode `fast`"),
        (dict(tf="rainbow"), "neither a named map"),
        (dict(tf=np.zeros((3, 3))), r"shape \(3, 3\)"),
        (dict(tf=np.full((2, 4), 2.0)), "must be in \\[0, 1\\]"),
        (dict(tf_range=(5, 5)), "tf_range 5,5: LO must be below HI"),
        (dict(size=(0, 10)), "size 0x10: width and height must be at least 1"),
        (dict(step=0), "step 0: must be a positive number"),
        (dict(zoom=-1), "zoom"),
        (dict(view=(0, 0, 0)), "view direction"),
        (dict(level=9), "level 9 does not exist"),
        (dict(level=1, lod="auto"), "exclude"),
        (dict(lod="sometimes"), "lod"),
        (dict(compositing="sum"), "compositing"),
        (dict(kernel="avx9"), "unknown kernel"),
        (dict(dtype="int32"), "dtype int32"),
        (dict(shading_params=(1, 1, 1, 1)), "only with shading"),
        (dict(background=(2, 0, 0)), "background"),
        (dict(perspective=180), "perspective"),
        (dict(azimuth=float("nan")), "azimuth"),
    ],
)
def test_bad_render_options_are_value_errors(store, kwargs, match):
    r = brickcast.open(store)
    with pytest.raises(ValueError, match=match) as e:
        r.render(**kwargs)
    one_line(e)


def test_shading_needs_a_halo_of_two(tmp_path):
    p = tmp_path / "h1.bcs"
    brickcast.write_store(phantom((16, 16, 16)), p, halo=1)
    with pytest.raises(ValueError, match="halo of at least 2"):
        brickcast.open(p).render(shading=True)
    # from_array bricks as convert does (a halo of 1) unless asked for the halo shading needs.
    with pytest.raises(ValueError, match="halo of at least 2"):
        brickcast.from_array(phantom((16, 16, 16))).render(shading=True, size=(8, 8))
    lit = brickcast.from_array(phantom((16, 16, 16)), halo=brickcast.MIN_SHADING_HALO)
    assert lit.render(shading=True, size=(8, 8)).shape == (8, 8, 4)


def test_bad_open_and_convert_options(store, tmp_path):
    with pytest.raises(ValueError, match="memory"):
        brickcast.open(store, memory="lots")
    with pytest.raises(ValueError, match="readers"):
        brickcast.open(store, readers=0)
    with pytest.raises(TypeError, match="unexpected keyword argument `colour`"):
        brickcast.open(store, colour="red")
    with pytest.raises(ValueError, match="below the largest brick|budget|memory"):
        brickcast.open(store, memory=10)
    with pytest.raises(ValueError, match="brick size 3"):
        brickcast.write_store(phantom((8, 8, 8)), tmp_path / "o.bcs", brick=3)
    with pytest.raises(ValueError, match="levels"):
        brickcast.write_store(phantom((8, 8, 8)), tmp_path / "o.bcs", levels="many")
    assert not (tmp_path / "o.bcs").exists()


def test_progress_exceptions_stop_the_conversion(tmp_path):
    def progress(done, total):
        if done >= 3:
            raise RuntimeError("enough")

    out = tmp_path / "o.bcs"
    with pytest.raises(RuntimeError, match="enough"):
        brickcast.write_store(phantom((20, 20, 20)), out, progress=progress)
    assert list(tmp_path.iterdir()) == []
