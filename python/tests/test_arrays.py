"""numpy in and out: from_array / write_store round trips, level slicing against numpy."""

from __future__ import annotations

import numpy as np
import pytest

import brickcast
from conftest import phantom

DTYPES = [np.uint8, np.uint16, np.int16, np.float32]


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda d: np.dtype(d).name)
def test_write_store_round_trip(tmp_path, dtype):
    vol = phantom((21, 34, 19), dtype)
    path = tmp_path / "v.bcs"
    calls = []
    out = brickcast.write_store(vol, path, spacing=(1, 2, 3), brick=8,
                                progress=lambda d, t: calls.append((d, t)))
    assert out["path"] == str(path) and out["bytes"] == path.stat().st_size
    assert calls and calls[-1][0] == calls[-1][1] and [d for d, _ in calls] == sorted(d for d, _ in calls)
    r = brickcast.open(path)
    info = r.info
    assert info["shape"] == vol.shape and info["dims"] == vol.shape[::-1]
    assert info["dtype"] == np.dtype(dtype).name and info["spacing"] == (1.0, 2.0, 3.0)
    assert info["value_range"] == (float(vol.min()), float(vol.max()))
    back = np.asarray(r.level(0))
    assert back.dtype == vol.dtype and np.array_equal(back, vol)


def test_write_store_equals_cli_convert_byte_for_byte(tmp_path, cli):
    vol = phantom((30, 20, 25), np.uint16)
    raw = tmp_path / "v.raw"
    vol.astype("<u2").tofile(raw)
    cli("convert", raw, "--dims", "25,20,30", "--dtype", "u16", "--spacing", "1,1,2",
        "-o", tmp_path / "cli.bcs", "--brick", "8")
    brickcast.write_store(vol, tmp_path / "py.bcs", spacing=(1, 1, 2), brick=8)
    assert (tmp_path / "py.bcs").read_bytes() == (tmp_path / "cli.bcs").read_bytes()
    # convert() from Python writes the same file too, reporting progress per slice.
    seen = []
    brickcast.convert(raw, tmp_path / "conv.bcs", brick=8, dims=(25, 20, 30), dtype="uint16",
                      spacing=(1, 1, 2), progress=lambda d, t: seen.append((d, t)))
    assert (tmp_path / "conv.bcs").read_bytes() == (tmp_path / "cli.bcs").read_bytes()
    assert seen[-1] == (30, 30)


def test_from_array_renders_like_the_store(tmp_path):
    vol = phantom((40, 48, 56))
    brickcast.write_store(vol, tmp_path / "v.bcs", brick=16)
    a = brickcast.from_array(vol, brick=16).render(size=(50, 40), view=(1, 1, 1), tf="bone")
    b = brickcast.open(tmp_path / "v.bcs").render(size=(50, 40), view=(1, 1, 1), tf="bone")
    assert np.array_equal(a, b) and a[..., 3].any()


def test_from_array_takes_any_layout(tmp_path):
    vol = phantom((20, 24, 28), np.int16)
    want = brickcast.from_array(vol).render(size=(32, 32), view=(1, 0.2, 0.5))
    # Non-contiguous (a transposed copy's transpose) and big-endian arrays give the same image.
    fortran = np.asfortranarray(vol)
    big = vol.astype(">i2")
    for a in (fortran, big, vol[:, :, :]):
        assert np.array_equal(brickcast.from_array(a).render(size=(32, 32), view=(1, 0.2, 0.5)), want)
        assert np.array_equal(np.asarray(brickcast.from_array(a).level(0)), vol)


def test_from_array_refuses_what_a_store_cannot_hold():
    with pytest.raises(ValueError, match="dtype float64"):
        brickcast.from_array(np.zeros((4, 4, 4)))
    with pytest.raises(ValueError, match="3-D"):
        brickcast.from_array(np.zeros((4, 4), np.uint8))
    with pytest.raises(ValueError, match="spacing"):
        brickcast.from_array(np.zeros((4, 4, 4), np.uint8), spacing=(1, 0, 1))


