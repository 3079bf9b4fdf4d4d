"""brickcast: out-of-core volume rendering with numpy in and out.

brickcast renders volumes (CT, MRI, microscopy, simulation fields) that live on disk as brick
stores, streaming only the bricks a view needs, with images identical bit for bit to the
``brickcast`` command line's. Everything renders through one long-lived :class:`Renderer`:

>>> import brickcast, numpy as np
>>> vol = np.random.default_rng(0).integers(0, 255, (64, 64, 64), dtype=np.uint8)  # (z, y, x)
>>> r = brickcast.from_array(vol)
>>> img = r.render(view=(1, 1, 1), size=(256, 256), tf="bone")
>>> img.shape, img.dtype
((256, 256, 4), dtype('uint8'))

Functions: :func:`open` (a store or a volume file), :func:`from_array` (a numpy volume),
:func:`convert` (a volume file into a store), :func:`write_store` (a numpy volume into a
store), :func:`show` (display an image inline in Jupyter). ``Renderer.level(L)[z0:z1, ...]``
is a lazy view of voxels; ``numpy.asarray`` of it reads them back from only the bricks it
overlaps.

Errors: ``FileNotFoundError`` (a path that does not exist), ``ValueError`` (bad arguments),
:class:`StoreError` (an ``OSError``: a corrupt or unreadable store or volume). The GIL is
released while rendering and converting, and Ctrl-C raises ``KeyboardInterrupt`` promptly.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Optional, Sequence, Tuple, Union

import numpy as np

from . import _brickcast
from ._brickcast import (
    DEFAULT_BRICK,
    DEFAULT_HALO,
    MIN_SHADING_HALO,
    TRANSFER_FUNCTIONS,
    Progressive,
    Renderer,
    StoreError,
    __version__,
    open,
)
from ._array import LevelArray, LevelStack
from ._show import PngImage, show, to_png

__all__ = [
    "DEFAULT_BRICK",
    "DEFAULT_HALO",
    "MIN_SHADING_HALO",
    "TRANSFER_FUNCTIONS",
    "LevelArray",
    "LevelStack",
    "PngImage",
    "Progressive",
    "Renderer",
    "StoreError",
    "convert",
    "from_array",
    "open",
    "show",
    "to_png",
    "write_store",
]

#: numpy dtypes a volume may have (the store's voxel types).
VOXEL_DTYPES = ("uint8", "uint16", "int16", "float32")


def _volume(array: Any) -> Tuple[np.ndarray, Tuple[int, int, int], str]:
    """The volume as C-contiguous little-endian bytes (a view where it already is one), its
    (z, y, x) shape and its dtype name; ``ValueError`` for anything brickcast cannot store."""
    a = np.asarray(array)
    if a.ndim != 3:
        raise ValueError(f"expected a 3-D volume indexed (z, y, x), got shape {a.shape}")
    if a.dtype.name not in VOXEL_DTYPES or a.dtype.kind not in "uif":
        raise ValueError(
            f"dtype {a.dtype}: brickcast volumes are uint8, uint16, int16 or float32 "
            "(convert with array.astype(...))"
        )
    if a.dtype.byteorder == ">" or (a.dtype.byteorder == "=" and np.little_endian is False):
        a = a.astype(a.dtype.newbyteorder("<"))
    a = np.ascontiguousarray(a)
    shape = (int(a.shape[0]), int(a.shape[1]), int(a.shape[2]))
    return a.reshape(-1).view(np.uint8), shape, a.dtype.name


def _triple(name: str, v: Sequence[float]) -> Tuple[float, float, float]:
    t = tuple(float(x) for x in v)
    if len(t) != 3:
        raise ValueError(f"{name}: expected three numbers (x, y, z), got {v!r}")
    return t  # type: ignore[return-value]


def from_array(
    array: Any,
    spacing: Sequence[float] = (1.0, 1.0, 1.0),
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    brick: int = DEFAULT_BRICK,
    halo: int = DEFAULT_HALO,
    levels: Union[str, int] = "auto",
    memory: Union[int, str, None] = None,
    threads: Optional[int] = None,
    readers: Optional[int] = None,
) -> Renderer:
    """A :class:`Renderer` over an in-memory numpy volume.

    ``array`` is indexed ``(z, y, x)`` (C order, x fastest, as a raw file is laid out) and is
    ``uint8``, ``uint16``, ``int16`` or ``float32``; a C-contiguous little-endian array is read
    in place, anything else is copied once into that layout. ``spacing`` and ``origin`` are
    (x, y, z), as for stores. The volume is bricked into memory as :func:`write_store` bricks
    it into a file, with the same defaults (``brickcast convert``'s): ``brick``\\ ³ bricks, a
    halo of ``halo`` voxels (:data:`MIN_SHADING_HALO`, 2, for ``shading=True``), ``levels``
    coarser levels (``"auto"``: until one fits a brick). ``memory``, ``threads`` and
    ``readers`` are :func:`open`'s.
    """
    data, shape, dtype = _volume(array)
    return _brickcast.from_array_native(
        data,
        shape,
        dtype,
        _triple("spacing", spacing),
        _triple("origin", origin),
        brick,
        halo,
        levels,
        memory,
        threads,
        readers,
    )


def write_store(
    array: Any,
    path: Union[str, "os.PathLike[str]"],
    spacing: Sequence[float] = (1.0, 1.0, 1.0),
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    brick: int = DEFAULT_BRICK,
    halo: int = DEFAULT_HALO,
    levels: Union[str, int] = "auto",
    progress: Optional[Callable[[int, int], Any]] = None,
) -> dict:
    """Writes a numpy volume (indexed ``(z, y, x)``; ``uint8``, ``uint16``, ``int16`` or
    ``float32``) as the store file ``path``, as ``brickcast convert`` would from a raw file of
    the same voxels, with its defaults: ``brick``\\ ³ bricks, a halo of ``halo`` voxels
    (:data:`MIN_SHADING_HALO`, 2, for ``shading=True``), ``levels`` coarser levels.
    ``progress(done, total)`` is called per z-slice. The file appears only when complete.
    Returns ``{"path", "bricks", "bytes", "levels"}``.
    """
    data, shape, dtype = _volume(array)
    return _brickcast.write_store_native(
        data,
        shape,
        dtype,
        os.fspath(path),
        _triple("spacing", spacing),
        _triple("origin", origin),
        brick,
        halo,
        levels,
        progress,
    )


def convert(
    src: Union[str, "os.PathLike[str]"],
    dst: Union[str, "os.PathLike[str]"],
    brick: int = DEFAULT_BRICK,
    halo: int = DEFAULT_HALO,
    levels: Union[str, int] = "auto",
    progress: Optional[Callable[[int, int], Any]] = None,
    **raw_options: Any,
) -> dict:
    """Converts the volume file ``src`` (raw, NRRD, NIfTI, MetaImage, and the other inputs
    ``brickcast convert`` reads) into the store ``dst``, streaming it slab by slab in bounded
    memory, with ``brickcast convert``'s defaults: ``brick``\\ ³ bricks, a halo of ``halo``
    voxels (:data:`MIN_SHADING_HALO`, 2, for ``shading=True``) and ``levels`` coarser levels
    (``"auto"``: until one fits a brick; a number: exactly that many).

    ``progress(done, total)`` is called as z-slices are consumed; an exception it raises stops
    the conversion and is raised here. Raw files need ``dims=(nx, ny, nz)`` and ``dtype``
    (``"u8"``, ``"u16"``, ``"i16"``, ``"f32"`` or a numpy dtype); ``spacing``, ``byte_order``,
    ``zarr_level``, ``channel``, ``time`` and ``series`` are the CLI's input options
    (``time`` picks a time point of a 4-D NIfTI, NRRD or MetaImage file too); ``dtype="f32"``
    with a file that has a header accepts rounding to f32 where the conversion rule would
    refuse it (docs/inputs.md). What the reader notes — a rotated frame it converts in the
    index frame, DICOM files it skips — is issued as a :class:`UserWarning`.

    The store appears only when complete (Ctrl-C leaves nothing behind). Returns a dict:
    ``path``, ``bricks`` (of every level), ``bytes`` (file size), ``levels``.
    """
    return _brickcast.convert_native(
        os.fspath(src), os.fspath(dst), brick, halo, levels, progress, **raw_options
    )
