"""Showing images inline in Jupyter (IPython optional)."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from . import _brickcast


class PngImage:
    """A PNG-encoded image (``data``: the PNG bytes) that Jupyter displays inline
    (``_repr_png_``); ``save(path)`` writes it."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def _repr_png_(self) -> bytes:
        return self.data

    def save(self, path: Any) -> None:
        """Writes the PNG bytes to ``path``."""
        with open(path, "wb") as f:
            f.write(self.data)

    def __repr__(self) -> str:
        return f"<brickcast.PngImage {len(self.data)} bytes>"


def to_png(image: np.ndarray) -> bytes:
    """PNG bytes of an image as ``Renderer.render`` returns it: ``(H, W, 4)`` ``uint8`` RGBA,
    or a float image (``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` premultiplied RGBA,
    values in [0, 1]), converted to 8 bits as the CLI does."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        f = np.clip(a.astype(np.float32), 0.0, 1.0)
        if f.ndim == 2:
            f = f[:, :, None]
        if f.ndim != 3 or f.shape[2] not in (1, 3, 4):
            raise ValueError(f"image of shape {a.shape}: expected (H, W), (H, W, 3) or (H, W, 4)")
        if f.shape[2] == 4:
            alpha = f[:, :, 3:4]
            with np.errstate(divide="ignore", invalid="ignore"):
                rgb = np.where(alpha > 0, np.clip(f[:, :, :3] / alpha, 0.0, 1.0), 0.0)
            f = np.concatenate([rgb, alpha], axis=2)
        else:
            f = np.concatenate([np.repeat(f, 3 // f.shape[2], axis=2), np.ones_like(f[:, :, :1])], axis=2)
        a = np.round(f * 255.0).astype(np.uint8)
    if a.ndim != 3 or a.shape[2] != 4:
        raise ValueError(f"image of shape {a.shape}: expected (H, W, 4) uint8 RGBA")
    return bytes(_brickcast.encode_png(np.ascontiguousarray(a)))


def show(image_or_renderer: Any, **render_options: Any) -> Optional[PngImage]:
    """Shows an image inline in Jupyter.

    ``image_or_renderer`` is an image (as ``Renderer.render`` returns it) or a
    :class:`brickcast.Renderer`, which is rendered with ``render_options`` (``render``'s
    keyword arguments) first. Under IPython the PNG is displayed and ``None`` returned;
    elsewhere (IPython is not required) the :class:`PngImage` is returned, which a notebook
    displays when it is the cell's value and ``save(path)`` writes.
    """
    if isinstance(image_or_renderer, _brickcast.Renderer):
        image = image_or_renderer.render(**render_options)
    else:
        if render_options:
            raise TypeError("render options apply only when a Renderer is given")
        image = image_or_renderer
    png = PngImage(to_png(image))
    try:
        from IPython import get_ipython  # type: ignore[import-not-found]
        from IPython.display import Image, display  # type: ignore[import-not-found]
    except ImportError:
        return png
    if get_ipython() is None:
        return png
    display(Image(data=png.data, format="png"))
    return None
