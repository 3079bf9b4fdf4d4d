"""Lazy, read-only array views of a store's levels (``Renderer.level(L)``)."""

from __future__ import annotations

import operator
import os
from typing import Any, Iterator, List, Optional, Tuple, Union

import numpy as np
from numpy.lib.mixins import NDArrayOperatorsMixin

#: Per axis of the level (z, y, x): the voxel index kept (an axis indexed away) or the range of
#: voxel indices selected, in the order they appear.
_Axis = Union[int, range]


class LevelArray(NDArrayOperatorsMixin):
    """Level ``level`` of a renderer's store — or a selection of it — as a lazy, read-only
    array; the whole level has shape ``(z, y, x)``.

    Indexing reads nothing: ``level[z0:z1, y0:y1, x0:x1]`` (integers, slices with any step,
    ``...``; negative indices count from the end) returns another ``LevelArray``, a view of
    the selection, and views compose — ``level[:, 100:300, 50:400][17]`` is the view
    ``level[17, 100:300, 50:400]``. The voxels are read when the view is turned into a numpy
    array (``numpy.asarray(view)``, :meth:`read`, or any numpy function or operator, which
    take it as its array), and then only from the bricks the final selection overlaps. So a
    volume larger than memory can be sliced plane by plane in any order of indexing — what
    napari does, which takes the on-screen part of a level before the plane.
    ``Renderer.region_reads`` counts what was read.

    ``scale`` and ``translate`` are those of the whole level (napari's ``scale`` and
    ``translate`` for it), also on a view.
    """

    def __init__(
        self,
        renderer: Any,
        level: int,
        channel: int = 0,
        _axes: Optional[Tuple[_Axis, _Axis, _Axis]] = None,
    ) -> None:
        info = renderer.info
        lv = info["levels"][level]
        self.renderer = renderer
        self.level = int(level)
        #: The channel of a store of several channels (0 otherwise).
        self.channel = int(channel)
        self.dtype = np.dtype(info["dtype"])
        #: The whole level's shape (z, y, x).
        self.level_shape: Tuple[int, int, int] = tuple(int(n) for n in lv["shape"])  # type: ignore[assignment]
        #: Voxel spacing (z, y, x) of the level, for napari's ``scale``.
        self.scale: Tuple[float, float, float] = tuple(float(s) for s in reversed(lv["spacing"]))  # type: ignore[assignment]
        #: World position of the level's voxel 0 (z, y, x), for napari's ``translate``.
        self.translate: Tuple[float, float, float] = tuple(
            float(o) for o in reversed(lv["offset"])
        )  # type: ignore[assignment]
        if _axes is None:
            _axes = tuple(range(n) for n in self.level_shape)  # type: ignore[assignment]
        self._axes: Tuple[_Axis, _Axis, _Axis] = _axes  # type: ignore[assignment]
        self.shape: Tuple[int, ...] = tuple(len(a) for a in self._axes if isinstance(a, range))

    def _view(self, axes: Tuple[_Axis, _Axis, _Axis]) -> "LevelArray":
        v = object.__new__(LevelArray)
        v.__dict__.update(self.__dict__)
        v._axes = axes
        v.shape = tuple(len(a) for a in axes if isinstance(a, range))
        return v

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def nbytes(self) -> int:
        return self.size * self.dtype.itemsize

    def __len__(self) -> int:
        if not self.shape:
            raise TypeError("len() of a 0-d LevelArray")
        return self.shape[0]

    def __iter__(self) -> Iterator["LevelArray"]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        ch = f" channel {self.channel}" if self.channel else ""
        whole = all(isinstance(a, range) and a == range(n) for a, n in zip(self._axes, self.level_shape))
        sel = "" if whole else " [" + ", ".join(_axis_repr(a) for a in self._axes) + "]"
        return f"<brickcast.LevelArray level {self.level}{ch}{sel} shape {self.shape} {self.dtype}>"

    # --- Reading -------------------------------------------------------------------------

    def read(self) -> np.ndarray:
        """The selected voxels as a new numpy array, read from only the bricks they lie in."""
        lo: List[int] = []
        hi: List[int] = []
        rel: List[Any] = []
        for a in self._axes:
            if isinstance(a, range):
                if len(a) == 0:
                    return np.empty(self.shape, dtype=self.dtype)
                first, last = min(a[0], a[-1]), max(a[0], a[-1])
                lo.append(first)
                hi.append(last + 1)
                # The same selection relative to the box read (a view, no copy).
                stop = a[-1] - first + (1 if a.step > 0 else -1)
                rel.append(slice(a[0] - first, None if stop < 0 else stop, a.step))
            else:
                lo.append(a)
                hi.append(a + 1)
                rel.append(0)
        # The region is (x, y, z); the axes are (z, y, x).
        block = self.renderer._read_region(
            self.level, (lo[2], lo[1], lo[0]), (hi[2], hi[1], hi[0]), self.channel
        )
        out = block[tuple(rel)]
        return out if isinstance(out, np.ndarray) else np.asarray(out)

    #: dask's name for :meth:`read`.
    compute = read

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        """The selection as a new numpy array (NumPy's array protocol: ``numpy.asarray``).

        The voxels live in the store, so an array of them is always a copy: ``copy=False``
        (NumPy 2's "never copy") raises ``ValueError``, as NumPy does for what it cannot give
        without one; ``copy=None`` and ``copy=True`` read it. ``dtype`` converts the array
        read (in place of a second copy where it already has that dtype).
        """
        if copy is False:
            raise ValueError(
                f"{self!r}: numpy.asarray(..., copy=False) cannot be honoured, the voxels are "
                "read from the store into a new array (use copy=None)"
            )
        a = self.read()
        if dtype is not None and np.dtype(dtype) != a.dtype:
            a = a.astype(dtype)
        return a

    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        # Operators and ufuncs (``view + 1``, ``np.maximum(view, 0)``) work on the voxels read.
        if any(isinstance(o, LevelArray) for o in kwargs.get("out", ())):
            raise TypeError("a LevelArray is read-only: it cannot be a ufunc's out=")
        inputs = tuple(o.read() if isinstance(o, LevelArray) else o for o in inputs)
        return getattr(ufunc, method)(*inputs, **kwargs)

    def __array_function__(self, func: Any, types: Any, args: Any, kwargs: Any) -> Any:
        # numpy functions (``np.mean(view)``, ``np.array_equal(view, a)``) on the voxels read;
        # the ones that only ask for the geometry read nothing.
        if func in (np.shape, np.ndim, np.size) and len(args) == 1 and not kwargs:
            return {np.shape: self.shape, np.ndim: self.ndim, np.size: self.size}[func]
        return func(*_read_all(args), **_read_all(kwargs))

    def astype(self, dtype: Any, **kwargs: Any) -> np.ndarray:
        """The selection read, as ``numpy.ndarray.astype``."""
        return self.read().astype(dtype, **kwargs)

    def __int__(self) -> int:
        return int(self.read())

    def __float__(self) -> float:
        return float(self.read())

    def __copy__(self) -> "LevelArray":
        return self

    def __deepcopy__(self, memo: Any) -> "LevelArray":
        # Read-only: the view itself is a faithful deep copy (napari's "Duplicate layer"
        # deep-copies the layer's data), and it shares the renderer and its cache.
        return self

    def __reduce__(self) -> Any:
        # Pickled as the store's path and the selection; unpickling opens the store again.
        path = str(self.renderer.info.get("path") or "")
        if os.path.exists(path):
            path = os.path.abspath(path)
        elif "://" not in path:
            raise TypeError(
                f"{self!r}: a level of an in-memory volume cannot be pickled (write it with "
                "brickcast.write_store and open the file)"
            )
        return (_reopen, (path, self.level, self.channel, self._axes))

    # --- Indexing ------------------------------------------------------------------------

    def _key(self, key: Any) -> List[Any]:
        n = self.ndim
        if not isinstance(key, tuple):
            key = (key,)
        if sum(k is Ellipsis for k in key) > 1:
            raise IndexError("an index can only have a single ellipsis ('...')")
        if any(k is Ellipsis for k in key):
            i = next(j for j, k in enumerate(key) if k is Ellipsis)
            fill = (slice(None),) * max(0, n - (len(key) - 1))
            key = key[:i] + fill + key[i + 1 :]
        if len(key) > n:
            raise IndexError(f"too many indices for a {n}-D array: {len(key)}")
        return list(key) + [slice(None)] * (n - len(key))

    def __getitem__(self, key: Any) -> "LevelArray":
        """A view of the selection (nothing is read: see the class)."""
        keys = iter(self._key(key))
        axes: List[_Axis] = []
        for a in self._axes:
            if not isinstance(a, range):
                axes.append(a)
                continue
            k = next(keys)
            if isinstance(k, slice):
                axes.append(a[k])
                continue
            try:
                i = operator.index(k)
            except TypeError:
                raise IndexError(
                    f"only integers, slices and '...' index a LevelArray, not {k!r}"
                ) from None
            if not -len(a) <= i < len(a):
                raise IndexError(f"index {i} is out of bounds for an axis of {len(a)}")
            axes.append(a[i])
        return self._view(tuple(axes))  # type: ignore[arg-type]