def test_level_slicing_equals_numpy():
    vol = phantom((37, 29, 45), np.uint16, seed=3)
    lv = brickcast.from_array(vol, brick=8).level(0)
    assert lv.shape == vol.shape and lv.dtype == vol.dtype and lv.ndim == 3 and len(lv) == 37
    keys = [
        np.s_[:, :, :], np.s_[...], np.s_[3:20, 5:28, 1:44], np.s_[7], np.s_[-1, :, 4],
        np.s_[::3, 2::5, ::-2], np.s_[30:2:-4, -5:, 10], np.s_[..., 17], np.s_[5:6, 8:9, 40:41],
        np.s_[3:3], np.s_[10:4], np.s_[:, 28, 44], np.s_[np.int64(5), 2:9],
    ]
    for key in keys:
        got, want = lv[key], vol[key]
        assert isinstance(got, brickcast.LevelArray)  # a view: nothing read yet
        assert got.shape == want.shape and got.ndim == want.ndim and got.size == want.size
        back = np.asarray(got)
        assert back.shape == want.shape and back.dtype == vol.dtype, key
        assert np.array_equal(back, want), key
    rng = np.random.default_rng(7)
    for _ in range(40):
        sl = []
        for n in vol.shape:
            a, b = sorted(rng.integers(0, n + 1, 2))
            sl.append(slice(int(a), int(b) + 1, int(rng.integers(1, 4))))
        assert np.array_equal(lv[tuple(sl)], vol[tuple(sl)]), sl
    with pytest.raises(IndexError):
        lv[37]
    with pytest.raises(IndexError):
        lv[0, 0, 0, 0]
    with pytest.raises(IndexError):
        lv[..., ...]
    with pytest.raises(IndexError, match="too many indices for a 2-D"):
        lv[3][1, 2, 3]
    with pytest.raises(IndexError, match="out of bounds"):
        lv[:, 2:5][:, 3]
    with pytest.raises(IndexError, match="only integers"):
        lv[[1, 2]]


def test_views_compose_like_numpy():
    vol = phantom((23, 30, 27), np.int16, seed=5)
    lv = brickcast.from_array(vol, brick=8).level(0)
    rng = np.random.default_rng(11)

    def random_key(shape):
        key = []
        for n in shape:
            kind = rng.integers(0, 3)
            if kind == 0 and n:
                key.append(int(rng.integers(-n, n)))
            else:
                a, b = (int(v) for v in rng.integers(-n - 2, n + 3, 2))
                step = int(rng.choice([1, 2, 3, -1, -2]))
                key.append(slice(a, b, step))
        return tuple(key)

    for _ in range(60):
        got, want = lv, vol
        for _ in range(int(rng.integers(1, 4))):
            if want.ndim == 0:
                break
            key = random_key(want.shape)
            got, want = got[key], want[key]
            assert got.shape == want.shape, key
        assert np.array_equal(np.asarray(got), want)
    # numpy functions and operators take a view as the voxels it selects.
    view = lv[2:9, ::2, 5]
    assert np.array_equal(view + 1, vol[2:9, ::2, 5] + 1)
    assert np.mean(view) == np.mean(vol[2:9, ::2, 5])
    assert int(lv[4, 5, 6]) == int(vol[4, 5, 6]) and float(lv[-1, -1, -1]) == float(vol[-1, -1, -1])
    assert [np.asarray(p).tolist() for p in lv[3:5, 7]] == vol[3:5, 7].tolist()
    assert "level 0 [2:9, 0:29:2, 5] shape (7, 15)" in repr(view)
    # ndarray's methods, on the voxels read (what code written for eager arrays calls).
    want = vol[2:9, ::2, 5]
    assert view.max() == want.max() and view.min() == want.min() and view.sum() == want.sum()
    assert view.tolist() == want.tolist() and np.array_equal(view.transpose(), want.T)
    assert np.array_equal(view.reshape(-1), want.reshape(-1)) and view.argmax() == want.argmax()
    with pytest.raises(TypeError, match="read-only"):
        np.add(view, 1, out=view)


