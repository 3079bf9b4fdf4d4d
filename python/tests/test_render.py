"""Renders through Python equal the CLI's, bit for bit (PNG pixels and the float .npy)."""

from __future__ import annotations

import numpy as np
import pytest

import brickcast
from conftest import phantom, read_png, shared_volume

# (Renderer.render keyword arguments, the same as `brickcast render` options)
CASES = [
    ({}, []),
    (dict(view=(1, 1, 1), tf="bone"), ["--view", "1,1,1", "--tf", "bone"]),
    (
        dict(view=(0, 1, 0.15), up=(0, 0, -1), tf="viridis", tf_range=(20, 230), step=0.5),
        ["--view", "0,1,0.15", "--up", "0,0,-1", "--tf", "viridis", "--tf-range", "20,230", "--step", "0.5"],
    ),
    (dict(compositing="mip", view=(1, 0.3, 0)), ["--compositing", "mip", "--view", "1,0.3,0"]),
    (dict(compositing="minip", view=(1, 0.3, 0)), ["--compositing", "minip", "--view", "1,0.3,0"]),
    (dict(compositing="average"), ["--compositing", "average"]),
    (
        dict(compositing="attenuated_mip", attenuation=0.2),
        ["--compositing", "attenuated-mip", "--attenuation", "0.2"],
    ),
    (dict(compositing="additive", tf="hot"), ["--compositing", "additive", "--tf", "hot"]),
    (
        dict(compositing="iso", iso_threshold=120, view=(1, 1, 1)),
        ["--compositing", "iso", "--iso-threshold", "120", "--view", "1,1,1"],
    ),
    (
        dict(compositing="iso", tf="viridis", tf_range=(0, 255), shading_params=(0.2, 0.8, 0.5, 16)),
        ["--compositing", "iso", "--tf", "viridis", "--tf-range", "0,255", "--shading-params", "0.2,0.8,0.5,16"],
    ),
    (
        dict(zoom=2.5, focus=(20, 30, 25), azimuth=30, elevation=15, tf="hot"),
        ["--zoom", "2.5", "--focus", "20,30,25", "--azimuth", "30", "--elevation", "15", "--tf", "hot"],
    ),
    (
        dict(crop=(0, 40, 0, 30, 5, 35), background=(0.1, 0.1, 0.2), tf="coolwarm"),
        ["--crop", "0,40,0,30,5,35", "--background", "0.1,0.1,0.2", "--tf", "coolwarm"],
    ),
    (dict(perspective=35, view=(1, -1, 0.5)), ["--perspective", "35", "--view", "1,-1,0.5"]),
    (dict(level=1, tf="bone"), ["--level", "1", "--tf", "bone"]),
    (dict(lod="auto:2"), ["--lod", "auto:2"]),
    (dict(mode="program", kernel="scalar"), ["--mode", "program", "--kernel", "scalar"]),
    (dict(mode="conventional", size=(33, 17)), ["--mode", "conventional", "--size", "33x17"]),
    (dict(shading=True, tf="bone"), ["--shading", "--tf", "bone"]),
    (
        dict(shading=True, shading_params=(0.2, 0.8, 0.5, 16)),
        ["--shading", "--shading-params", "0.2,0.8,0.5,16"],
    ),
]


@pytest.fixture(scope="module")
def store(tmp_path_factory, cli):
    """A store converted by the CLI from a raw file of a generated volume (halo 2: shading)."""
    d = tmp_path_factory.mktemp("render")
    vol = phantom((40, 48, 56))
    raw = d / "vol.raw"
    vol.tofile(raw)
    path = d / "vol.bcs"
    cli("convert", raw, "--dims", "56,48,40", "--dtype", "u8", "--spacing", "1,1.25,0.8",
        "-o", path, "--brick", "16", "--halo", "2")
    return path


@pytest.mark.parametrize("kwargs,args", CASES, ids=[" ".join(a) or "defaults" for _, a in CASES])
def test_render_equals_cli_png_and_npy(store, cli, tmp_path, kwargs, args):
    kwargs = dict(kwargs)
    kwargs.setdefault("size", (64, 48))
    if "--size" not in args:
        args = args + ["--size", "64x48"]
    png, npy = tmp_path / "cli.png", tmp_path / "cli.npy"
    cli("render", store, "-o", png, "--out-npy", npy, *args)
    r = brickcast.open(store, memory="4MiB")
    img = r.render(**kwargs)
    assert img.dtype == np.uint8 and img.shape == (kwargs["size"][1], kwargs["size"][0], 4)
    want = read_png(png)
    assert np.array_equal(img, want), f"{np.count_nonzero(img != want)} bytes differ"
    f = r.render(dtype="float32", **kwargs)
    ref = np.load(npy)
    assert f.dtype == np.float32 and f.shape == ref.shape
    assert np.array_equal(f.view(np.uint32), ref.view(np.uint32))
    # The image does not depend on what earlier frames left in the cache.
    assert np.array_equal(r.render(**kwargs), want)


