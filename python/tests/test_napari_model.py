"""The plugin in napari's viewer model: napari's own reading, slicing and layer actions, no
Qt (napari is required under CI: run_tests.sh installs it)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import brickcast
from conftest import IN_CI, phantom

if IN_CI:
    import napari  # noqa: F401 - required under CI
else:
    pytest.importorskip("napari")

from napari.components import ViewerModel  # noqa: E402
from napari.layers import Layer  # noqa: E402


@pytest.fixture(autouse=True)
def plugins():
    # A napari without Qt has not looked for plugins yet (napari.Viewer does): npe2's.
    import npe2

    npe2.PluginManager.instance().discover()


@pytest.fixture
def store(tmp_path):
    vol = phantom((64, 48, 40), np.uint16, seed=9)
    path = tmp_path / "v.bcs"
    brickcast.write_store(vol, path, spacing=(1, 1, 2), origin=(3, 2, 1), brick=8)
    return vol, path


def test_napari_opens_a_store_with_the_plugin(store):
    vol, path = store
    viewer = ViewerModel()
    [layer] = viewer.open(str(path), plugin="brickcast")
    assert layer.multiscale and layer.data[0].shape == vol.shape
    assert tuple(layer.translate) == (1.0, 2.0, 3.0) and tuple(layer.scale) == (2.0, 1.0, 1.0)
    assert tuple(layer.contrast_limits) == layer.data[0].renderer.default_tf_range()
    [stacked] = viewer.open([str(path), str(path)], stack=True, plugin="brickcast")
    assert stacked.ndim == 4 and stacked.data[0].shape == (2,) + vol.shape
    assert tuple(stacked.translate) == (0.0, 1.0, 2.0, 3.0)


def test_a_z_step_reads_one_plane_of_bricks(store):
    vol, path = store
    viewer = ViewerModel()
    [layer] = viewer.open(str(path), plugin="brickcast")
    r = layer.data[0].renderer
    layer.locked_data_level = 0
    per_brick = r.info["data_bytes"] // r.info["total_brick_count"]
    for z in (5, 40, 63, 17):
        before = dict(r.region_reads)
        viewer.dims.set_current_step(0, z)
        read = {k: r.region_reads[k] - before[k] for k in before}
        # One brick row in z of level 0 (6 × 5 bricks), plus the thumbnail's plane of the
        # coarsest level (one brick): never the level.
        assert read["bricks"] == 6 * 5 + 1, (z, read)
    assert read["bytes"] < 40 * per_brick * 2


def test_a_z_step_in_a_stack_reads_one_plane_of_one_store(store):
    vol, path = store
    viewer = ViewerModel()
    [layer] = viewer.open([str(path), str(path)], stack=True, plugin="brickcast")
    layer.locked_data_level = 0
    members = layer.data[0].members
    viewer.dims.set_current_step(0, 1)
    for z in (3, 50):
        before = [m.renderer.region_reads["bricks"] for m in members]
        viewer.dims.set_current_step(1, z)
        read = [m.renderer.region_reads["bricks"] - b for m, b in zip(members, before)]
        assert read[0] == 0 and read[1] == 6 * 5 + 1, (z, read)  # plane + thumbnail's


def test_duplicate_layer_as_napari_does_it(store):
    vol, path = store
    viewer = ViewerModel()
    [layer] = viewer.open(str(path), plugin="brickcast")
    data, state, kind = layer.as_layer_data_tuple()
    twin = Layer.create(copy.deepcopy(data), state, kind)  # napari's "Duplicate layer"
    viewer.add_layer(twin)
    assert twin.data[0].renderer is layer.data[0].renderer
    assert np.array_equal(np.asarray(twin.data[0][7]), vol[7])
    copy.deepcopy(twin.metadata)


def test_a_channel_of_several_renders_alone_in_its_colour(cli, tmp_path):
    from brickcast import _napari

    shape = (20, 24, 28)
    a, b = tmp_path / "a.raw", tmp_path / "b.raw"
    va = phantom(shape, seed=1)
    (np.roll(phantom(shape, seed=2), 7, axis=2) // 2).astype(np.uint8).tofile(b)
    va.tofile(a)
    store = tmp_path / "two.bcs"
    cli("convert", a, b, "--dims", f"{shape[2]},{shape[1]},{shape[0]}", "--dtype", "u8",
        "--brick", "8", "-o", store)
    viewer = ViewerModel()
    layers = viewer.open(str(store), plugin="brickcast")
    viewer.dims.ndisplay = 3
    _, kw, _ = _napari.view_request(viewer, layers[1])
    assert kw["channels"] == [{"channel": 1, "color": "magenta",
                               "range": tuple(layers[1].contrast_limits)}]
    image = _napari.render_view(viewer, layers[1])
    assert image[..., 0].max() > 0 and image[..., 1].max() == 0  # magenta: red and blue only
    viewer.dims.ndisplay = 2
    with pytest.raises(ValueError, match="switch to the 3-D view"):
        _napari.view_request(viewer, layers[0])
