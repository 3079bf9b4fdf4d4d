"""The plugin in a real napari with Qt (run under Xvfb: scripts/test-all.sh uses xvfb-run):
brickcast's render of napari's camera against napari's own 3-D screenshot, the live view
following the camera and the layer, and no warnings from the plugin. Skipped without a
display or napari's Qt; required under CI."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

import brickcast
from brickcast import _napari
from conftest import IN_CI

if IN_CI:
    import napari  # noqa: F401 - required under CI (run_tests.sh installs it)
    import pytestqt  # noqa: F401
else:
    pytest.importorskip("napari")
    pytest.importorskip("pytestqt")
    pytest.importorskip("qtpy")
if not os.environ.get("DISPLAY"):
    if IN_CI:
        raise RuntimeError("no DISPLAY: run the napari tests under xvfb-run")
    pytest.skip("no display (run under xvfb-run)", allow_module_level=True)

import napari  # noqa: E402
from scipy import ndimage  # noqa: E402

#: Marker balls (x, y, z, radius) placed with no symmetry: a mirrored or rotated image puts
#: them elsewhere.
BALLS = [(10, 33, 12, 3), (22, 9, 31, 3), (36, 24, 8, 3), (30, 38, 36, 3)]
SHAPE = (48, 48, 48)  # z, y, x


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    z, y, x = np.indices(SHAPE)
    vol = np.zeros(SHAPE, np.uint8)
    for bx, by, bz, rad in BALLS:
        vol[(x - bx) ** 2 + (y - by) ** 2 + (z - bz) ** 2 <= rad * rad] = 255
    path = tmp_path_factory.mktemp("qt") / "balls.bcs"
    brickcast.write_store(vol, path, spacing=(1, 1, 1), brick=16, levels=0)
    return path


@pytest.fixture(scope="module")
def plugin_warnings():
    """Warnings raised from the plugin's code while the module's tests ran."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield caught


@pytest.fixture(scope="module")
def window(store, plugin_warnings):
    v = napari.Viewer(show=True)  # one window for the module: napari takes seconds to start
    yield v
    v.close()


@pytest.fixture
def viewer(window, store, qtbot):
    """The window with the store's layer alone, napari's defaults, in 3-D, MIP over 0–255."""
    window.layers.clear()
    [layer] = window.open(str(store), plugin="brickcast")
    layer.rendering = "mip"
    layer.contrast_limits = (0, 255)
    cam = window.scene.camera
    cam.orientation = ("towards", "down", "right")
    cam.perspective = 0
    window.dims.ndisplay = 3
    return window


def centres(image):
    """Centroids (x, y) of the bright blobs of an RGBA image, sorted."""
    mask = image[..., :3].max(axis=2) > 100
    labels, n = ndimage.label(mask)
    cs = ndimage.center_of_mass(mask, labels, range(1, n + 1))
    return sorted((float(c[1]), float(c[0])) for c in cs)


VIEWS = [
    ((1, 0, 0), (0, -1, 0)),
    ((0.3, 0.8, -0.5), (0, 0, 1)),
    ((-0.7, 0.2, 0.6), (0, 1, 0)),
]


@pytest.mark.parametrize("orientation", [("towards", "down", "right"), ("away", "down", "right"),
                                         ("towards", "up", "left")])
@pytest.mark.parametrize("perspective", [0, 30])
def test_balls_land_where_napari_draws_them(viewer, orientation, perspective):
    cam = viewer.scene.camera
    cam.orientation = orientation
    cam.perspective = perspective
    for view, up in VIEWS:
        cam.set_view_direction(view, up)
        cam.zoom = 7.0
        theirs = centres(viewer.screenshot(canvas_only=True, flash=False))
        ours = centres(_napari.render_view(viewer))
        assert len(theirs) == len(BALLS) and len(ours) == len(theirs), (view, theirs, ours)
        offsets = [np.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(theirs, ours)]
        assert max(offsets) < 1.5, (orientation, perspective, view, theirs, ours)


def _wait_exact(qtbot, widget, after=0):
    qtbot.waitUntil(
        lambda: widget.shown is not None and widget.shown[0] > after and widget.shown[2]
        and widget.shown[0] == widget.generation, timeout=60000)
    return widget.image


