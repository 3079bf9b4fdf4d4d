"""napari integration (the ``brickcast[napari]`` extra; manifest ``napari.yaml``).

* **Reader** — a ``.bcs`` store (any case of the extension) opens as one multiscale image
  layer per channel whose levels are ``Renderer.level(L, channel)``: lazy views that read
  only the bricks of the plane napari finally takes, so napari's 2-D slicing of a volume
  larger than memory reads one plane's bricks a step. The layer is placed at the store's
  origin (``translate``) with its voxel spacing (``scale``) and the store's automatic value
  range as contrast limits; the channels of a store of several come in brickcast's default
  colours with additive blending. Its data pickles and deep-copies (napari's "Duplicate
  layer"); nothing unpicklable is in its metadata. Several stores of one geometry opened
  with ``stack=True`` become one layer with a first axis over the stores (lazy too); the
  live view renders single stores only.
* **Live view** — :class:`BrickcastView`, a dock widget showing brickcast's full-resolution
  render of the selected brickcast layer from napari's camera, re-rendered on a worker
  thread whenever the camera, the canvas or the layer's display settings change:
  progressive (coarse passes first, the exact frame last), the newest request winning
  (older renders are cancelled), never blocking napari's event loop. "Add as layer" keeps
  the current frame as an RGB image layer.

Camera mapping (:func:`camera_to_render`; napari's world coordinates are (z, y, x); a layer
this reader made has world = voxel index × spacing + origin, brickcast's world is voxel index
× spacing, so brickcast's point is napari's reversed minus the origin):

* ``view``, ``up`` = napari's ``camera.view_direction``, ``camera.up_direction`` reversed;
* ``focus`` = napari's ``camera.center`` reversed, minus the origin;
* orthographic: ``zoom = napari_zoom · 2R / max(width, height)`` (napari's zoom is canvas
  pixels per world unit; brickcast's zoom 1 fits the bounding sphere of radius R to the
  larger image side);
* perspective (napari's ``camera.perspective``, the field of view in degrees across the
  canvas height): the same field of view, ``zoom = height / max(width, height)`` and the
  focus moved along the view so that brickcast's eye (at ``R / sin(FOV/2)`` before the
  focus) is napari's (at ``height / (napari_zoom · 2 tan(FOV/2))`` before the centre);
* handedness: brickcast's screen-right is ``view × up``. napari's default orientation since
  0.6, ``("towards", "down", "right")``, and every orientation of the same handedness
  (``camera.handedness == "right"``) shows the world mirrored against that, so
  :func:`mirrored` says when to flip the image left–right (exact: the flip is about the
  image centre, where the focus is).

Nothing at module level imports napari or Qt: the reader and the mapping work without them.
"""

from __future__ import annotations

import collections
import math
import os
import threading
import time
from typing import Any, Callable, Deque, Dict, List, Optional, Sequence, Tuple

import numpy as np

import brickcast


def _is_store(path: Any) -> bool:
    return str(path).lower().endswith(".bcs")


def napari_get_reader(path: Any) -> Optional[Callable[[Any], List[tuple]]]:
    """The reader for ``path`` if it names a brickcast store (``*.bcs``, any case), else
    ``None``. A list of several stores (napari's ``stack=True``) gets :func:`read_stack`."""
    if isinstance(path, (list, tuple)):
        if not path or not all(_is_store(p) for p in path):
            return None
        if len(path) > 1:
            return read_stack
        path = path[0]
    return read_store if _is_store(path) else None