def _axis_repr(a: _Axis) -> str:
    if not isinstance(a, range):
        return str(a)
    if len(a) == 0:
        return "0:0"
    step = "" if a.step == 1 else f":{a.step}"
    stop = a[-1] + (1 if a.step > 0 else -1)
    return f"{a[0]}:{'' if stop < 0 else stop}{step}"


def _read_all(x: Any) -> Any:
    if isinstance(x, (LevelArray, LevelStack)):
        return x.read()
    if isinstance(x, (list, tuple)):
        return type(x)(_read_all(v) for v in x)
    if isinstance(x, dict):
        return {k: _read_all(v) for k, v in x.items()}
    return x


def _reopen(path: str, level: int, channel: int, axes: Tuple[_Axis, _Axis, _Axis]) -> LevelArray:
    import brickcast

    return brickcast.open(path).level(level, channel)._view(axes)


class LevelStack(NDArrayOperatorsMixin):
    """Several stores' levels of one shape stacked on a new first axis (napari's
    ``stack=True``), as lazily as :class:`LevelArray`: indexing composes (each store's view
    is indexed, nothing read) and numpy reads only the bricks of the final selection, of
    only the stores it keeps. ``members`` are the stores' views, ``index`` the stores kept
    (a range, or one store's index when the stack axis was indexed away)."""

    def __init__(self, members: List[LevelArray], index: Optional[range] = None) -> None:
        shapes = {m.shape for m in members}
        dtypes = {m.dtype for m in members}
        if len(shapes) != 1 or len(dtypes) != 1:
            raise ValueError(
                "cannot stack levels of different shapes or voxel types: "
                + ", ".join(f"{m.shape} {m.dtype}" for m in members)
            )
        self.members = list(members)
        self.index = range(len(members)) if index is None else index
        self.dtype = members[0].dtype
        self.shape: Tuple[int, ...] = (len(self.index),) + tuple(members[0].shape)

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def nbytes(self) -> int:
        return self.size * self.dtype.itemsize

    def __len__(self) -> int:
        return self.shape[0]

    def __repr__(self) -> str:
        return f"<brickcast.LevelStack of {len(self.index)} stores shape {self.shape} {self.dtype}>"

    def __getitem__(self, key: Any) -> Any:
        """A view of the selection: a stack, or one store's :class:`LevelArray`."""
        if not isinstance(key, tuple):
            key = (key,)
        if sum(k is Ellipsis for k in key) > 1:
            raise IndexError("an index can only have a single ellipsis ('...')")
        if any(k is Ellipsis for k in key):
            i = next(j for j, k in enumerate(key) if k is Ellipsis)
            key = key[:i] + (slice(None),) * max(0, self.ndim - (len(key) - 1)) + key[i + 1 :]
        if len(key) > self.ndim:
            raise IndexError(f"too many indices for a {self.ndim}-D array: {len(key)}")
        first, rest = (key[0], key[1:]) if key else (slice(None), ())
        if isinstance(first, slice):
            index: Union[range, int] = self.index[first]
        else:
            try:
                i = operator.index(first)
            except TypeError:
                raise IndexError(
                    f"only integers, slices and '...' index a LevelStack, not {first!r}"
                ) from None
            if not -len(self.index) <= i < len(self.index):
                raise IndexError(f"index {i} is out of bounds for an axis of {len(self.index)}")
            index = self.index[i]
        members = [m[rest] if rest else m for m in self.members]
        if isinstance(index, range):
            stack = object.__new__(LevelStack)
            stack.members, stack.index, stack.dtype = members, index, self.dtype
            stack.shape = (len(index),) + tuple(members[0].shape)
            return stack
        return members[index]

    def read(self) -> np.ndarray:
        """The selected voxels of every store kept, stacked (a new numpy array)."""
        if len(self.index) == 0:
            return np.empty(self.shape, dtype=self.dtype)
        return np.stack([self.members[i].read() for i in self.index])

    compute = read

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        if copy is False:
            raise ValueError(f"{self!r}: numpy.asarray(..., copy=False) cannot be honoured")
        a = self.read()
        return a.astype(dtype) if dtype is not None and np.dtype(dtype) != a.dtype else a

    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        if any(isinstance(o, (LevelArray, LevelStack)) for o in kwargs.get("out", ())):
            raise TypeError("a LevelStack is read-only: it cannot be a ufunc's out=")
        return getattr(ufunc, method)(*_read_all(inputs), **kwargs)

    def __array_function__(self, func: Any, types: Any, args: Any, kwargs: Any) -> Any:
        if func in (np.shape, np.ndim, np.size) and len(args) == 1 and not kwargs:
            return {np.shape: self.shape, np.ndim: self.ndim, np.size: self.size}[func]
        return func(*_read_all(args), **_read_all(kwargs))

    def __deepcopy__(self, memo: Any) -> "LevelStack":
        return self  # read-only, as LevelArray


def _reading(name: str) -> Any:
    def method(self: Any, *args: Any, **kwargs: Any) -> Any:
        return getattr(self.read(), name)(*args, **kwargs)

    method.__name__ = name
    method.__doc__ = f"``numpy.ndarray.{name}`` of the selection read."
    return method


#: numpy.ndarray methods a view has too (on the voxels read), so code written for the arrays
#: indexing used to return keeps working: ``level[56].max()``.
READING_METHODS = ("all", "any", "argmax", "argmin", "copy", "flatten", "max", "mean", "min",
                   "ravel", "reshape", "std", "sum", "tobytes", "tolist", "transpose")
for _cls in (LevelArray, LevelStack):
    for _name in READING_METHODS:
        setattr(_cls, _name, _reading(_name))
del _cls, _name
