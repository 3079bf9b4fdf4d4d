"""The default transfer-function range (docs/rendering.md § The default range): without
``tf_range`` (or with ``tf_range="auto"``) a frame maps ``Renderer.default_tf_range()``, the
range ``brickcast render`` uses without ``--tf-range``; ``"full"`` is ``[min(0, vmin), vmax]``."""

from __future__ import annotations

import numpy as np
import pytest

import brickcast
from conftest import phantom


def test_no_range_is_the_automatic_one_and_full_is_the_old_default():
    vol = phantom((32, 36, 40), dtype=np.uint16)
    r = brickcast.from_array(vol, brick=8)
    lo, hi = r.default_tf_range()
    assert lo < hi
    opts = dict(size=(40, 32), view=(1, 0.3, -0.8))
    none = r.render(**opts)
    assert np.array_equal(none, r.render(tf_range="auto", **opts))
    assert np.array_equal(none, r.render(tf_range=(lo, hi), **opts))
    full = r.render(tf_range="full", **opts)
    vmin, vmax = float(vol.min()), float(vol.max())
    assert np.array_equal(full, r.render(tf_range=(min(0.0, vmin), vmax), **opts))
    assert not np.array_equal(none, full)
    assert r.request(tf_range="full")["tf_range"] == "full"
    assert r.request()["tf_range"] is None


def test_bad_range_words_raise_value_error():
    r = brickcast.from_array(phantom((16, 16, 16)), brick=8)
    with pytest.raises(ValueError, match="tf_range"):
        r.render(tf_range="most", size=(8, 8))
