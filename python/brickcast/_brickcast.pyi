"""Typed surface of brickcast's native module (re-exported by ``brickcast``).

python/tests/test_package.py checks every signature here against the module's own
(``inspect.signature``): names, kinds and defaults.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._array import LevelArray

PathLike = Union[str, "os.PathLike[str]"]
Vec3 = Tuple[float, float, float]
#: A transfer function: a preset name or file, an (N, 4) RGBA / (N, 5) s,r,g,b,a array, or a
#: colormap (callable on values in [0, 1] returning RGBA rows).
TransferFunction = Union[str, npt.ArrayLike, Callable[[np.ndarray], Any]]

#: Names of the preset transfer functions.
TRANSFER_FUNCTIONS: List[str]
#: Bricks' core size (voxels per side) when none is given (``brickcast convert``'s).
DEFAULT_BRICK: int
#: Halo width (voxels) when none is given (``brickcast convert``'s).
DEFAULT_HALO: int
#: The halo ``shading=True`` needs.
MIN_SHADING_HALO: int
#: The package's version (python/Cargo.toml's).
__version__: str

class StoreError(OSError):
    """A store or input volume is corrupt or cannot be read."""

class Progressive(Iterator[Tuple[int, np.ndarray]]):
    """``(level, image)`` passes of a progressive render, coarsest first."""

    def __iter__(self) -> Progressive: ...
    def __next__(self) -> Tuple[int, np.ndarray]: ...
    def cancel(self) -> None:
        """Stops the passes still to come."""

class Renderer:
    """A renderer kept open on one volume, rendering frames from a shared brick cache."""

    # render, render_progressive and request take the same keyword arguments (one list in
    # python/src/renderer.rs); tf=None is "linear", dtype=None is uint8.
    def render(
        self,
        *,
        view: Sequence[float] = (0.0, 0.0, 1.0),
        up: Sequence[float] = (0.0, 1.0, 0.0),
        size: Sequence[int] = (512, 512),
        tf: Optional[TransferFunction] = None,
        tf_range: Union[str, Sequence[float], None] = None,
        compositing: str = "ea",
        attenuation: float = 0.05,
        iso_threshold: Optional[float] = None,
        shading: bool = False,
        shading_params: Optional[Tuple[float, float, float, float]] = None,
        step: float = 1.0,
        mode: str = "data",
        level: int = 0,
        lod: Union[str, float, None] = None,
        zoom: float = 1.0,
        focus: Optional[Sequence[float]] = None,
        azimuth: float = 0.0,
        elevation: float = 0.0,
        crop: Optional[Sequence[float]] = None,
        perspective: Optional[float] = None,
        background: Optional[Sequence[float]] = None,
        kernel: str = "auto",
        dtype: Any = None,
        channels: Optional[Sequence[Dict[str, Any]]] = None,
    ) -> np.ndarray:
        """One frame: (H, W, 4) uint8 RGBA (the CLI's PNG pixels), or the float image with
        ``dtype="float32"``. ``channels``, for a store of several channels: a list of
        ``{"channel": C, "color": "green", "range": (lo, hi), "on": True}`` (color, range and
        on optional; default every channel in green, magenta, cyan, yellow, … over its own
        range; docs/rendering.md § Channels; several channels composite by ``"ea"``, ``"mip"``
        or ``"minip"``). ``compositing``: ``"ea"`` (emission–absorption), ``"mip"``,
        ``"minip"``, ``"average"``, ``"attenuated_mip"`` (with ``attenuation``),
        ``"additive"`` or ``"iso"`` (the first crossing of ``iso_threshold``, shaded;
        docs/rendering.md § Compositing, § Isosurface)."""
    def render_progressive(
        self,
        *,
        view: Sequence[float] = (0.0, 0.0, 1.0),
        up: Sequence[float] = (0.0, 1.0, 0.0),
        size: Sequence[int] = (512, 512),
        tf: Optional[TransferFunction] = None,
        tf_range: Union[str, Sequence[float], None] = None,
        compositing: str = "ea",
        attenuation: float = 0.05,
        iso_threshold: Optional[float] = None,
        shading: bool = False,
        shading_params: Optional[Tuple[float, float, float, float]] = None,
        step: float = 1.0,
        mode: str = "data",
        level: int = 0,
        lod: Union[str, float, None] = None,
        zoom: float = 1.0,
        focus: Optional[Sequence[float]] = None,
        azimuth: float = 0.0,
        elevation: float = 0.0,
        crop: Optional[Sequence[float]] = None,
        perspective: Optional[float] = None,
        background: Optional[Sequence[float]] = None,
        kernel: str = "auto",
        dtype: Any = None,
        channels: Optional[Sequence[Dict[str, Any]]] = None,
    ) -> Progressive:
        """Passes from the coarsest level down to the frame's; the last equals ``render``."""
    def request(
        self,
        *,
        view: Sequence[float] = (0.0, 0.0, 1.0),
        up: Sequence[float] = (0.0, 1.0, 0.0),
        size: Sequence[int] = (512, 512),
        tf: Optional[TransferFunction] = None,
        tf_range: Union[str, Sequence[float], None] = None,
        compositing: str = "ea",
        attenuation: float = 0.05,
        iso_threshold: Optional[float] = None,
        shading: bool = False,
        shading_params: Optional[Tuple[float, float, float, float]] = None,
        step: float = 1.0,
        mode: str = "data",
        level: int = 0,
        lod: Union[str, float, None] = None,
        zoom: float = 1.0,
        focus: Optional[Sequence[float]] = None,
        azimuth: float = 0.0,
        elevation: float = 0.0,
        crop: Optional[Sequence[float]] = None,
        perspective: Optional[float] = None,
        background: Optional[Sequence[float]] = None,
        kernel: str = "auto",
        dtype: Any = None,
        channels: Optional[Sequence[Dict[str, Any]]] = None,
    ) -> Dict[str, Any]:
        """The frame the keywords ask for as the request layer's dict (``FrameSpec``), checked
        but not rendered: what ``brickcast render --print-request`` prints."""
    def default_tf_range(self) -> Tuple[float, float]:
        """The range a frame without ``tf_range`` maps to [0, 1] (``brickcast info``'s
        automatic range)."""
    @property
    def last_stats(self) -> Optional[Dict[str, Any]]:
        """The last frame's measurements (the keys of ``brickcast render --stats-json``)."""
    @property
    def region_reads(self) -> Dict[str, int]:
        """What the level arrays have read: ``{"regions", "bricks", "bytes"}`` (stored bytes)."""
    @property
    def info(self) -> Dict[str, Any]:
        """The store summary: the keys of ``brickcast info --json`` (dims, shape, dtype,
        spacing, origin, value_range, brick_size, halo, path, levels, ...)."""
    @property
    def level_count(self) -> int:
        """How many levels the store has."""
    def level(self, level: int, channel: int = 0) -> LevelArray:
        """Level ``level`` (of channel ``channel`` in a store of several) as a lazy
        (z, y, x) array read brick by brick."""
    def _read_region(
        self,
        level: int,
        lo: Tuple[int, int, int],
        hi: Tuple[int, int, int],
        channel: int = 0,
    ) -> np.ndarray: ...

def open(
    path: PathLike,
    memory: Union[int, str, None] = None,
    threads: Optional[int] = None,
    readers: Optional[int] = None,
    *,
    brick: int = 32,
    mmap: bool = False,
    **raw_options: Any,
) -> Renderer:
    """Opens a renderer on a store, a volume file, or an OME-Zarr image (a directory or an
    ``http(s)://…/x.ome.zarr`` URL), which is rendered in place: bricks are assembled from its
    chunks as frames need them, its own datasets are the levels, and ``zarr_level``,
    ``channel``, ``time`` select (``channels="all"`` or a list of channels: those channels as
    one image of several); its sidecar index (``brickcast index``) is used when it
    matches, and a ``UserWarning`` says how the default value range was chosen without one.
    Store files are read with ``pread``;
    ``mmap=True`` maps them (not under a ``memory`` budget smaller than the file): a mapped file
    must not be changed in place while open — truncating or rewriting it can crash the process
    (``SIGBUS``) or, for bricks already cached, go unnoticed. brickcast's own writers write a
    new file and rename it, which is safe."""

def convert_native(
    src: PathLike,
    dst: PathLike,
    brick: int,
    halo: int,
    levels: Union[str, int, None],
    progress: Optional[Callable[[int, int], Any]],
    **raw_options: Any,
) -> Dict[str, Any]: ...
def from_array_native(*args: Any) -> Renderer: ...
def write_store_native(*args: Any) -> Dict[str, Any]: ...
def encode_png(image: np.ndarray) -> bytes: ...
