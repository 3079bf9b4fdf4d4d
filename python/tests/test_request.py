"""One request layer: Python's keywords and `brickcast render`'s flags become the same
`FrameSpec` (the request layer's description of a frame, which alone builds the engine's frame;
the viewer's messages are checked against the CLI's in crates/cli/src/args/tests.rs)."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import brickcast
from conftest import cli_path, phantom

# (Python keywords, the same frame as `brickcast render` flags)
CASES = [
    ({}, []),
    (
        dict(view=(1, 0.7, -0.4), up=(0, 0, 1), size=(64, 48), tf="bone", tf_range=(10, 200)),
        ["--view", "1,0.7,-0.4", "--up", "0,0,1", "--size", "64x48", "--tf", "bone",
         "--tf-range", "10,200"],
    ),
    (
        dict(compositing="mip", zoom=2.5, focus=(3, 4, 5), azimuth=30, elevation=-10,
             perspective=40, step=0.5, kernel="scalar"),
        ["--compositing", "mip", "--zoom", "2.5", "--focus", "3,4,5", "--azimuth", "30",
         "--elevation=-10", "--perspective", "40", "--step", "0.5", "--kernel", "scalar"],
    ),
    (
        dict(shading=True, shading_params=(0.2, 0.6, 0.4, 16), background=(0.1, 0.2, 0.3),
             crop=(1, 20, 2, 30, 3, 40), level=1, mode="program"),
        ["--shading", "--shading-params", "0.2,0.6,0.4,16", "--background", "0.1,0.2,0.3",
         "--crop", "1,20,2,30,3,40", "--level", "1", "--mode", "program"],
    ),
    (dict(lod="auto:2", mode="conventional"), ["--lod", "auto:2", "--mode", "conventional"]),
    (dict(lod="auto"), ["--lod", "auto"]),
]


@pytest.fixture(scope="module")
def renderer():
    return brickcast.from_array(phantom((24, 28, 32)), brick=8)


@pytest.mark.parametrize("kwargs,flags", CASES)
def test_keywords_and_flags_give_the_same_request(renderer, cli, tmp_path, kwargs, flags):
    got = renderer.request(**kwargs)
    # The CLI prints the request without opening its input.
    out = cli("render", tmp_path / "unused.bcs", "--print-request", *flags)
    assert out.returncode == 0, out.stderr
    assert got == json.loads(out.stdout)


def test_a_request_is_the_frame_that_renders(renderer):
    kw = dict(view=(1, 0.3, 0.2), tf="hot", size=(20, 16), tf_range=(0, 180))
    spec = renderer.request(**kw)
    assert spec["tf"] == {"name": "hot"} and spec["tf_range"] == [0.0, 180.0]
    assert spec["size"] == [20, 16] and spec["mode"] == "data"
    # An array transfer function is carried as control points (portable, exact).
    pts = renderer.request(tf=np.array([[0, 0, 0, 0], [1, 1, 1, 1.0]]))["tf"]["points"]
    assert pts == [[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]


@pytest.mark.parametrize(
    "kwargs,flags,words",
    [
        (dict(tf_range=(5, 5)), ["--tf-range", "5,5"], "LO must be below HI"),
        (dict(tf="rainbow"), ["--tf", "rainbow"], "neither a named map"),
        (dict(shading_params=(0.3, 0.7, 0.3, 32)), ["--shading-params", "0.3,0.7,0.3,32"], "applies only with"),
    ],
)
def test_errors_share_their_words_and_name_the_parameter_each_front_end_spells(
    renderer, cli, tmp_path, kwargs, flags, words
):
    # (`cli` skips the test, or fails it under CI, when no binary was built.)
    with pytest.raises(ValueError) as e:
        renderer.request(**kwargs)
    out = subprocess.run(
        [str(cli_path()), "render", str(tmp_path / "unused.bcs"), "--print-request", *flags],
        capture_output=True, text=True, timeout=60,
    )
    assert out.returncode != 0
    assert words in str(e.value) and words in out.stderr
    name = next(iter(kwargs))
    assert str(e.value).startswith(name) or f" {name}" in str(e.value), str(e.value)
    assert "--" + name.replace("_", "-") in out.stderr
