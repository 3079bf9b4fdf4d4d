"""Ctrl-C interrupts long calls; the GIL is released while they run.

No assertion here bounds a latency or a share of the CPU (the machines are shared): how fast
an interrupt lands is measured by `brickcast bench session` (cancel latency) and printed here
for the log only."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

import brickcast
from conftest import phantom

# A frame that takes seconds: many samples per ray on a volume of real size.
LONG = dict(size=(1024, 1024), step=0.02, view=(1, 0.7, 0.4), tf="bone")


@pytest.fixture(scope="module")
def big():
    return brickcast.from_array(phantom((96, 96, 96), np.uint16), brick=32)


def interrupt_after(delay: float) -> dict:
    """Sends SIGINT to this process after `delay` seconds; records when."""
    sent = {}

    def fire():
        sent["t"] = time.perf_counter()
        os.kill(os.getpid(), signal.SIGINT)

    threading.Timer(delay, fire).start()
    return sent


def test_ctrl_c_interrupts_a_render(big):
    sent = interrupt_after(0.3)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        big.render(**LONG)
    end = time.perf_counter()
    if "t" in sent:
        print(f"KeyboardInterrupt {end - sent['t']:.3f} s after SIGINT")
    # The renderer goes on: the next frame is exact.
    small = dict(size=(32, 32), view=(1, 0.7, 0.4), tf="bone")
    fresh = brickcast.from_array(phantom((96, 96, 96), np.uint16), brick=32)
    assert np.array_equal(big.render(**small), fresh.render(**small))


def test_ctrl_c_interrupts_progressive_and_writing(big, tmp_path):
    sent = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt):
        for _ in big.render_progressive(**LONG):
            pass
    # A conversion interrupted leaves nothing behind.
    out = tmp_path / "o.bcs"

    def progress(done, total):
        if done == 2:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)  # the write goes on meanwhile; the signal must stop it

    with pytest.raises(KeyboardInterrupt):
        brickcast.write_store(phantom((256, 64, 64)), out, progress=progress)
    assert list(tmp_path.iterdir()) == []


def test_other_python_threads_run_while_rendering(big):
    # Another thread notes when it runs. With the GIL held for the whole render, it could run
    # only before or after the native call, never in the middle of it; how often it runs
    # (its share of the CPU) is not asserted.
    stamps = []
    stop = threading.Event()

    def note():
        while not stop.is_set():
            stamps.append(time.perf_counter())
            if len(stamps) > 1_000_000:
                del stamps[:500_000]
            time.sleep(0)

    t = threading.Thread(target=note)
    t.start()
    try:
        start = time.perf_counter()
        big.render(size=(512, 512), step=0.05, view=(1, 0.7, 0.4), tf="bone")
        end = time.perf_counter()
    finally:
        stop.set()
        t.join()
    quarter = (end - start) / 4
    inside = [s for s in stamps if start + quarter < s < end - quarter]
    assert inside, f"no other thread ran in the middle half of a {end - start:.2f} s render"


def test_renders_from_several_threads(big):
    """Frames from several threads render one after another and are each exact."""
    views = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)]
    want = [big.render(size=(48, 48), view=v) for v in views]
    got = [None] * len(views)

    def run(i):
        got[i] = big.render(size=(48, 48), view=views[i])

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(views))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for g, w in zip(got, want):
        assert np.array_equal(g, w)