def test_tf_array_and_colormap_equal_the_same_points_in_a_file(store, cli, tmp_path):
    rgba = np.array([[0, 0, 0, 0], [0.9, 0.2, 0.1, 0.05], [1, 0.8, 0.3, 0.6], [1, 1, 1, 0.9]])
    tf = tmp_path / "points.tf"
    n = len(rgba)
    tf.write_text("range 10 240\n" + "".join(
        f"{i / (n - 1)!r} {float(a)!r} {float(r)!r} {float(g)!r} {float(b)!r}\n"
        for i, (r, g, b, a) in enumerate(rgba)))
    png = tmp_path / "cli.png"
    cli("render", store, "-o", png, "--tf", tf, "--size", "48x40", "--view", "1,0.5,0.2")
    want = read_png(png)
    r = brickcast.open(store)
    opts = dict(size=(48, 40), view=(1, 0.5, 0.2))
    assert np.array_equal(r.render(tf=rgba, tf_range=(10, 240), **opts), want)
    assert np.array_equal(r.render(tf=str(tf), **opts), want)
    # (N, 5) rows: s, r, g, b, a.
    s = np.linspace(0, 1, n)[:, None]
    assert np.array_equal(r.render(tf=np.hstack([s, rgba]), tf_range=(10, 240), **opts), want)

    class Colormap:
        """Duck-typed like matplotlib's: called on values in [0, 1], returns RGBA rows."""

        def __call__(self, x):
            x = np.asarray(x)
            return np.stack([np.interp(x, s[:, 0], rgba[:, k]) for k in range(4)], axis=-1)

    # Sampled at 256 points of the same piecewise-linear function: the same table, nearly;
    # compare with the equivalent 256-point array exactly, and with the file loosely.
    cm = Colormap()
    table = cm(np.linspace(0, 1, 256))
    a = r.render(tf=cm, tf_range=(10, 240), **opts)
    assert np.array_equal(a, r.render(tf=table, tf_range=(10, 240), **opts))
    assert np.abs(a.astype(int) - want.astype(int)).max() <= 2


def test_cthead_from_shared_data_equals_cli(cli, tmp_path):
    v = shared_volume("cthead")
    nx, ny, nz = v["dims"]
    store = tmp_path / "cthead.bcs"
    cli("convert", v["path"], "--dims", f"{nx},{ny},{nz}", "--dtype", "u16", "--spacing", "1,1,2",
        "-o", store)
    png = tmp_path / "cthead.png"
    args = ["--view", "0,1,0.15", "--up", "0,0,-1", "--tf", "bone", "--tf-range", "400,3272",
            "--size", "96x96"]
    cli("render", store, "-o", png, *args)
    r = brickcast.open(store)
    img = r.render(view=(0, 1, 0.15), up=(0, 0, -1), tf="bone", tf_range=(400, 3272), size=(96, 96))
    assert np.array_equal(img, read_png(png))
    # The raw file opened directly (bricked in memory) renders the same image.
    direct = brickcast.open(v["path"], dims=(nx, ny, nz), dtype="u16", spacing=(1, 1, 2))
    assert np.array_equal(
        direct.render(view=(0, 1, 0.15), up=(0, 0, -1), tf="bone", tf_range=(400, 3272), size=(96, 96)),
        img,
    )


def test_stats_have_the_cli_keys(store, cli, tmp_path):
    import json

    stats = tmp_path / "s.json"
    cli("render", store, "-o", tmp_path / "x.png", "--size", "32x32", "--stats-json", stats)
    keys = set(json.loads(stats.read_text()))
    r = brickcast.open(store)
    assert r.last_stats is None
    r.render(size=(32, 32))
    s = r.last_stats
    assert set(s) == keys
    assert s["width"] == 32 and s["bricks_read"] > 0 and s["total_s"] > 0
    r.render(size=(32, 32))
    assert r.last_stats["bricks_read"] == 0 and r.last_stats["cache_hits"] > 0


