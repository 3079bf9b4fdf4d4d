"""A store changed in place under an open renderer never crashes the process: `open` reads with
`pread` unless `mmap=True` is asked for; the next frame is the original image or a one-line
`StoreError` naming the file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import brickcast
from conftest import phantom

VIEW = dict(view=(1, 0.7, 0.4), tf="bone", size=(48, 40))

# Run in a child process, so that a crash (SIGBUS) is reported as a failure of this test rather
# than the end of the test run. It opens the store with the default options, renders a frame of
# the coarsest level only (so that no brick of level 0 is in the cache), changes the file in
# place as `case` says, then renders level 0: every brick of that frame has to be read.
CHILD = r"""
import json, sys
import numpy as np
import brickcast

path, other, case, out = sys.argv[1:5]
view = json.loads(sys.argv[5])
r = brickcast.open(path, **json.loads(sys.argv[6]))
coarsest = r.level_count - 1
r.render(level=coarsest, **view)
assert r.last_stats["bricks_read"] > 0
data = open(other, "rb").read() if other != "-" else b""
with open(path, "r+b") as f:  # the same file (inode): changed in place, not replaced
    if case == "truncate-half":
        f.truncate(f.seek(0, 2) // 2)
    elif case == "truncate-header":
        f.truncate(300)
    elif case == "truncate-empty":
        f.truncate(0)
    elif case == "rewrite":
        f.write(data)
        f.truncate()
    else:
        raise SystemExit(f"unknown case {case}")
results = []
for _ in range(2):  # and the renderer goes on: a second frame behaves the same
    try:
        img = r.render(**view)
    except Exception as e:
        results.append({"error": type(e).__name__, "store_error": isinstance(e, brickcast.StoreError),
                        "os_error": isinstance(e, OSError), "message": str(e)})
    else:
        np.save(out, img)
        results.append({"image": out, "bricks_read": r.last_stats["bricks_read"]})
print(json.dumps(results))
"""


@pytest.fixture
def stores(tmp_path):
    """The store, a pristine copy, another store of the same size (other voxels), one smaller
    and one larger; the image of the store's level 0."""
    path = tmp_path / "v.bcs"
    shape = (40, 48, 56)
    brickcast.write_store(phantom(shape), path, brick=16)
    pristine = tmp_path / "pristine.bcs"
    pristine.write_bytes(path.read_bytes())
    same = tmp_path / "same.bcs"
    brickcast.write_store(phantom(shape, seed=5)[::-1].copy(), same, brick=16)
    assert same.stat().st_size == path.stat().st_size
    smaller = tmp_path / "smaller.bcs"
    brickcast.write_store(phantom((20, 24, 28), seed=2), smaller, brick=16)
    larger = tmp_path / "larger.bcs"
    brickcast.write_store(phantom((64, 64, 64), seed=3), larger, brick=16)
    assert smaller.stat().st_size < path.stat().st_size < larger.stat().st_size
    want = brickcast.open(pristine).render(**VIEW)
    return dict(path=path, same=same, smaller=smaller, larger=larger, want=want)


CASES = [
    ("truncate-half", None),
    ("truncate-header", None),
    ("truncate-empty", None),
    ("rewrite", "same"),
    ("rewrite", "smaller"),
    ("rewrite", "larger"),
]


def run_child(stores, tmp_path, case, other, open_kwargs=None):
    other_path = str(stores[other]) if other else "-"
    r = subprocess.run(
        [sys.executable, "-c", CHILD, str(stores["path"]), other_path, case,
         str(tmp_path / "next.npy"), json.dumps(VIEW), json.dumps(open_kwargs or {})],
        capture_output=True, text=True, timeout=300,
    )
    if r.returncode < 0:
        pytest.fail(f"the process died of {signal.Signals(-r.returncode).name}: {r.stderr}")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case,other", CASES, ids=[c + (f"-{o}" if o else "") for c, o in CASES])
def test_a_store_changed_in_place_while_open_gives_the_image_or_a_store_error(
        stores, tmp_path, case, other):
    results = run_child(stores, tmp_path, case, other)
    path = str(stores["path"])
    for res in results:
        if "error" in res:
            msg = res["message"]
            assert res["store_error"] and res["os_error"], res
            assert msg and "\n" not in msg, res
            assert path in msg, res
        else:
            # The frame read its bricks from the changed file and still is the original image
            # (bricks whose bytes did not change verify; the others fail their checksum).
            assert res["bricks_read"] > 0
            assert np.array_equal(np.load(res["image"]), stores["want"])
    # A truncation loses bricks the frame needs: it must be noticed.
    if case.startswith("truncate"):
        assert "error" in results[0], results


def test_open_maps_only_when_asked(stores):
    """`mmap=True` maps the store (it is in /proc/self/maps while open); the default does not,
    nor does `mmap=True` under a budget smaller than the file."""
    maps = Path("/proc/self/maps")
    if not maps.exists():
        pytest.skip("no /proc/self/maps")
    path = os.path.realpath(stores["path"])

    def mapped() -> bool:
        # address, perms, offset, device, inode, path
        rows = (line.split(maxsplit=5) for line in maps.read_text().splitlines())
        return any(len(f) == 6 and f[5] == path for f in rows)

    size = stores["path"].stat().st_size
    for kwargs, want in [({}, False), (dict(mmap=False), False), (dict(mmap=True), True),
                         (dict(mmap=True, memory=size // 2), False),
                         (dict(mmap=True, memory=2 * size), True)]:
        r = brickcast.open(stores["path"], **kwargs)
        img = r.render(**VIEW)
        assert mapped() is want, kwargs
        assert np.array_equal(img, stores["want"]), kwargs
        del r
