"""OME-Zarr images rendered in place through brickcast.open: level 0 equals the store's images,
the image's own levels are the renderer's, the index is found, notes are UserWarnings."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import brickcast


@pytest.fixture
def image(tmp_path, cli):
    """A 40×36×30 u16 volume as a store and as the OME-Zarr 0.5 image `export` writes of it."""
    z, y, x = np.mgrid[0:30, 0:36, 0:40]
    vol = (
        4000 * np.exp(-((x - 20) ** 2 + (y - 15) ** 2 + (z - 12) ** 2) / 120.0)
        + 37 * ((x * 7 + y * 3 + z) % 11)
    ).astype(np.uint16)
    store = tmp_path / "v.bcs"
    brickcast.write_store(vol, store, brick=16, halo=2, spacing=(1.0, 1.0, 1.5))
    zarr = tmp_path / "v.ome.zarr"
    cli("export", store, "-o", zarr)
    return store, zarr, vol


def test_level_0_in_place_equals_the_store(image, cli):
    store, zarr, vol = image
    lo, hi = float(vol.min()), float(vol.max())
    a = brickcast.open(store)
    with pytest.warns(UserWarning, match="no brickcast index"):
        b = brickcast.open(zarr, brick=16)
    # The exported image's datasets are the store's levels: same dims, spacing and offsets.
    where = lambda r: [(l["dims"], l["spacing"], l["offset"]) for l in r.info["levels"]]  # noqa: E731
    assert where(b) == where(a)
    for mode in ("data", "conventional", "program"):
        for view in ((0.0, 0.0, 1.0), (1.0, 0.4, -0.3)):
            kw = dict(view=view, size=(48, 40), tf="viridis", tf_range=(0.0, hi), mode=mode)
            assert np.array_equal(a.render(**kw), b.render(**kw)), (mode, view)
    # The level arrays are the image's voxels.
    assert np.array_equal(np.asarray(b.level(0)[:, :, :]), np.asarray(a.level(0)[:, :, :]))
    assert lo >= 0


def test_the_index_gives_the_store_default_range(image, cli, tmp_path):
    store, zarr, _ = image
    cli("index", zarr, "--brick", "16")
    assert (tmp_path / "v.ome.zarr.bcindex").is_file()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = brickcast.open(zarr, brick=16)
    a = brickcast.open(store)
    kw = dict(view=(0.3, -1.0, 0.5), size=(40, 40))
    assert np.array_equal(a.render(**kw), b.render(**kw))


def test_another_brick_size_ignores_the_index_with_a_warning(image, cli):
    _, zarr, _ = image
    cli("index", zarr, "--brick", "16")
    with pytest.warns(UserWarning, match="index ignored"):
        brickcast.open(zarr, brick=8)


def test_a_wide_type_is_refused_in_place_naming_the_image(tmp_path):
    (tmp_path / "w.zarr").mkdir()
    (tmp_path / "w.zarr" / ".zarray").write_text(
        '{"zarr_format": 2, "shape": [4, 4, 4], "chunks": [4, 4, 4], "dtype": "<u4", '
        '"compressor": null, "fill_value": 0, "order": "C", "filters": null}'
    )
    with pytest.raises((brickcast.StoreError, ValueError)) as e:
        brickcast.open(tmp_path / "w.zarr")
    assert "w.zarr" in str(e.value) and "convert" in str(e.value)
