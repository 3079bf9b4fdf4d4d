"""The napari reader and camera mapping, without napari or a display."""

from __future__ import annotations

import importlib
import importlib.resources
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import brickcast
from brickcast import _napari
from conftest import IN_CI, phantom


def test_reader_claims_only_stores(tmp_path):
    assert _napari.napari_get_reader(str(tmp_path / "v.bcs")) is _napari.read_store
    assert _napari.napari_get_reader(str(tmp_path / "V.BCS")) is _napari.read_store
    assert _napari.napari_get_reader([str(tmp_path / "v.bcs")]) is _napari.read_store
    assert _napari.napari_get_reader(str(tmp_path / "v.tif")) is None
    assert _napari.napari_get_reader([str(tmp_path / "a.bcs"), str(tmp_path / "b.tif")]) is None
    # Several stores (napari's stack=True): the stack reader.
    assert _napari.napari_get_reader([str(tmp_path / "a.bcs"), str(tmp_path / "b.BCS")]) \
        is _napari.read_stack


def test_stores_stack_lazily_or_say_why_not(tmp_path):
    vols = [phantom((20, 24, 28), np.uint16, seed=s) for s in (1, 2, 3)]
    paths = []
    for i, v in enumerate(vols):
        paths.append(str(tmp_path / f"t{i}.bcs"))
        brickcast.write_store(v, paths[-1], spacing=(1, 1, 2), brick=8)
    [(data, meta, kind)] = _napari.read_stack(paths)
    assert kind == "image" and meta["multiscale"] and meta["scale"] == (1.0, 2.0, 1.0, 1.0)
    assert [d.shape for d in data][:2] == [(3, 20, 24, 28), (3, 10, 12, 14)]
    stack = np.stack(vols)
    reads = [d.renderer.region_reads["regions"] for d in data[0].members]
    view = data[0][:, :, 3:20, :][1:, 7]  # napari's order: the on-screen box, then the plane
    assert isinstance(view, brickcast.LevelStack) and view.shape == (2, 17, 28)
    assert [d.renderer.region_reads["regions"] for d in data[0].members] == reads  # lazy
    assert np.array_equal(view, stack[1:, 7, 3:20, :])
    one = data[0][2, 5]  # one store's plane: that store's bricks only
    assert isinstance(one, brickcast.LevelArray) and np.array_equal(one, vols[2][5])
    after = [d.renderer.region_reads["regions"] for d in data[0].members]
    assert after == [reads[0], reads[1] + 1, reads[2] + 2]
    with pytest.raises(IndexError, match="out of bounds"):
        data[0][3]
    odd = str(tmp_path / "odd.bcs")
    brickcast.write_store(phantom((20, 24, 29), np.uint16), odd, spacing=(1, 1, 2), brick=8)
    with pytest.raises(ValueError, match="cannot stack stores of different shapes"):
        _napari.read_stack(paths + [odd])
    other = str(tmp_path / "other.bcs")
    brickcast.write_store(vols[0], other, spacing=(1, 1, 3), brick=8)
    with pytest.raises(ValueError, match="cannot stack stores of different spacing"):
        _napari.read_stack([paths[0], other])


def test_the_layer_is_placed_at_the_origin_and_copies(tmp_path):
    import copy
    import pickle

    vol = phantom((20, 24, 28), np.uint16, seed=6)
    path = tmp_path / "Upper.BCS"
    brickcast.write_store(vol, path, spacing=(0.5, 1, 2), origin=(10, -4, 7.5), brick=8)
    reader = _napari.napari_get_reader(str(path))
    [(data, meta, kind)] = reader(str(path))
    assert meta["translate"] == (7.5, -4.0, 10.0) and meta["scale"] == (2.0, 1.0, 0.5)
    r = data[0].renderer
    assert meta["contrast_limits"] == r.default_tf_range()
    assert meta["metadata"] == {"brickcast_path": str(path.resolve()), "brickcast_channel": 0}
    # napari's "Duplicate layer" deep-copies the data; saving a session pickles it.
    assert pickle.loads(pickle.dumps(meta)) == meta
    again = pickle.loads(pickle.dumps(data))
    assert [d.shape for d in again] == [d.shape for d in data]
    assert np.array_equal(again[1][3], np.asarray(data[1][3]))
    assert copy.deepcopy(data)[0] is data[0]


