"""napari integration (the ``brickcast[napari]`` extra; manifest ``napari.yaml``).

* **Reader** — a ``.bcs`` store opens as one multiscale image layer per channel whose
  levels are ``Renderer.level(L, channel)``: lazy arrays that read only the bricks a slice
  overlaps, so napari's 2D slicing of a volume larger than memory works. The channels of a
  store of several come in brickcast's default colours with additive blending.
* **Dock widget** — ``render_view`` renders the viewer's current 3D camera at the canvas's
  full resolution with brickcast and adds the image as an RGB layer.

Camera mapping (:func:`camera_to_render`; napari's world coordinates are (z, y, x) and, for a
layer this reader made, equal brickcast's world coordinates — voxel index times spacing —
reversed):

* ``view``   = napari's ``camera.view_direction`` reversed to (x, y, z);
* ``up``     = napari's ``camera.up_direction`` reversed;
* ``focus``  = napari's ``camera.center`` reversed (the point the camera looks at);
* ``zoom``   = ``napari_zoom · 2R / max(width, height)``: napari's zoom is canvas pixels per
  world unit, brickcast's zoom 1 fits the volume's bounding sphere (radius R, half the
  diagonal of the voxel-centre box) to the larger image side;
* ``perspective`` = napari's field of view in degrees (0 there: orthographic).

Nothing here imports napari or Qt, so the reader and the mapping are tested without them.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import brickcast


def napari_get_reader(path: Any) -> Optional[Callable[[Any], List[tuple]]]:
    """The reader for ``path`` if it names a brickcast store (``*.bcs``), else ``None``."""
    if isinstance(path, (list, tuple)):
        if len(path) != 1:
            return None
        path = path[0]
    return read_store if str(path).endswith(".bcs") else None


#: napari's colormap for each channel of a store of several, in brickcast's default order
#: (``docs/rendering.md`` § Channels: green, magenta, cyan, yellow, red, blue, white).
CHANNEL_COLORMAPS = ("green", "magenta", "cyan", "yellow", "red", "blue", "gray")


def read_store(path: Any, memory: Any = "512MiB") -> List[tuple]:
    """The store at ``path`` as napari layer data: one multiscale image layer per channel
    (one for a store of one channel), level 0 first, each level a lazy
    :class:`brickcast.LevelArray`, scaled by the voxel spacing (z, y, x). The channels of a
    store of several get brickcast's default colours as colormaps, their own value ranges as
    contrast limits and additive blending, as fluorescence viewers show them."""
    if isinstance(path, (list, tuple)):
        path = path[0]
    r = brickcast.open(path, memory=memory)
    info = r.info
    name = str(path).rsplit("/", 1)[-1]
    channels = int(info.get("channels", 1))
    ranges = info.get("channel_ranges") or [info["value_range"]] * channels
    layers = []
    for c in range(channels):
        levels = [r.level(l, c) for l in range(r.level_count)]
        lo, hi = ranges[c]
        meta: Dict[str, Any] = {
            "name": name if channels == 1 else f"{name} [channel {c}]",
            "multiscale": len(levels) > 1,
            "scale": tuple(float(s) for s in reversed(info["spacing"])),
            "contrast_limits": (float(lo), float(hi) if hi > lo else float(lo) + 1.0),
            "metadata": {
                "brickcast_renderer": r,
                "brickcast_path": str(path),
                "brickcast_channel": c,
            },
        }
        if channels > 1:
            meta["colormap"] = CHANNEL_COLORMAPS[c % len(CHANNEL_COLORMAPS)]
            meta["blending"] = "additive"
        layers.append((levels if len(levels) > 1 else levels[0], meta, "image"))
    return layers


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
) -> Dict[str, Any]:
    """``Renderer.render`` keyword arguments for napari's camera (its ``view_direction``,
    ``up_direction`` and ``center`` in world (z, y, x), ``zoom`` in canvas pixels per world
    unit, ``perspective`` in degrees) on a canvas of ``canvas_size = (width, height)``
    pixels, for a volume of ``dims`` voxels (x, y, z) with ``spacing`` (x, y, z)."""
    w, h = int(canvas_size[0]), int(canvas_size[1])
    side = max(w, h)
    out: Dict[str, Any] = {
        "view": tuple(float(v) for v in reversed(tuple(view_direction))),
        "up": tuple(float(v) for v in reversed(tuple(up_direction))),
        "focus": tuple(float(v) for v in reversed(tuple(center))),
        "zoom": float(zoom) * 2.0 * bounding_radius(dims, spacing) / side,
        "size": (w, h),
    }
    if perspective and perspective > 0:
        out["perspective"] = float(perspective)
    return out


def canvas_size(viewer: Any) -> Tuple[int, int]:
    """The viewer's canvas as ``(width, height)`` pixels, through napari's public API only:
    ``viewer.canvas.size`` (height, width) where napari has its canvas model, else the shape
    of a screenshot of the canvas (``viewer.screenshot(canvas_only=True)``, (height, width, 4)).
    """
    size = getattr(getattr(viewer, "canvas", None), "size", None)
    if size is None or len(size) != 2:
        size = viewer.screenshot(canvas_only=True, flash=False).shape[:2]
    h, w = (int(n) for n in size)
    if w <= 0 or h <= 0:
        raise ValueError(f"the canvas has no pixels ({w}x{h})")
    return w, h


def render_view(viewer: "napari.viewer.Viewer", tf: str = "bone", step: float = 1.0) -> None:  # type: ignore[name-defined]  # noqa: F821
    """Renders the viewer's current 3D view of the selected brickcast layer at the canvas's
    full resolution and adds it as an RGB layer (``brickcast render``)."""
    layer = viewer.layers.selection.active
    if layer is None or "brickcast_renderer" not in getattr(layer, "metadata", {}):
        raise ValueError("select an image layer opened from a brickcast store (.bcs)")
    r = layer.metadata["brickcast_renderer"]
    info = r.info
    cam = viewer.camera
    kwargs = camera_to_render(cam.view_direction, cam.up_direction, cam.center, cam.zoom,
                              canvas_size(viewer), info["dims"], info["spacing"],
                              getattr(cam, "perspective", 0.0))
    image = r.render(tf=tf, step=step, **kwargs)
    viewer.add_image(image, rgb=True, name=f"{layer.name} (brickcast)")