def test_the_live_view_follows_the_camera_and_the_layer(viewer, qtbot):
    widget = _napari.BrickcastView(viewer)
    viewer.window.add_dock_widget(widget, name="brickcast 3-D view")
    first = _wait_exact(qtbot, widget)
    assert np.array_equal(first, _napari.render_view(viewer))
    g = widget.generation
    viewer.scene.camera.set_view_direction((0.3, 0.8, -0.5), (0, 0, 1))
    moved = _wait_exact(qtbot, widget, g)
    assert widget.generation > g and not np.array_equal(moved, first)
    assert np.array_equal(moved, _napari.render_view(viewer))
    # Camera changes faster than frames: the newest wins, older renders are cancelled.
    g = widget.generation
    for angle in range(5, 50, 5):
        viewer.scene.camera.angles = (angle, 2 * angle, 90)
    last = _wait_exact(qtbot, widget, g)
    assert np.array_equal(last, _napari.render_view(viewer))
    # One exact frame for the nine changes: the camera rested once (the previews before it
    # are of the newest change only).
    assert len({f[0] for f in widget.history if f[0] > g and f[2]}) == 1
    layer = viewer.layers[0]
    g = widget.generation
    layer.colormap = "red"
    red = _wait_exact(qtbot, widget, g)
    assert red[..., 0].max() > 200 and red[..., 1].max() == 0 and red[..., 2].max() == 0
    g = widget.generation
    layer.opacity = 0.5
    half = _wait_exact(qtbot, widget, g)
    assert abs(int(half[..., 0].max()) - round(int(red[..., 0].max()) * 0.5)) <= 1
    # Add as layer, twice: the stills are new layers (selected), the view keeps its layer.
    a = widget.add_as_layer()
    b = widget.add_as_layer()
    assert a.rgb and b.rgb and len(viewer.layers) == 3 and viewer.layers.selection.active is b
    g = widget.generation
    viewer.scene.camera.zoom *= 1.5
    _wait_exact(qtbot, widget, g)
    assert widget.layer is layer
    # 2-D mode: the view says so instead of rendering hidden 3-D angles.
    g = widget.generation
    viewer.dims.ndisplay = 2
    assert widget.generation == g and "3-D" in widget.status.text()
    # Closed, it stops listening to napari.
    viewer.dims.ndisplay = 3
    _wait_exact(qtbot, widget, g)
    widget.close()
    g = widget.generation
    viewer.scene.camera.zoom *= 0.8
    layer.colormap = "gray"
    assert widget.generation == g


def test_the_manifest_widget_opens_through_napari(viewer, qtbot):
    dock, widget = viewer.window.add_plugin_dock_widget("brickcast", "brickcast 3-D view")
    try:
        _wait_exact(qtbot, widget)
        assert widget.layer == viewer.layers[0]  # napari hands the widget proxies
        assert np.array_equal(widget.image, _napari.render_view(viewer))
    finally:
        viewer.window.remove_dock_widget(dock)


def test_rendering_modes_reach_the_render(viewer):
    layer = viewer.layers[0]
    for rendering, compositing in _napari.RENDERING.items():
        layer.rendering = rendering
        assert _napari.view_request(viewer, layer)[1]["compositing"] == compositing
    layer.rendering = "iso"
    layer.iso_threshold = 128
    kw = _napari.view_request(viewer, layer)[1]
    assert kw["iso_threshold"] == 128 and kw["tf_range"] == (0, 255)
    layer.rendering = "attenuated_mip"
    layer.attenuation = 0.2
    assert _napari.view_request(viewer, layer)[1]["attenuation"] == pytest.approx(0.2)


def test_the_plugin_raised_no_warnings(plugin_warnings):
    # Last in the module: every warning the tests above caused, from the plugin's files.
    here = os.path.dirname(brickcast.__file__)
    ours = [f"{w.filename}:{w.lineno}: {w.message}" for w in plugin_warnings
            if os.path.abspath(w.filename).startswith(here)]
    assert ours == []