def test_reader_gives_a_lazy_multiscale_layer(tmp_path):
    vol = phantom((40, 48, 56), np.uint16)
    path = tmp_path / "v.bcs"
    brickcast.write_store(vol, path, spacing=(0.5, 1, 2), brick=16)
    [(data, meta, kind)] = _napari.read_store(str(path))
    assert kind == "image" and meta["multiscale"] and meta["scale"] == (2.0, 1.0, 0.5)
    assert [d.shape for d in data] == [(40, 48, 56), (20, 24, 28), (10, 12, 14)]
    assert all(isinstance(d, brickcast.LevelArray) and d.dtype == np.uint16 for d in data)
    assert meta["contrast_limits"] == brickcast.open(path).default_tf_range()
    assert _napari.layer_renderer(type("L", (), {"data": data, "multiscale": True})) is data[0].renderer
    # What napari does in 2D: one plane of level 0, and a coarse plane.
    assert np.array_equal(data[0][17], vol[17])
    assert np.array_equal(data[0][:, 30, :], vol[:, 30, :])
    assert data[2][3].shape == (12, 14)


def test_reader_gives_one_layer_per_channel_in_its_colour(cli, tmp_path):
    shape = (20, 24, 28)
    a, b = tmp_path / "a.raw", tmp_path / "b.raw"
    va = phantom(shape, seed=1)
    vb = (np.roll(phantom(shape, seed=2), 7, axis=2) // 2).astype(np.uint8)
    va.tofile(a)
    vb.tofile(b)
    store = tmp_path / "two.bcs"
    cli("convert", a, b, "--dims", f"{shape[2]},{shape[1]},{shape[0]}", "--dtype", "u8",
        "--brick", "8", "-o", store)
    layers = _napari.read_store(str(store))
    assert len(layers) == 2
    for c, ((data, meta, kind), vol) in enumerate(zip(layers, (va, vb))):
        assert kind == "image"
        assert meta["colormap"] == ("green", "magenta")[c]
        assert meta["blending"] == "additive"
        assert meta["metadata"]["brickcast_channel"] == c
        assert meta["name"].endswith(f"[channel {c}]")
        assert meta["contrast_limits"] == (float(vol.min()), float(vol.max()))
        level0 = data[0] if meta["multiscale"] else data
        # Each layer's planes are its own channel's voxels.
        assert np.array_equal(level0[11], vol[11])
        assert np.array_equal(level0[:, 5, :], vol[:, 5, :])
    r = brickcast.open(store)
    with pytest.raises(ValueError, match="no channel 2"):
        r.level(0, 2)


def marker_volume(points):
    vol = np.zeros((33, 33, 33), np.uint8)
    for x, y, z in points:
        vol[z, y, x] = 255
    return vol


def peak(img):
    g = img[..., 0].astype(int)
    y, x = np.unravel_index(np.argmax(g), g.shape)
    return int(x), int(y)


def test_camera_mapping_places_the_centre_and_scales_by_zoom():
    # Looking along +z with screen-up along -y (napari's (z, y, x) order): screen-right is
    # view × up = +x, as in vispy's right-handed camera.
    centre = (12, 20, 16)  # x, y, z
    right = (centre[0] + 8, centre[1], centre[2])
    above = (centre[0], centre[1] - 6, centre[2])
    r = brickcast.from_array(marker_volume([centre]))
    r_right = brickcast.from_array(marker_volume([right]))
    r_above = brickcast.from_array(marker_volume([above]))
    kw = _napari.camera_to_render(
        view_direction=(1, 0, 0), up_direction=(0, -1, 0), center=centre[::-1], zoom=4.0,
        canvas_size=(201, 161), dims=(33, 33, 33), spacing=(1, 1, 1))
    assert kw["view"] == (0, 0, 1) and kw["up"] == (0, -1, 0) and kw["focus"] == centre
    opts = dict(compositing="mip", **kw)
    assert peak(r.render(**opts)) == (100, 80)  # the centre is the canvas centre
    assert peak(r_right.render(**opts)) == (100 + 32, 80)  # 8 world units × 4 px per unit
    assert peak(r_above.render(**opts)) == (100, 80 - 24)  # 6 up


def test_camera_mapping_of_an_oblique_view_with_spacing():
    spacing = (1.0, 1.0, 2.0)
    d = np.array([1.0, 0.5, -0.3])  # x, y, z
    d /= np.linalg.norm(d)
    u = np.array([0.0, 0.0, 1.0])
    u -= d * (d @ u)
    u /= np.linalg.norm(u)
    rvec = np.cross(d, u)
    centre_w = np.array([16.0, 16.0, 32.0])  # world units: voxel (16, 16, 16)
    marker = np.round((centre_w + 10 * rvec) / spacing).astype(int)
    offset = (marker * spacing - centre_w) @ rvec  # the marker's distance right of centre
    r = brickcast.from_array(marker_volume([(16, 16, 16), tuple(marker)]), spacing=spacing)
    kw = _napari.camera_to_render(d[::-1], u[::-1], centre_w[::-1], 3.0, (151, 151),
                                  (33, 33, 33), spacing)
    img = r.render(compositing="mip", **kw)[..., 0].astype(int)
    assert img[75, 75] == img.max()
    x, y = 75 + 3.0 * offset, 75 - 3.0 * ((marker * spacing - centre_w) @ u)
    assert img[int(round(y)), int(round(x))] > 0.5 * img.max()
    # napari zoom that shows the bounding sphere across the larger side is brickcast's zoom 1.
    radius = _napari.bounding_radius((33, 33, 33), spacing)
    kw1 = _napari.camera_to_render(d[::-1], u[::-1], centre_w[::-1], 151 / (2 * radius),
                                   (151, 101), (33, 33, 33), spacing)
    assert kw1["zoom"] == pytest.approx(1.0) and "perspective" not in kw1
    # Perspective: napari's field of view spans the canvas height, brickcast's the larger
    # side; the eye is napari's, height / (zoom · 2 tan(FOV/2)) before the centre.
    kw2 = _napari.camera_to_render(d[::-1], u[::-1], centre_w[::-1], 2.0, (151, 101),
                                   (33, 33, 33), spacing, perspective=30)
    assert kw2["perspective"] == 30.0 and kw2["zoom"] == pytest.approx(101 / 151)
    eye = np.array(kw2["focus"]) - radius / np.sin(np.radians(15)) * d
    napari_eye = centre_w - 101 / (2.0 * 2 * np.tan(np.radians(15))) * d
    assert np.allclose(eye, napari_eye)


def test_perspective_mapping_keeps_napari_scale_at_the_centre():
    # A marker 6 world units right of the centre, on the focal plane, lands 6 × zoom pixels
    # right of the image centre in perspective as in napari (its scale there is `zoom`).
    centre, zoom = (16, 16, 16), 3.0
    right = (centre[0] + 6, centre[1], centre[2])
    r = brickcast.from_array(marker_volume([centre, right]))
    kw = _napari.camera_to_render((1, 0, 0), (0, -1, 0), centre[::-1], zoom, (121, 81),
                                  (33, 33, 33), (1, 1, 1), perspective=40)
    img = r.render(compositing="mip", **kw)[..., 0].astype(int)
    row = img[40]
    assert row[60] == img.max()
    assert row[60 + 18] > 0.5 * img.max() and row[60 + 18] >= row[60 + 16:60 + 21].max()


def test_the_handedness_of_napari_orientations():
    class Cam:
        def __init__(self, handedness):
            self.handedness = handedness
    assert _napari.mirrored(Cam("right")) and not _napari.mirrored(Cam("left"))
    assert not _napari.mirrored(object())  # napari < 0.6


def test_the_manifest_validates():
    if IN_CI:
        import npe2  # run_tests.sh installs it: required under CI
    else:
        npe2 = pytest.importorskip("npe2")
    text = importlib.resources.files("brickcast").joinpath("napari.yaml").read_text()
    manifest = npe2.PluginManifest.from_file(
        str(importlib.resources.files("brickcast").joinpath("napari.yaml")))
    assert manifest.name == "brickcast" and "*.bcs" in text
    # Every command resolves to a callable of this package.
    for c in manifest.contributions.commands:
        assert callable(_resolve(c.python_name))
    exe = shutil.which("npe2", path=os.path.dirname(sys.executable)) or shutil.which("npe2")
    if exe:
        r = subprocess.run([exe, "validate", "brickcast"], capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr


def _resolve(python_name: str):
    mod, _, attr = python_name.partition(":")
    return getattr(importlib.import_module(mod), attr)