def test_progressive_passes_end_in_the_exact_image(store):
    r = brickcast.open(store)
    opts = dict(size=(40, 40), tf="bone", view=(1, 1, 0))
    passes = list(r.render_progressive(**opts))
    levels = [lvl for lvl, _ in passes]
    assert levels == list(range(r.level_count - 1, -1, -1)) and len(levels) >= 2
    assert all(im.shape == (40, 40, 4) for _, im in passes)
    assert np.array_equal(passes[-1][1], r.render(**opts))
    r2 = brickcast.open(store)
    list(r2.render_progressive(**opts))
    s = r2.last_stats
    assert [p["level"] for p in s["passes"]] == levels
    assert 0 < s["first_image_s"] <= s["total_s"]
    # Stopping early cancels the rest; the renderer goes on exactly.
    it = r2.render_progressive(**opts)
    lvl, _ = next(it)
    assert lvl == levels[0]
    del it
    assert np.array_equal(r2.render(**opts), passes[-1][1])
    # Float passes too.
    *_, (lvl, f) = r2.render_progressive(dtype="float32", **opts)
    assert lvl == 0 and np.array_equal(f, r2.render(dtype="float32", **opts))


def test_show_without_ipython_returns_a_png(store, tmp_path):
    r = brickcast.open(store)
    img = r.render(size=(24, 16), tf="hot")
    shown = brickcast.show(r, size=(24, 16), tf="hot")
    if shown is None:  # IPython present and active: displayed instead
        pytest.skip("IPython is active")
    p = tmp_path / "shown.png"
    shown.save(p)
    assert np.array_equal(read_png(p), img)
    assert shown._repr_png_() == brickcast.to_png(img)
    # A float image converts like the CLI's PNG for grey images.
    g = r.render(size=(24, 16), dtype="float32")
    brickcast.show(g).save(p)
    assert np.array_equal(read_png(p), r.render(size=(24, 16)))


def test_render_while_a_progressive_iterator_is_unfinished(store):
    """A half-consumed progressive render never blocks a render on the same renderer."""
    import threading

    r = brickcast.open(store)
    opts = dict(size=(40, 40), tf="bone")
    it = r.render_progressive(**opts)
    next(it)
    done = {}

    def render():
        done["img"] = r.render(**opts)

    t = threading.Thread(target=render)
    t.start()
    t.join(timeout=60)
    assert not t.is_alive(), "render blocked behind the unfinished progressive iterator"
    rest = list(it)
    assert np.array_equal(rest[-1][1], done["img"])


def test_channels_equal_the_cli_channel_tf(cli, tmp_path):
    # Two channels of one store (docs/rendering.md § Channels): Python's `channels=` list and
    # the CLI's --channel-tf give the same image; a malformed list is one ValueError line.
    shape = (20, 24, 28)
    a, b = tmp_path / "a.raw", tmp_path / "b.raw"
    phantom(shape, seed=1).tofile(a)
    np.roll(phantom(shape, seed=2), 7, axis=2).tofile(b)
    store = tmp_path / "two.bcs"
    dims = f"{shape[2]},{shape[1]},{shape[0]}"
    cli("convert", a, b, "--dims", dims, "--dtype", "u8", "-o", store)
    png = tmp_path / "cli.png"
    cli(
        "render", store, "-o", png, "--size", "40x32",
        "--channel-tf", "0:green:20,250", "--channel-tf", "1:magenta:30,240",
    )
    r = brickcast.open(store)
    assert r.info["channels"] == 2
    img = r.render(
        size=(40, 32),
        channels=[
            {"channel": 0, "color": "green", "range": (20, 250)},
            {"channel": 1, "color": "magenta", "range": [30, 240]},
        ],
    )
    assert np.array_equal(img, read_png(png))
    # MIP of both channels (each its own maximum, colours added): the CLI's image too.
    mip_png = tmp_path / "mip.png"
    cli(
        "render", store, "-o", mip_png, "--size", "40x32", "--compositing", "mip",
        "--channel-tf", "0:green:20,250", "--channel-tf", "1:magenta:30,240",
    )
    mip = r.render(
        size=(40, 32),
        compositing="mip",
        channels=[
            {"channel": 0, "color": "green", "range": (20, 250)},
            {"channel": 1, "color": "magenta", "range": [30, 240]},
        ],
    )
    assert mip.shape == (32, 40, 4) and mip.any()
    assert np.array_equal(mip, read_png(mip_png))
    assert not np.array_equal(mip, img)
    with pytest.raises(ValueError, match="channels") as e:
        r.render(size=(8, 8), channels=[{"channel": 0, "colour": "green"}])
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="channel 4 does not exist"):
        r.render(size=(8, 8), channels=[{"channel": 4}])


def test_iso_threshold_is_checked(store):
    r = brickcast.open(store)
    with pytest.raises(ValueError, match="iso_threshold"):
        r.render(compositing="iso", iso_threshold=float("nan"), size=(16, 16))
    a = r.render(compositing="iso", iso_threshold=60, size=(32, 32))
    b = r.render(compositing="iso", iso_threshold=180, size=(32, 32))
    assert not np.array_equal(a, b), "the threshold changed nothing"
