"""Input files through brickcast.convert: the voxel-type rule, scaling, notes as warnings."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest

import brickcast


def nifti1(path, data: np.ndarray, datatype: int, slope=0.0, inter=0.0, srow=None):
    """A single-file NIfTI-1 holding ``data`` (given [z][y][x], written x fastest)."""
    z, y, x = data.shape
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, x, y, z, 1, 1, 1, 1)
    struct.pack_into("<hh", h, 70, datatype, data.dtype.itemsize * 8)
    struct.pack_into("<8f", h, 76, 1, 1, 1, 1, 1, 1, 1, 1)
    struct.pack_into("<f", h, 108, 352.0)
    struct.pack_into("<ff", h, 112, slope, inter)
    if srow is not None:
        struct.pack_into("<h", h, 254, 1)
        struct.pack_into("<12f", h, 280, *np.asarray(srow, np.float32).ravel())
    h[344:348] = b"n+1\0"
    path.write_bytes(bytes(h) + b"\0" * 4 + data.astype(data.dtype.newbyteorder("<")).tobytes())
    return path


def level0(store) -> np.ndarray:
    return np.asarray(brickcast.open(store).level(0)[:, :, :])


def test_scaled_int16_becomes_float32_with_the_scaling_applied(tmp_path):
    raw = np.arange(4 * 5 * 6, dtype=np.int16).reshape(6, 5, 4) - 50
    src = nifti1(tmp_path / "s.nii", raw, 4, slope=0.5, inter=10.0)
    brickcast.convert(src, tmp_path / "s.bcs", brick=8)
    got = level0(tmp_path / "s.bcs")
    assert got.dtype == np.float32
    assert np.array_equal(got, (raw.astype(np.float64) * 0.5 + 10.0).astype(np.float32))


def test_int32_labels_that_fit_become_uint16(tmp_path):
    raw = (np.arange(3 * 4 * 5, dtype=np.int32).reshape(5, 4, 3) * 1000) % 60000
    src = nifti1(tmp_path / "l.nii", raw, 8)
    brickcast.convert(src, tmp_path / "l.bcs", brick=8)
    got = level0(tmp_path / "l.bcs")
    assert got.dtype == np.uint16 and np.array_equal(got, raw)


def test_inexact_float64_is_refused_unless_rounding_is_accepted(tmp_path):
    raw = np.full((2, 2, 2), 0.1, np.float64)
    src = nifti1(tmp_path / "d.nii", raw, 64)
    with pytest.raises(brickcast.StoreError) as e:
        brickcast.convert(src, tmp_path / "d.bcs")
    assert "d.nii" in str(e.value) and "dtype f32" in str(e.value)
    assert not (tmp_path / "d.bcs").exists()
    brickcast.convert(src, tmp_path / "d.bcs", dtype="f32")
    assert np.array_equal(level0(tmp_path / "d.bcs"), raw.astype(np.float32))


def test_a_rotated_frame_is_a_user_warning(tmp_path):
    raw = np.zeros((2, 2, 2), np.uint8)
    srow = [[0.8, -0.6, 0, 0], [0.6, 0.8, 0, 0], [0, 0, 1, 0]]
    src = nifti1(tmp_path / "r.nii", raw, 2, srow=srow)
    with pytest.warns(UserWarning, match="sform is rotated"):
        brickcast.convert(src, tmp_path / "r.bcs")
    flat = nifti1(tmp_path / "f.nii", raw, 2, srow=[[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        brickcast.convert(flat, tmp_path / "f.bcs")
