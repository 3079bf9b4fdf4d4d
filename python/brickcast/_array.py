"""Lazy, read-only array views of a store's levels (``Renderer.level(L)``)."""

from __future__ import annotations

from typing import Any, List, Tuple

import operator

import numpy as np


class LevelArray:
    """Level ``level`` of a renderer's store as a read-only array of shape ``(z, y, x)``.

    Nothing is read until it is indexed: ``level[z0:z1, y0:y1, x0:x1]`` (integers, slices with
    any step, ``...``; negative indices count from the end) reads only the bricks the selection
    overlaps, assembles their voxels and returns a numpy array — so a volume larger than memory
    can be sliced plane by plane (what napari does with it). ``numpy.asarray(level)`` reads the
    whole level.
    """

    def __init__(self, renderer: Any, level: int, channel: int = 0) -> None:
        info = renderer.info
        lv = info["levels"][level]
        self.renderer = renderer
        self.level = int(level)
        #: The channel of a store of several channels (0 otherwise).
        self.channel = int(channel)
        self.shape: Tuple[int, int, int] = tuple(int(n) for n in lv["shape"])  # type: ignore[assignment]
        self.dtype = np.dtype(info["dtype"])
        #: Voxel spacing (z, y, x), for napari's ``scale``.
        self.scale: Tuple[float, float, float] = tuple(float(s) for s in reversed(lv["spacing"]))  # type: ignore[assignment]
        #: World position of voxel 0 (z, y, x), for napari's ``translate``.
        self.translate: Tuple[float, float, float] = tuple(
            float(o) for o in reversed(lv["offset"])
        )  # type: ignore[assignment]

    ndim = 3

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def nbytes(self) -> int:
        return self.size * self.dtype.itemsize

    def __len__(self) -> int:
        return self.shape[0]

    def __repr__(self) -> str:
        ch = f" channel {self.channel}" if self.channel else ""
        return f"<brickcast.LevelArray level {self.level}{ch} shape {self.shape} {self.dtype}>"

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        """The whole level as a new numpy array (NumPy's array protocol: ``numpy.asarray``).

        The voxels live in the store, so an array of them is always a copy: ``copy=False``
        (NumPy 2's "never copy") raises ``ValueError``, as NumPy does for what it cannot give
        without one; ``copy=None`` and ``copy=True`` read the level. ``dtype`` converts the
        array read (in place of a second copy where it already has that dtype).
        """
        if copy is False:
            raise ValueError(
                f"{self!r}: numpy.asarray(..., copy=False) cannot be honoured, the voxels are "
                "read from the store into a new array (use copy=None)"
            )
        a = self[...]
        if dtype is not None and np.dtype(dtype) != a.dtype:
            a = a.astype(dtype)
        return a

    def _key(self, key: Any) -> List[Any]:
        if not isinstance(key, tuple):
            key = (key,)
        if sum(k is Ellipsis for k in key) > 1:
            raise IndexError("an index can only have a single ellipsis ('...')")
        if any(k is Ellipsis for k in key):
            i = next(j for j, k in enumerate(key) if k is Ellipsis)
            fill = (slice(None),) * (3 - (len(key) - 1))
            key = key[:i] + fill + key[i + 1 :]
        if len(key) > 3:
            raise IndexError(f"too many indices for a 3-D array: {len(key)}")
        return list(key) + [slice(None)] * (3 - len(key))

    def __getitem__(self, key: Any) -> np.ndarray:
        """The selected voxels as a numpy array, read from only the bricks they lie in."""
        lo: List[int] = []
        hi: List[int] = []
        rel: List[Any] = []
        out_shape: List[int] = []
        for k, n in zip(self._key(key), self.shape):
            if isinstance(k, slice):
                r = range(*k.indices(n))
                out_shape.append(len(r))
                if len(r) == 0:
                    lo.append(0)
                    hi.append(0)
                    rel.append(slice(0, 0))
                    continue
                a, b = min(r[0], r[-1]), max(r[0], r[-1]) + 1
                lo.append(a)
                hi.append(b)
                # The same selection relative to the box read (a view, no copy).
                stop = r[-1] - a + (1 if r.step > 0 else -1)
                rel.append(slice(r[0] - a, None if stop < 0 else stop, r.step))
            else:
                try:
                    i = operator.index(k)
                except TypeError:
                    raise IndexError(
                        f"only integers, slices and '...' index a LevelArray, not {k!r}"
                    ) from None
                if not -n <= i < n:
                    raise IndexError(f"index {i} is out of bounds for an axis of {n}")
                i %= n
                lo.append(i)
                hi.append(i + 1)
                rel.append(0)
        if 0 in out_shape:
            return np.empty(out_shape, dtype=self.dtype)
        # The region is (x, y, z); the key is (z, y, x).
        block = self.renderer._read_region(
            self.level, (lo[2], lo[1], lo[0]), (hi[2], hi[1], hi[0]), self.channel
        )
        return block[tuple(rel)]