def read_stack(paths: Any, memory: Any = "512MiB") -> List[tuple]:
    """Several stores of one geometry (napari's ``stack=True``) as one multiscale layer with
    a first axis over the stores, each level a lazy :class:`brickcast.LevelStack` (a z-step
    reads one plane's bricks of the one store shown). The stores must agree on their levels'
    shapes, voxel type, spacing, origin and channels (one); otherwise ``ValueError`` says
    which differs. Contrast limits span the stores' automatic ranges."""
    paths = [os.fspath(p) for p in paths]
    renderers = [brickcast.open(p, memory=memory) for p in paths]
    infos = [r.info for r in renderers]
    for key in ("dtype", "spacing", "origin", "channels"):
        if len({str(i.get(key)) for i in infos}) > 1:
            raise ValueError(
                f"brickcast: cannot stack stores of different {key}: "
                + ", ".join(f"{os.path.basename(p)} {i.get(key)}" for p, i in zip(paths, infos))
            )
    if len({tuple(tuple(lv["shape"]) for lv in i["levels"]) for i in infos}) > 1:
        raise ValueError(
            "brickcast: cannot stack stores of different shapes or levels: "
            + ", ".join(f"{os.path.basename(p)} {i['shape']} ({i['level_count']} levels)"
                        for p, i in zip(paths, infos))
        )
    if int(infos[0].get("channels", 1)) > 1:
        raise ValueError("brickcast: cannot stack stores of several channels; open them one by one")
    levels = [
        brickcast.LevelStack([r.level(lvl) for r in renderers])
        for lvl in range(renderers[0].level_count)
    ]
    ranges = [r.default_tf_range() for r in renderers]
    lo, hi = min(a for a, _ in ranges), max(b for _, b in ranges)
    meta: Dict[str, Any] = {
        "name": f"{os.path.basename(paths[0])} … ({len(paths)} stores)",
        "multiscale": len(levels) > 1,
        "scale": (1.0,) + tuple(float(v) for v in reversed(infos[0]["spacing"])),
        "translate": (0.0,) + tuple(float(o) for o in reversed(infos[0]["origin"])),
        "contrast_limits": (float(lo), float(hi) if hi > lo else float(lo) + 1.0),
        "metadata": {"brickcast_paths": [os.path.abspath(p) for p in paths]},
    }
    return [(levels if len(levels) > 1 else levels[0], meta, "image")]


#: napari's colormap for each channel of a store of several, in brickcast's default order
#: (``docs/rendering.md`` § Channels: green, magenta, cyan, yellow, red, blue, white).
CHANNEL_COLORMAPS = ("green", "magenta", "cyan", "yellow", "red", "blue", "gray")


def read_store(path: Any, memory: Any = "512MiB") -> List[tuple]:
    """The store at ``path`` as napari layer data: one multiscale image layer per channel
    (one for a store of one channel), level 0 first, each level a lazy
    :class:`brickcast.LevelArray`, with the voxel spacing as ``scale`` and the origin as
    ``translate`` (z, y, x). Contrast limits: the store's automatic range
    (``Renderer.default_tf_range()``) for one channel, each channel's value range for
    several, which get brickcast's default colours and additive blending."""
    if isinstance(path, (list, tuple)):
        if len(path) != 1:
            return read_stack(path, memory)
        path = path[0]
    path = os.fspath(path)
    r = brickcast.open(path, memory=memory)
    info = r.info
    name = os.path.basename(path)
    channels = int(info.get("channels", 1))
    if channels == 1:
        ranges = [r.default_tf_range()]
    else:
        ranges = info.get("channel_ranges") or [info["value_range"]] * channels
    layers = []
    for c in range(channels):
        levels = [r.level(lvl, c) for lvl in range(r.level_count)]
        lo, hi = (float(v) for v in ranges[c])
        meta: Dict[str, Any] = {
            "name": name if channels == 1 else f"{name} [channel {c}]",
            "multiscale": len(levels) > 1,
            "scale": tuple(float(s) for s in reversed(info["spacing"])),
            "translate": tuple(float(o) for o in reversed(info["origin"])),
            "contrast_limits": (lo, hi if hi > lo else lo + 1.0),
            # Plain values only: napari copies metadata (Duplicate layer, saving).
            "metadata": {"brickcast_path": os.path.abspath(path), "brickcast_channel": c},
        }
        if channels > 1:
            meta["colormap"] = CHANNEL_COLORMAPS[c % len(CHANNEL_COLORMAPS)]
            meta["blending"] = "additive"
        layers.append((levels if len(levels) > 1 else levels[0], meta, "image"))
    return layers


def _level0(layer: Any) -> Optional[brickcast.LevelArray]:
    data = getattr(layer, "data", None)
    if data is not None and getattr(layer, "multiscale", False):
        data = data[0]
    return data if isinstance(data, brickcast.LevelArray) else None


def layer_renderer(layer: Any) -> Optional[Any]:
    """The :class:`brickcast.Renderer` behind a layer the reader made (found through the
    layer's data, level 0's view), or ``None`` for any other layer."""
    level0 = _level0(layer)
    return level0.renderer if level0 is not None else None