def test_a_chain_of_views_reads_only_its_final_selection(tmp_path):
    """napari's order: the on-screen part of a level first, then the plane — one plane's
    bricks read, counted by Renderer.region_reads."""
    vol = phantom((64, 64, 64), np.uint16, seed=2)
    path = tmp_path / "v.bcs"
    brickcast.write_store(vol, path, brick=8, levels=0)
    r = brickcast.open(path)
    info = r.info
    assert info["constant_bricks"] == 0 and info["codecs"] == {"none": 512}
    per_brick = info["data_bytes"] // info["brick_count"]
    assert r.region_reads == {"regions": 0, "bricks": 0, "bytes": 0}
    screen = r.level(0)[:, 8:40, :]  # napari's corner_pixels slice of a level
    assert r.region_reads["regions"] == 0
    plane = np.asarray(screen[20])
    assert np.array_equal(plane, vol[20, 8:40, :])
    # z = 20 is in brick row 2, y 8..39 in bricks 1-4, x in all 8: 32 bricks.
    assert r.region_reads == {"regions": 1, "bricks": 32, "bytes": 32 * per_brick}
    assert np.shape(screen) == (64, 32, 64) and np.ndim(screen) == 3 and np.size(screen) == 64 * 32 * 64
    assert r.region_reads["regions"] == 1  # the geometry reads nothing
    np.asarray(screen)  # the whole on-screen box: 8 × 4 × 8 bricks more
    assert r.region_reads == {"regions": 2, "bricks": 32 + 256, "bytes": (32 + 256) * per_brick}


def test_level_views_copy_and_pickle(tmp_path):
    import copy
    import pickle

    vol = phantom((20, 24, 28), np.uint8, seed=4)
    path = tmp_path / "v.bcs"
    brickcast.write_store(vol, path, brick=8)
    r = brickcast.open(path)
    view = r.level(1)[2:7, ::-1]
    assert copy.deepcopy(view) is view and copy.copy(view) is view
    back = pickle.loads(pickle.dumps(view))
    assert back.renderer is not r and back.shape == view.shape
    assert np.array_equal(back, np.asarray(view))
    with pytest.raises(TypeError, match="in-memory volume cannot be pickled"):
        pickle.dumps(brickcast.from_array(vol).level(0))


def test_coarser_levels_are_lazy_arrays_of_their_shape():
    vol = phantom((40, 48, 56))
    r = brickcast.from_array(vol, brick=16)
    assert r.level_count == 3
    for lvl in range(r.level_count):
        lv = r.level(lvl)
        whole = np.asarray(lv)
        assert whole.shape == tuple(r.info["levels"][lvl]["shape"])
        assert np.array_equal(lv[2:5, 1:, ::2], whole[2:5, 1:, ::2])
        assert lv.scale == tuple(float(s) for s in reversed(r.info["levels"][lvl]["spacing"]))
    # Level 1 is the documented 2x2x2 mean (rounded half up) of level 0.
    a = vol.astype(np.int64)
    mean = (a[0::2, 0::2, 0::2] + a[0::2, 0::2, 1::2] + a[0::2, 1::2, 0::2] + a[0::2, 1::2, 1::2]
            + a[1::2, 0::2, 0::2] + a[1::2, 0::2, 1::2] + a[1::2, 1::2, 0::2] + a[1::2, 1::2, 1::2] + 4) // 8
    assert np.array_equal(np.asarray(r.level(1)), mean)
    with pytest.raises(ValueError, match="no level 3"):
        r.level(3)


def test_slicing_reads_only_the_bricks_it_needs(tmp_path):
    """A corrupt brick is only noticed by selections that overlap it."""
    vol = phantom((32, 32, 32))
    path = tmp_path / "v.bcs"
    brickcast.write_store(vol, path, brick=16, levels=0)
    r = brickcast.open(path)
    stats = r.render(size=(8, 8)) is not None and r.last_stats
    # Corrupt the last brick of level 0 (bricks are stored in order, x fastest; its bytes end
    # right before the file's end for a store without levels).
    data = bytearray(path.read_bytes())
    data[-10] ^= 0xFF
    path.write_bytes(bytes(data))
    r = brickcast.open(path)
    lv = r.level(0)
    assert np.array_equal(lv[0:16, 0:32, 0:32], vol[0:16])  # bricks 0-3 only
    assert np.array_equal(lv[16:32, 0:16, 0:32], vol[16:32, 0:16])
    with pytest.raises(brickcast.StoreError, match="brick 7 .*checksum mismatch"):
        np.asarray(lv[20, 20, 20])
    assert stats["bricks"] == 8
