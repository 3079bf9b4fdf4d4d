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


def _ome_zarr_channels(path, vols, spacing=(1.5, 1.0, 1.0)):
    """An OME-Zarr 0.4 image (Zarr v2, one uncompressed chunk) of axes c, z, y, x, written by
    hand from the specification (no zarr package in the test environment)."""
    import json

    data = np.stack(vols)
    path.mkdir()
    (path / ".zgroup").write_text(json.dumps({"zarr_format": 2}))
    axes = [{"name": "c", "type": "channel"}] + [
        {"name": n, "type": "space"} for n in ("z", "y", "x")
    ]
    ms = {
        "version": "0.4",
        "axes": axes,
        "datasets": [
            {
                "path": "0",
                "coordinateTransformations": [
                    {"type": "scale", "scale": [1.0, *spacing]}
                ],
            }
        ],
    }
    (path / ".zattrs").write_text(json.dumps({"multiscales": [ms]}))
    (path / "0").mkdir()
    meta = {
        "zarr_format": 2,
        "shape": list(data.shape),
        "chunks": list(data.shape),
        "dtype": "<u2",
        "compressor": None,
        "fill_value": 0,
        "order": "C",
        "filters": None,
        "dimension_separator": ".",
    }
    (path / "0" / ".zarray").write_text(json.dumps(meta))
    (path / "0" / "0.0.0.0").write_bytes(data.astype("<u2").tobytes())


def test_several_channels_in_place_equal_the_converted_store(tmp_path, cli):
    # channels="all": the image's channels as one image of several, no conversion; the same
    # pixels as the store `convert --channels all` makes of it.
    z, y, x = np.mgrid[0:20, 0:24, 0:28]
    a = (3000 * np.exp(-((x - 10) ** 2 + (y - 12) ** 2 + (z - 9) ** 2) / 40.0)).astype(np.uint16)
    b = (2500 * np.exp(-((x - 18) ** 2 + (y - 10) ** 2 + (z - 11) ** 2) / 30.0)).astype(np.uint16)
    zarr = tmp_path / "two.ome.zarr"
    _ome_zarr_channels(zarr, [a, b])
    store = tmp_path / "two.bcs"
    cli("convert", zarr, "--channels", "all", "-o", store)
    chans = [
        {"channel": 0, "color": "green", "range": (100, 3000)},
        {"channel": 1, "color": "magenta", "range": (100, 2500)},
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        r = brickcast.open(zarr, channels="all")
    assert r.info["channels"] == 2
    got = r.render(size=(40, 32), view=(0.3, 0.5, 1.0), channels=chans)
    want = brickcast.open(store).render(size=(40, 32), view=(0.3, 0.5, 1.0), channels=chans)
    assert got.any() and np.array_equal(got, want)
    with pytest.raises(ValueError, match="channels"):
        brickcast.open(zarr, channels="some")
