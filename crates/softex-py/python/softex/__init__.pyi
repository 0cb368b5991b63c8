"""Type stubs for softex: soft objects whose solid textures follow their keys."""

import os
from typing import Any, Callable, Literal, Mapping, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "os.PathLike[str]"]
_Progress = Union[bool, None, Callable[[int, int], object]]

class SceneError(ValueError):
    """A scene that could not be read: the file, line, column, field and what is wrong.

    ``str(e)`` is the whole message as ``softex check`` prints it (the offending line quoted).
    """

    path: str
    """The scene's name as given: a file name, ``"<string>"``, ``"<dict>"``."""
    line: int
    """1-based line of the offending text; 0 when the error has no position."""
    column: int
    """1-based column, in characters; 0 when the error has no position."""
    field: str
    """The field's path, e.g. ``"key[1].radius"``; ``""`` for the whole document."""
    message: str
    """What is wrong and what is allowed, without the location."""
    def __init__(
        self, text: str, path: str = "", line: int = 0, column: int = 0, field: str = "", message: str = ""
    ) -> None: ...

def load(path: _Path) -> Scene:
    """Read a scene file: TOML, or JSON when the name ends in ``.json``; at most 64 MiB of UTF-8.

    Raises :class:`SceneError` when the scene is invalid, ``OSError`` when it cannot be read.
    """

def loads(text: str, format: Literal["toml", "json"] = "toml", name: str = "<string>") -> Scene:
    """Read a scene from its text; ``name`` names it in errors."""

def default_scene() -> Scene:
    """The built-in default scene (two droplets merging, the paper's Figure 3)."""

def default_animation() -> Scene:
    """The built-in default animation (two droplets splitting)."""

def schema() -> dict[str, Any]:
    """The JSON Schema of scene files (what ``softex schema`` prints)."""

