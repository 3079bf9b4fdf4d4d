"""Ctrl-C interrupts long calls promptly; the GIL is released while they run."""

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


def test_ctrl_c_interrupts_a_render_within_0_2_s(big):
    sent = interrupt_after(0.3)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        big.render(**LONG)
    end = time.perf_counter()
    assert "t" in sent, f"the render finished in {end - start:.2f} s, before the signal"
    latency = end - sent["t"]
    assert latency < 0.2, f"KeyboardInterrupt {latency:.3f} s after SIGINT"
    # The renderer goes on: the next frame is exact.
    small = dict(size=(32, 32), view=(1, 0.7, 0.4), tf="bone")
    fresh = brickcast.from_array(phantom((96, 96, 96), np.uint16), brick=32)
    assert np.array_equal(big.render(**small), fresh.render(**small))


def test_ctrl_c_interrupts_progressive_and_writing(big, tmp_path):
    sent = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt):
        for _ in big.render_progressive(**LONG):
            pass
    assert time.perf_counter() - sent["t"] < 0.2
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
    counter = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            counter[0] += 1

    t = threading.Thread(target=count)
    t.start()
    try:
        time.sleep(0.05)
        before = counter[0]
        start = time.perf_counter()
        big.render(size=(512, 512), step=0.05, view=(1, 0.7, 0.4), tf="bone")
        took = time.perf_counter() - start
        during = counter[0] - before
    finally:
        stop.set()
        t.join()
    assert took > 0.2, f"render took {took:.3f} s: too short to tell"
    # With the GIL held, the counter would be stuck for the whole render.
    assert during > 10_000, f"only {during} increments in {took:.2f} s"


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