def bounding_radius(dims: Sequence[int], spacing: Sequence[float]) -> float:
    """R: half the diagonal of the voxel-centre box, as brickcast's camera fits it."""
    r = 0.5 * math.sqrt(sum(((n - 1) * s) ** 2 for n, s in zip(dims, spacing)))
    return r if r > 0 else 0.5 * min(spacing)


def camera_to_render(
    view_direction: Sequence[float],
    up_direction: Sequence[float],
    center: Sequence[float],
    zoom: float,
    canvas_size: Tuple[int, int],
    dims: Sequence[int],
    spacing: Sequence[float],
    perspective: float = 0.0,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
) -> Dict[str, Any]:
    """``Renderer.render`` keyword arguments for napari's camera (its ``view_direction``,
    ``up_direction`` and ``center`` in world (z, y, x), ``zoom`` in canvas pixels per world
    unit, ``perspective`` in degrees) on a canvas of ``canvas_size = (width, height)``
    pixels, for a volume of ``dims`` voxels (x, y, z) with ``spacing`` and ``origin``
    (x, y, z). The image is napari's view as brickcast's handedness draws it: flip it
    left–right where :func:`mirrored` says so."""
    w, h = int(canvas_size[0]), int(canvas_size[1])
    if w <= 0 or h <= 0:
        raise ValueError(f"the canvas has no pixels ({w}x{h})")
    if not zoom > 0:
        raise ValueError(f"napari's zoom must be positive, got {zoom}")
    side = max(w, h)
    view = np.array([float(v) for v in reversed(tuple(view_direction))])
    view /= np.linalg.norm(view)
    focus = np.array([float(v) for v in reversed(tuple(center))]) - np.asarray(origin, float)
    radius = bounding_radius(dims, spacing)
    out: Dict[str, Any] = {
        "view": tuple(float(v) for v in view),
        "up": tuple(float(v) for v in reversed(tuple(up_direction))),
        "size": (w, h),
    }
    if perspective and perspective > 0:
        half = math.radians(float(perspective)) / 2
        napari_eye = h / (float(zoom) * 2 * math.tan(half))  # vispy's distance to the centre
        brickcast_eye = radius / math.sin(half)
        focus = focus + (brickcast_eye - napari_eye) * view
        out["zoom"] = h / side
        out["perspective"] = float(perspective)
    else:
        out["zoom"] = float(zoom) * 2.0 * radius / side
    out["focus"] = tuple(float(v) for v in focus)
    return out


def mirrored(camera: Any) -> bool:
    """Whether brickcast's image of napari's camera must be flipped left–right: napari's
    right-handed orientations (the default ``("towards", "down", "right")`` and those an even
    number of axis flips away) show the (x, y, z) world mirrored against brickcast's."""
    handedness = getattr(camera, "handedness", None)
    if handedness is None:  # napari < 0.6: ("away", "down", "right") only, as brickcast
        return False
    return str(getattr(handedness, "value", handedness)).lower() == "right"


#: napari's ``rendering`` modes and brickcast's ``compositing`` for each.
RENDERING = {
    "translucent": "ea",
    "mip": "mip",
    "minip": "minip",
    "attenuated_mip": "attenuated_mip",
    "additive": "additive",
    "average": "average",
    "iso": "iso",
}


#: brickcast's projections: one grey value a pixel, which napari colours with the colormap.
PROJECTIONS = ("mip", "minip", "average", "attenuated_mip")