class Scene:
    """A scene: read once from a scene file, giving the scene at any time.

    Immutable and safe to share between threads; the work releases the GIL.
    """

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], name: str = "<dict>") -> Scene:
        """Read a scene from a dict shaped like the scene file (numpy values are fine)."""
    @property
    def name(self) -> str:
        """The scene's name: its file name as given, or ``"<string>"``, ``"<dict>"``."""
    @property
    def duration(self) -> float:
        """Length in seconds (an animated scene without ``duration`` lasts 2 s; a still 0)."""
    @property
    def fps(self) -> float:
        """Frames per second (default 24)."""
    @property
    def frame_count(self) -> int:
        """``round(duration * fps)``, at least 1; ``ValueError`` past 1 000 000 frames."""
    @property
    def animated(self) -> bool:
        """Whether anything changes with time."""
    @property
    def time(self) -> float:
        """The time this scene shows: 0, or the time given to :meth:`at`."""
    @property
    def magic(self) -> float:
        """The iso-value of the surface."""
    @property
    def keys(self) -> list[dict[str, Any]]:
        """The keys at this scene's time, one dict each with the scene file's names."""
    @property
    def text(self) -> str | None:
        """The scene file's text (``None`` for a scene from :meth:`at`)."""
    def to_dict(self) -> dict[str, Any]:
        """The scene file as a dict (what :meth:`from_dict` reads back)."""
    def at(self, t: float) -> Scene:
        """The scene at time ``t`` seconds, as a still scene."""
    def summary(self) -> str:
        """One line describing the scene: key counts, magic, texture space, bounds."""
    def eval(
        self, points: npt.ArrayLike, time: float = 0.0
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Field ``(N,)``, gradient ``(N, 3)`` and ``<f,h,c>`` ``(N, 3)`` (NaN rows where
        undefined) at ``points`` ``(N, 3)``: bitwise the numbers of ``softex eval``. A point
        whose ``<f,h,c>`` is NaN or infinite raises ``ValueError`` naming the key and expression."""
    def mesh(
        self,
        cell: float | None = None,
        time: float = 0.0,
        colors: bool = False,
        max_triangles: int | None = None,
        max_cells: int | None = None,
    ) -> Mesh:
        """A triangle mesh of the surface (the polygonizer of ``softex mesh``)."""
    def render(
        self,
        size: tuple[int, int] | None = None,
        samples: int | None = None,
        renderer: Literal["raster", "raytrace"] | None = None,
        time: float = 0.0,
        shadows: bool | None = None,
        aov: bool = False,
        cell: float | None = None,
        aa_threshold: float | None = None,
        max_triangles: int | None = None,
        max_cells: int | None = None,
        texture_filter: Literal["box", "none"] | None = None,
    ) -> Image:
        """An image of the scene; every option defaults to the scene's ``[render]`` table,
        else 640×480, 16 samples, the rasterizer."""
    def animate(
        self,
        output: _Path,
        frames: int | tuple[int, int] | None = None,
        fps: float | None = None,
        size: tuple[int, int] | None = None,
        samples: int | None = None,
        renderer: Literal["raster", "raytrace"] | None = None,
        shadows: bool | None = None,
        cell: float | None = None,
        aa_threshold: float | None = None,
        max_triangles: int | None = None,
        max_cells: int | None = None,
        resume: bool = False,
        shard: tuple[int, int] | None = None,
        progress: _Progress = True,
        texture_filter: Literal["box", "none"] | None = None,
    ) -> dict[str, Any]:
        """Render the animation into ``output`` (.mp4, .webm, .gif, .png/.apng, or a
        directory of PNG frames) as ``softex animate`` does; returns its summary."""

class Mesh:
    """A closed, oriented triangle mesh of a scene's surface. Arrays are new on each access."""

    @property
    def vertices(self) -> npt.NDArray[np.float32]:
        """``(V, 3)`` float32 positions."""
    @property
    def normals(self) -> npt.NDArray[np.float32]:
        """``(V, 3)`` float32 unit outward normals."""
    @property
    def fhc(self) -> npt.NDArray[np.float32]:
        """``(V, 3)`` float32 texture coordinates ``<f,h,c>``."""
    @property
    def faces(self) -> npt.NDArray[np.uint32]:
        """``(F, 3)`` uint32 vertex indices, counter-clockwise seen from outside."""
    @property
    def colors(self) -> npt.NDArray[np.uint8] | None:
        """``(V, 3)`` uint8 sRGB vertex colours, or ``None``."""
    @property
    def vertex_count(self) -> int:
        """Number of vertices."""
    @property
    def triangle_count(self) -> int:
        """Number of triangles."""
    @property
    def stats(self) -> dict[str, Any]:
        """The polygonizer's figures (``cell``, ``components``, ...)."""
    def save(self, path: _Path, ascii: bool = False) -> None:
        """Write ``.ply`` / ``.obj`` / ``.glb`` (by extension) as ``softex mesh`` does, atomically."""
    def to_trimesh(self) -> Any:
        """A ``trimesh.Trimesh`` with ``vertex_normals`` and ``vertex_attributes["fhc"]``."""

class Image:
    """A rendered image: ``numpy.asarray(img)`` is ``(H, W, 4)`` uint8 sRGB with alpha."""

    @property
    def width(self) -> int:
        """Width in pixels."""
    @property
    def height(self) -> int:
        """Height in pixels."""
    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``."""
    def __array__(self, dtype: npt.DTypeLike | None = None, copy: bool | None = None) -> npt.NDArray[Any]:
        """The pixels as the PNG has them: ``(H, W, 4)`` uint8."""
    @property
    def linear(self) -> npt.NDArray[np.float32]:
        """``(H, W, 4)`` float32 linear RGB and coverage."""
    @property
    def aov(self) -> dict[str, npt.NDArray[np.float32]] | None:
        """With ``aov=True``: ``"fhc"``, ``"normal"`` ``(H, W, 3)``, ``"depth"``, ``"coverage"`` ``(H, W)``."""
    @property
    def stats(self) -> dict[str, Any]:
        """What the render did (renderer, counts, seconds per stage)."""
    def save(self, path: _Path, alpha: bool = False, png16: bool = False) -> None:
        """Write a ``.png`` as ``softex render`` does (or an ``.exr`` of the AOV planes), atomically."""
    def to_pil(self) -> Any:
        """A ``PIL.Image.Image`` in mode ``"RGBA"``."""
    def _repr_png_(self) -> bytes:
        """The PNG that Jupyter shows."""

__all__: Sequence[str]
