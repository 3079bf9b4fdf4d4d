"""Time from a camera change to the live view's first (coarse) and exact frame, in a real
napari window (needs napari with Qt and a display: under Xvfb, ``xvfb-run -a -s "-screen 0
1280x1024x24" python ...``). The store opens with the plugin, the view is 3-D with the
layer's ``rendering``, the live view (``BrickcastView``) docked; then ``CHANGES`` camera
turns of 10° each, every one waited for until its exact frame is shown (the preview at
once, the exact frame once the camera has rested ``REST_MS``, included). Prints the medians
and ranges; ``--screenshot PNG`` saves the window (napari's canvas and the live view side by
side) after the last change.

    python python/examples/napari_live_view.py STORE [CHANGES] [--rendering mip] [--screenshot PNG]

``--model WxH`` measures brickcast alone on the same requests: napari's viewer model (no Qt,
no canvas drawing) with a canvas of W×H pixels, the preview and the exact passes rendered
one after the other on this thread, as the live view's worker renders them.
"""

from __future__ import annotations

import statistics
import sys
import time


def model(path: str, changes: int, rendering: str, size: str) -> None:
    import npe2
    from napari.components import ViewerModel

    from brickcast import _napari

    npe2.PluginManager.instance().discover()  # napari.Viewer does this; the model does not
    w, h = (int(n) for n in size.split("x"))
    viewer = ViewerModel()
    viewer.canvas.size = (h, w)
    [layer] = viewer.open(path, plugin="brickcast")[:1]
    layer.rendering = rendering
    viewer.dims.ndisplay = 3
    cam = viewer.scene.camera
    first, exact = [], []
    for i in range(changes):
        cam.angles = (cam.angles[0], cam.angles[1] + 10, cam.angles[2])
        t = time.perf_counter()
        r, kw, finish = _napari.view_request(viewer, layer, _napari.PREVIEW_SCALE)
        kw["level"] = min(_napari.PREVIEW_LEVEL, r.level_count - 1)
        for n, (_, image) in enumerate(r.render_progressive(**kw)):
            finish(image)
            if n == 0:
                first.append(time.perf_counter() - t)
        t = time.perf_counter()
        r, kw, finish = _napari.view_request(viewer, layer)
        for _, image in r.render_progressive(**kw):
            finish(image)
        exact.append(time.perf_counter() - t)
    print(f"{path}: {w}x{h}, rendering {rendering}, {changes} camera changes, brickcast alone")
    print(f"preview's first pass: median {statistics.median(first) * 1e3:.0f} ms "
          f"(min {min(first) * 1e3:.0f}, max {max(first) * 1e3:.0f}); exact passes: median "
          f"{statistics.median(exact) * 1e3:.0f} ms (min {min(exact) * 1e3:.0f}, max {max(exact) * 1e3:.0f})")


def main() -> None:
    argv = sys.argv[1:]
    if "--model" in argv:
        rendering = argv[argv.index("--rendering") + 1] if "--rendering" in argv else "mip"
        args = [a for i, a in enumerate(argv) if not a.startswith("--")
                and (i == 0 or argv[i - 1] not in ("--model", "--rendering"))]
        model(args[0], int(args[1]) if len(args) > 1 else 5, rendering,
              argv[argv.index("--model") + 1])
        return
    import napari
    from qtpy.QtCore import QEventLoop
    from qtpy.QtWidgets import QApplication

    from brickcast import _napari

    shot = argv[argv.index("--screenshot") + 1] if "--screenshot" in argv else None
    rendering = argv[argv.index("--rendering") + 1] if "--rendering" in argv else "mip"
    args = [a for i, a in enumerate(argv) if not a.startswith("--")
            and (i == 0 or argv[i - 1] not in ("--screenshot", "--rendering"))]
    path, changes = args[0], int(args[1]) if len(args) > 1 else 5

    viewer = napari.Viewer(show=True)
    viewer.window.resize(1700, 760)
    [layer] = viewer.open(path, plugin="brickcast")[:1]
    layer.rendering = rendering
    viewer.dims.ndisplay = 3
    widget = _napari.BrickcastView(viewer)
    widget.setMinimumWidth(640)  # the view beside napari's at a comparable size
    viewer.window.add_dock_widget(widget, name="brickcast 3-D view", area="right")

    def wait_exact(gen: int, timeout: float = 600) -> None:
        t0 = time.perf_counter()
        while not (widget.shown and widget.shown[0] >= gen and widget.shown[2]
                   and widget.shown[0] == widget.generation):
            # Sleeps until an event comes (a frame, a timer): no busy loop taking a core
            # from the renderer.
            QApplication.processEvents(QEventLoop.AllEvents | QEventLoop.WaitForMoreEvents)
            if time.perf_counter() - t0 > timeout:
                raise TimeoutError(f"no exact frame after {timeout} s: {widget.status.text()}")

    wait_exact(widget.generation)
    cam = viewer.scene.camera
    first, exact, levels, first_r, exact_r = [], [], [], [], []
    for i in range(changes):
        before = widget.generation
        t = time.perf_counter()
        cam.angles = (cam.angles[0], cam.angles[1] + 10, cam.angles[2])
        wait_exact(before + 1)
        frames = [f for f in widget.history if f[0] > before]
        first.append(frames[0][3] - t)
        exact.append(frames[-1][3] - t)
        levels.append(frames[0][1])
        first_r.append(frames[0][4] - t)
        exact_r.append(frames[-1][4] - t)
    w, h = _napari.canvas_size(viewer)
    print(f"{path}: {w}x{h} canvas, rendering {rendering}, {changes} camera changes")
    print(f"first frame (preview, level {statistics.median(levels):.0f}): median "
          f"{statistics.median(first) * 1e3:.0f} ms (min {min(first) * 1e3:.0f}, max {max(first) * 1e3:.0f})")
    print(f"exact frame (level 0): median {statistics.median(exact) * 1e3:.0f} ms "
          f"(min {min(exact) * 1e3:.0f}, max {max(exact) * 1e3:.0f})")
    print(f"  rendered (on the worker, before napari's event loop showed it): first median "
          f"{statistics.median(first_r) * 1e3:.0f} ms (min {min(first_r) * 1e3:.0f}, max "
          f"{max(first_r) * 1e3:.0f}), exact median {statistics.median(exact_r) * 1e3:.0f} ms "
          f"(min {min(exact_r) * 1e3:.0f}, max {max(exact_r) * 1e3:.0f})")
    print("napari shows level", layer.data_level, "of", len(layer.data) if layer.multiscale else 1)
    if shot:
        import numpy as np

        from brickcast._show import to_png

        # napari's canvas (its 3-D view) and the live view's frame of the same camera.
        theirs = viewer.screenshot(canvas_only=True, flash=False)
        ours = widget.image
        h = max(theirs.shape[0], ours.shape[0])
        pad = lambda a: np.pad(a, ((0, h - a.shape[0]), (0, 0), (0, 0)))  # noqa: E731
        gap = np.full((h, 8, 4), 255, np.uint8)
        with open(shot, "wb") as f:
            f.write(to_png(np.concatenate([pad(theirs), gap, pad(ours)], axis=1)))
        print("saved", shot, "(napari's 3-D view | brickcast's live view)")
    viewer.close()


if __name__ == "__main__":
    main()