def layer_render_options(layer: Any) -> Tuple[Dict[str, Any], Optional[Callable[[np.ndarray], np.ndarray]]]:
    """``(keywords, colour)``: ``Renderer.render`` keywords for an image layer's display
    settings — ``compositing`` from ``rendering``, ``tf_range`` from the contrast limits,
    ``iso_threshold``, ``attenuation`` — and, for the projections (grey in brickcast, coloured
    by the colormap in napari), the layer's colormap to apply to the float image
    (``dtype="float32"``); the other modes take the colormap as their ``tf`` (``colour`` is
    then ``None``). ``opacity`` applies to the image (:func:`apply_opacity`)."""
    rendering = str(getattr(layer.rendering, "value", layer.rendering))
    if rendering not in RENDERING:
        raise ValueError(f"napari rendering {rendering!r} has no brickcast compositing")
    compositing = RENDERING[rendering]
    lo, hi = (float(v) for v in layer.contrast_limits)
    cmap = layer.colormap
    out: Dict[str, Any] = {"tf_range": (lo, hi if hi > lo else lo + 1.0), "compositing": compositing}
    if compositing == "iso":
        out["iso_threshold"] = float(layer.iso_threshold)
    if compositing == "attenuated_mip":
        out["attenuation"] = float(layer.attenuation)
    if compositing in PROJECTIONS:
        out["dtype"] = "float32"
        lut = _lut(cmap)
        return out, lambda grey: _colour(lut, grey)
    ramp = np.linspace(0.0, 1.0, 256)
    rgba = np.asarray(cmap.map(ramp), dtype=np.float64).reshape(-1, 4).copy()
    if compositing == "ea":
        # napari's colormaps are opaque; emission–absorption needs an opacity ramp, as
        # brickcast's presets have (transparent at the lower limit, opaque at the upper).
        rgba[:, 3] *= ramp
    out["tf"] = np.column_stack([ramp, rgba])  # (N, 5): s, r, g, b, a over tf_range
    return out, None


#: Entries of the table a projection's grey values are coloured through (1/4095 apart: finer
#: than an 8-bit output level).
LUT_SIZE = 4096


def _lut(cmap: Any) -> np.ndarray:
    """napari's colormap sampled at ``LUT_SIZE`` values over [0, 1], as 8-bit RGBA."""
    rgba = np.asarray(cmap.map(np.linspace(0.0, 1.0, LUT_SIZE)), dtype=np.float64)
    return (np.clip(rgba.reshape(-1, 4), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _colour(lut: np.ndarray, grey: np.ndarray) -> np.ndarray:
    """A projection's grey image (values in [0, 1]) through the colormap's table, as 8-bit
    RGBA (the nearest entry: a table lookup instead of napari's interpolation per pixel)."""
    s = np.clip(np.nan_to_num(np.asarray(grey, np.float32)), 0.0, 1.0)
    return lut[(s * (LUT_SIZE - 1) + 0.5).astype(np.intp)]


def apply_opacity(image: np.ndarray, opacity: float) -> np.ndarray:
    """The layer's opacity on an RGBA image: colours and alpha scaled (premultiplied over
    napari's black canvas)."""
    if opacity >= 1.0:
        return image
    return (image.astype(np.float32) * float(opacity) + 0.5).astype(np.uint8)


def canvas_size(viewer: Any) -> Tuple[int, int]:
    """The viewer's canvas as ``(width, height)`` pixels (napari's ``viewer.canvas.size`` is
    (height, width))."""
    size = getattr(getattr(viewer, "canvas", None), "size", None)
    if size is None or len(size) != 2:
        raise ValueError("this napari has no canvas model (viewer.canvas.size); napari >= 0.9")
    h, w = (int(n) for n in size)
    if w <= 0 or h <= 0:
        raise ValueError(f"the canvas has no pixels ({w}x{h})")
    return w, h


def scene_camera(viewer: Any) -> Any:
    """napari's camera through the API that does not warn: ``viewer.scene.camera`` (napari
    >= 0.9), ``viewer.camera`` before."""
    scene = getattr(viewer, "scene", None)
    return scene.camera if scene is not None else viewer.camera


def brickcast_layer(viewer: Any, prefer: Any = None) -> Optional[Any]:
    """The layer to render: the active layer if it is a brickcast layer, else ``prefer`` if
    it still is in the viewer, else the topmost brickcast layer; ``None`` when there is
    none."""
    active = viewer.layers.selection.active
    if active is not None and layer_renderer(active) is not None:
        return active
    if prefer is not None and prefer in viewer.layers and layer_renderer(prefer) is not None:
        return prefer
    for layer in reversed(list(viewer.layers)):
        if layer_renderer(layer) is not None:
            return layer
    return None


def view_request(
    viewer: Any, layer: Any, resolution: float = 1.0
) -> Tuple[Any, Dict[str, Any], Callable[[np.ndarray], np.ndarray]]:
    """``(renderer, render keywords, finish)`` for ``layer`` seen by the viewer's 3-D
    camera, at ``resolution`` × the canvas's pixels; ``finish(image)`` turns a rendered
    image into what napari would show (colormap of a projection, the handedness flip,
    opacity): (H, W, 4) uint8. ``ValueError`` in 2-D mode."""
    if viewer.dims.ndisplay != 3:
        raise ValueError("napari shows 2-D slices: switch to the 3-D view (ndisplay=3)")
    r = layer_renderer(layer)
    if r is None:
        raise ValueError(f"layer {layer.name!r} was not opened from a brickcast store")
    info = r.info
    cam = scene_camera(viewer)
    w, h = canvas_size(viewer)
    k = float(resolution)
    size = (max(1, round(w * k)), max(1, round(h * k)))
    kw = camera_to_render(
        cam.view_direction, cam.up_direction, cam.center, cam.zoom * size[1] / h, size,
        info["dims"], info["spacing"], float(cam.perspective), info["origin"],
    )
    options, colour = layer_render_options(layer)
    if int(info.get("channels", 1)) > 1:
        # One channel of a store of several: that channel alone, in the colormap's colour.
        options.pop("tf", None)
        options.pop("dtype", None)
        colour = None
        name = str(getattr(layer.colormap, "name", "gray"))
        options["channels"] = [{
            "channel": _level0(layer).channel,
            "color": name if name in CHANNEL_COLORMAPS[:-1] else "white",
            "range": options.pop("tf_range"),
        }]
    kw.update(options)
    flip, opacity = mirrored(cam), float(layer.opacity) if layer.visible else 0.0

    def finish(image: np.ndarray) -> np.ndarray:
        if colour is not None:
            image = colour(image)
        return apply_opacity(image[:, ::-1] if flip else image, opacity)

    return r, kw, finish


def render_view(viewer: Any, layer: Any = None, resolution: float = 1.0) -> np.ndarray:
    """brickcast's image (H, W, 4) of a brickcast layer (the selected one, or the topmost)
    from the viewer's 3-D camera, as the live view shows it."""
    layer = layer if layer is not None else brickcast_layer(viewer)
    if layer is None:
        raise ValueError("no layer opened from a brickcast store (.bcs) in the viewer")
    r, kw, finish = view_request(viewer, layer, resolution)
    return finish(r.render(**kw))


class _Renders:
    """The live view's worker thread: renders the newest request progressively and hands
    each pass to ``deliver(generation, level, image, exact)`` (from the worker thread). A new
    request cancels the render in flight; requests older than the newest are dropped."""

    def __init__(self, deliver: Callable[[int, int, np.ndarray, bool], None]) -> None:
        self._deliver = deliver
        self._cond = threading.Condition()
        self._pending: Optional[
            Tuple[int, Any, Dict[str, Any], Callable[[np.ndarray], np.ndarray], bool]
        ] = None
        self._current: Any = None
        self._generation = 0
        self._closed = False
        self.errors: List[BaseException] = []
        #: When each (generation, level) pass was finished on the worker (perf_counter).
        self.done_at: Dict[Tuple[int, int], float] = {}
        self._thread = threading.Thread(target=self._run, name="brickcast-live-view", daemon=True)
        self._thread.start()

    def submit(
        self,
        renderer: Any,
        kwargs: Dict[str, Any],
        finish: Callable[[np.ndarray], np.ndarray],
        exact: bool = True,
    ) -> int:
        """Renders ``kwargs`` progressively, cancelling what runs; returns the request's
        generation. ``exact=False``: a preview, whose last pass is not the exact frame."""
        with self._cond:
            self._generation += 1
            self._pending = (self._generation, renderer, kwargs, finish, exact)
            if self._current is not None:
                self._current.cancel()
            self._cond.notify()
            return self._generation

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._pending = None
            if self._current is not None:
                self._current.cancel()
            self._cond.notify()
        self._thread.join(timeout=30)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                gen, r, kw, finish, exact = self._pending  # type: ignore[misc]
                self._pending = None
                try:
                    passes = r.render_progressive(**kw)
                except Exception as e:  # noqa: BLE001 - shown in the widget
                    self.errors.append(e)
                    self._deliver(gen, -1, np.zeros((1, 1, 4), np.uint8), False)
                    continue
                self._current = passes
            try:
                last = kw.get("level", 0)
                for level, image in passes:
                    if gen != self._generation:
                        break
                    image = finish(image)
                    self.done_at[(gen, int(level))] = time.perf_counter()
                    self._deliver(gen, int(level), image, exact and int(level) == last)
            except KeyboardInterrupt:
                pass  # cancelled by a newer request (a cancelled render raises this)
            except Exception as e:  # noqa: BLE001 - shown in the widget
                self.errors.append(e)
                self._deliver(gen, -1, np.zeros((1, 1, 4), np.uint8), False)
            finally:
                with self._cond:
                    self._current = None


#: The live view's preview while the camera moves: this fraction of the pixels each way, at
#: this level (or the coarsest); then, ``REST_MS`` after the last change, the exact frame.
PREVIEW_SCALE = 0.25
PREVIEW_LEVEL = 2
REST_MS = 150


def _make_view_class() -> type:
    from qtpy.QtCore import QObject, Qt, QTimer, Signal
    from qtpy.QtGui import QImage, QPainter
    from qtpy.QtWidgets import QHBoxLayout, QLabel, QPushButton, QVBoxLayout, QWidget

    class _Bridge(QObject):
        frame = Signal(int, int, object, bool)

    class _Canvas(QWidget):
        def __init__(self) -> None:
            super().__init__()
            self.image: Optional[QImage] = None
            self.setMinimumSize(160, 120)

        def paintEvent(self, event: Any) -> None:  # noqa: N802 - Qt's name
            p = QPainter(self)
            p.fillRect(self.rect(), Qt.black)
            if self.image is not None:
                img = self.image.scaled(self.size(), Qt.KeepAspectRatio, Qt.SmoothTransformation)
                p.drawImage((self.width() - img.width()) // 2, (self.height() - img.height()) // 2, img)
            p.end()

    class BrickcastView(QWidget):
        """brickcast's live 3-D view of the selected brickcast layer (see the module)."""

        #: napari layer events that change the render.
        LAYER_EVENTS = ("contrast_limits", "colormap", "opacity", "rendering", "iso_threshold",
                        "attenuation", "visible")

        def __init__(self, napari_viewer: Any, resolution: float = 1.0) -> None:
            super().__init__()
            self.viewer = napari_viewer
            self.resolution = float(resolution)
            #: The newest frame shown: ``(generation, level, exact)``; ``image`` its pixels.
            self.shown: Optional[Tuple[int, int, bool]] = None
            self.image: Optional[np.ndarray] = None
            self.generation = 0
            self.frames = 0
            #: ``(generation, level, exact, shown, rendered)`` of the last frames shown: when
            #: the frame was shown and when the worker had finished it (``perf_counter``);
            #: ``requested`` the time of each generation's request (the figures of
            #: docs/performance.md § napari).
            self.history: Deque[Tuple[int, int, bool, float, float]] = collections.deque(maxlen=256)
            self.requested: Dict[int, float] = {}
            self.layer: Any = None
            #: The camera rests once no change came for ``REST_MS``: then the exact frame.
            self._rest = QTimer(self)
            self._rest.setSingleShot(True)
            self._rest.setInterval(REST_MS)
            self._rest.timeout.connect(self._exact)
            self._bridge = _Bridge()
            self._bridge.frame.connect(self._on_frame)
            self._renders = _Renders(lambda *a: self._bridge.frame.emit(*a))
            self._canvas = _Canvas()
            self.status = QLabel("")
            self.status.setWordWrap(True)
            add = QPushButton("Add as layer")
            add.clicked.connect(self.add_as_layer)
            buttons = QHBoxLayout()
            buttons.addWidget(add)
            buttons.addWidget(self.status, 1)
            box = QVBoxLayout(self)
            box.addWidget(self._canvas, 1)
            box.addLayout(buttons)
            v = self.viewer
            self._closed = False
            #: The viewer's emitters this view listens to (disconnected when it closes).
            self._sources = [scene_camera(v).events, v.dims.events.ndisplay,
                             v.canvas.events.size, v.layers.selection.events.active,
                             v.layers.events.removed]
            for emitter in self._sources:
                emitter.connect(self.refresh)
            self.destroyed.connect(self._detach)
            self.refresh()

        def _detach(self, *_: Any) -> None:
            """Stops listening to napari and ends the worker (closed or deleted)."""
            if self._closed:
                return
            self._closed = True
            for emitter in self._sources:
                emitter.disconnect(self.refresh)
            self._follow(None)
            self._renders.close()

        def _follow(self, layer: Any) -> None:
            if layer == self.layer:  # napari may hand out proxies: compare, not identity
                return
            for name in self.LAYER_EVENTS:
                if self.layer is not None and hasattr(self.layer.events, name):
                    getattr(self.layer.events, name).disconnect(self.refresh)
                if layer is not None and hasattr(layer.events, name):
                    getattr(layer.events, name).connect(self.refresh)
            self.layer = layer

        def refresh(self, event: Any = None) -> None:
            """Asks for a new render of the current view (the newest request wins)."""
            if self._closed:
                return
            layer = brickcast_layer(self.viewer, self.layer)
            self._follow(layer)
            if layer is None:
                self.status.setText("open a brickcast store (.bcs) to see it here")
                return
            if self.viewer.dims.ndisplay != 3:
                self.status.setText("napari shows 2-D slices: switch to the 3-D view")
                return
            try:
                r, kw, finish = view_request(self.viewer, layer, self.resolution * PREVIEW_SCALE)
            except ValueError as e:
                self.status.setText(str(e))
                return
            # At once: a preview (a quarter of the pixels each way, a level 4× coarser);
            # the exact frame once the camera and the settings have rested (the timer).
            kw["level"] = min(PREVIEW_LEVEL, r.level_count - 1)
            self._submit(r, kw, finish, exact=False)
            self._rest.start()
            self.status.setText(f"{layer.name}: rendering…")

        def _exact(self) -> None:
            layer = self.layer
            if self._closed or layer is None or self.viewer.dims.ndisplay != 3:
                return
            try:
                r, kw, finish = view_request(self.viewer, layer, self.resolution)
            except ValueError as e:
                self.status.setText(str(e))
                return
            self._submit(r, kw, finish, exact=True)

        def _submit(self, r: Any, kw: Dict[str, Any], finish: Any, exact: bool) -> None:
            self.generation = self._renders.submit(r, kw, finish, exact)
            self.requested[self.generation] = time.perf_counter()
            if len(self.requested) > 256:
                del self.requested[min(self.requested)]

        def _on_frame(self, gen: int, level: int, image: np.ndarray, exact: bool) -> None:
            done = self._renders.done_at.pop((gen, level), float("nan"))
            if gen != self.generation or self._closed:
                return  # an older request's pass: the newest wins
            if level < 0:
                err = self._renders.errors[-1] if self._renders.errors else "render failed"
                self.status.setText(f"brickcast: {err}")
                return
            self.image = image
            self.shown = (gen, level, exact)
            self.history.append((gen, level, exact, time.perf_counter(), done))
            self.frames += 1
            h, w = image.shape[:2]
            data = np.ascontiguousarray(image)
            self._canvas.image = QImage(data.data, w, h, 4 * w, QImage.Format_RGBA8888).copy()
            self._canvas.update()
            name = self.layer.name if self.layer is not None else ""
            self.status.setText(f"{name}: level {level}" + (" (exact)" if exact else " …"))

        def add_as_layer(self) -> Any:
            """Adds the current frame as an RGB image layer (a 2-D still, for export)."""
            if self.image is None:
                return None
            name = f"{self.layer.name} (brickcast)" if self.layer is not None else "brickcast"
            return self.viewer.add_image(self.image.copy(), rgb=True, name=name)

        def closeEvent(self, event: Any) -> None:  # noqa: N802 - Qt's name
            self._detach()
            super().closeEvent(event)

    return BrickcastView


_VIEW_CLASS: Optional[type] = None


class BrickcastView:
    """The live view dock widget: ``BrickcastView(viewer)`` is a Qt widget (napari with a
    Qt binding needed); the class is made on first use, so importing this module needs no
    Qt."""

    def __new__(cls, napari_viewer: Any, resolution: float = 1.0) -> Any:  # noqa: D102
        global _VIEW_CLASS
        if _VIEW_CLASS is None:
            _VIEW_CLASS = _make_view_class()
        return _VIEW_CLASS(napari_viewer, resolution)

    def __init__(self, napari_viewer: Any, resolution: float = 1.0) -> None:
        # Never runs (``__new__`` returns the Qt widget); napari reads this signature to
        # pass the viewer as ``napari_viewer``.
        pass  # pragma: no cover
