"""volslice: render volumes from Python on Vulkan, under a device-memory budget it enforces.

The bindings add no renderer of their own: ``Renderer.render`` draws with the same code, the
same defaults and the same ledger as ``volslice render``, so that a numpy array and the same
voxels written as NRRD give the same image, to the bit.

Axis order. Arrays are numpy's (z, y, x): ``volume.data[k, j, i]`` is voxel (i, j, k) of the
scene contract, whose x runs fastest in memory. So a C-contiguous (z, y, x) array *is* the
contract's x-fastest voxel order, and it is read in place. Per-axis tuples of a volume
(``spacing``, ``shape``) follow the array's axes (z, y, x). World coordinates (camera,
``clip_box``, ``clip_plane``, the light) are the scene file's (x, y, z), in the volume's units,
with the volume's box centred on the origin.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _volslice
from ._errors import BudgetError, DeviceError, FormatError, VolsliceError

__version__ = _volslice.__version__

__all__ = [
    "BudgetError",
    "DeviceError",
    "FormatError",
    "Image",
    "Renderer",
    "Scene",
    "Volume",
    "VolsliceError",
    "load",
    "tf_presets",
]

#: The voxel types a volume holds, read in place from an array of that type.
_IN_PLACE = {"u1": np.uint8, "u2": np.uint16, "i2": np.int16, "f4": np.float32}
#: Other types, converted with a warning: to the type volslice's file readers widen them to.
_CONVERTED = {"b": np.uint8, "i1": np.int16, "u4": np.float32, "i4": np.float32,
              "u8": np.float32, "i8": np.float32, "f2": np.float32, "f8": np.float32}
#: The most channels drawn together.
MAX_CHANNELS = 4


def tf_presets() -> list:
    """The names of the built-in transfer functions (``tf="ct-bone"``, ``"mri"``, …)."""
    return list(_volslice.tf_presets())


def _kind(dtype: np.dtype) -> str:
    """numpy's short code for a dtype: u1, i2, f4, b (bool)."""
    return "b" if dtype.kind == "b" else f"{dtype.kind}{dtype.itemsize}"


def _prepared(array: Any, channel_axis: Optional[int]) -> Tuple[np.ndarray, bool]:
    """The array as volslice reads it: C-contiguous, native byte order, of one of the four voxel
    types, channels (if any) first. Copies only where it must, and says so."""
    if isinstance(array, Volume):
        raise VolsliceError("Volume(volume): pass its .data, or the volume itself to render")
    try:
        a = np.asarray(array)
    except Exception as e:  # an object numpy cannot make an array of
        raise VolsliceError(f"cannot make an array of {type(array).__name__}: {e}") from None
    wanted = 3 if channel_axis is None else 4
    if a.ndim != wanted:
        hint = ("a (z, y, x) volume; for channels give channel_axis=" if channel_axis is None
                else f"(z, y, x) and the channel_axis={channel_axis}")
        raise VolsliceError(f"an array of {a.ndim} dimensions, shape {a.shape}: {wanted} expected, "
                            f"{hint}")
    if a.size == 0:
        raise VolsliceError(f"an empty array, shape {a.shape}: every axis needs a voxel")
    kind = _kind(a.dtype)
    if kind not in _IN_PLACE:
        target = _CONVERTED.get(kind)
        if target is None:
            raise VolsliceError(f"voxels of dtype {a.dtype}: volslice reads u8, u16, i16 and f32 "
                                "(and converts bool, i8, u32, i32, u64, i64, f16, f64)")
        warnings.warn(f"volslice: voxels of dtype {a.dtype} converted to {np.dtype(target)} "
                      "(a copy); u8, u16, i16 and f32 are read in place", stacklevel=3)
        a = a.astype(target)
    elif not a.dtype.isnative:
        warnings.warn(f"volslice: a {a.dtype.byteorder}-endian array converted to native byte "
                      "order (a copy)", stacklevel=3)
        a = a.astype(a.dtype.newbyteorder("="))
    if channel_axis is not None:
        if not -4 <= channel_axis < 4:
            raise VolsliceError(f"channel_axis={channel_axis}: an axis of a 4-d array, -4..3")
        a = np.moveaxis(a, channel_axis, 0)
        if not 2 <= a.shape[0] <= MAX_CHANNELS:
            raise VolsliceError(f"{a.shape[0]} channels on axis {channel_axis}: 2 to "
                                f"{MAX_CHANNELS} are drawn together (index one to draw it alone)")
    if not a.flags.c_contiguous:
        warnings.warn(f"volslice: a non-contiguous array (strides {a.strides}) copied once to "
                      "C order; a C-contiguous array is read in place", stacklevel=3)
        a = np.ascontiguousarray(a)
    return a, channel_axis is not None


def _xyz(values: Sequence[float], what: str) -> Tuple[float, float, float]:
    """A per-axis (z, y, x) tuple as the renderer's (x, y, z), checked."""
    try:
        z, y, x = (float(v) for v in values)
    except (TypeError, ValueError):
        raise VolsliceError(f"{what}={values!r}: three numbers (z, y, x)") from None
    return (x, y, z)


class Volume:
    """A volume in host memory: from a numpy array (read in place) or a file (``load``).

    ``Volume(array, spacing=(1, 1, 1), *, channel_axis=None)``

    - ``array``: shape (z, y, x), or with ``channel_axis`` 4-d with 2 to 4 channels drawn
      together. C-contiguous u8, u16, i16 and f32 arrays are used without a copy (keep them
      unchanged while a render runs); other dtypes are converted with a warning, and a
      non-contiguous array is copied once, with a warning.
    - ``spacing``: the voxel size along (z, y, x), the array's axes.

    NaN and infinite voxels have no colour: they are set to the smallest finite value, in a copy
    (with a warning), never in your array. An array with no finite value is refused.
    """

    def __init__(self, array: Any, spacing: Sequence[float] = (1.0, 1.0, 1.0), *,
                 channel_axis: Optional[int] = None):
        prepared, channels = _prepared(array, channel_axis)
        inner = _volslice._Volume.from_array(prepared, _kind(prepared.dtype),
                                             _xyz(spacing, "spacing"), channels, "array")
        if prepared.dtype == np.float32 and not inner.shares_array:
            warnings.warn("volslice: non-finite voxels set to the smallest finite value, in a "
                          "copy (your array is unchanged)", stacklevel=2)
        self._inner = inner
        self._data: Optional[np.ndarray] = prepared if not channels else np.moveaxis(
            prepared, 0, channel_axis)

    @classmethod
    def _of(cls, inner: Any) -> "Volume":
        volume = cls.__new__(cls)
        volume._inner = inner
        volume._data = None
        return volume

    @property
    def data(self) -> np.ndarray:
        """The voxels, shape (z, y, x) (channels on their axis): the array this volume was made
        from, or for a file a read-only array over the volume's own memory (no copy)."""
        if self._data is None:
            view = self._inner.voxels()
            view.flags.writeable = False
            self._data = view
        return self._data

    @property
    def shape(self) -> Tuple[int, int, int]:
        """(z, y, x) voxels."""
        x, y, z = self._inner.dims
        return (z, y, x)

    @property
    def spacing(self) -> Tuple[float, float, float]:
        """The voxel size along (z, y, x)."""
        x, y, z = self._inner.spacing
        return (z, y, x)

    @property
    def range(self) -> Tuple[float, float]:
        """The smallest and largest finite voxel value (over every channel)."""
        return tuple(self._inner.range)

    @property
    def channels(self) -> int:
        """How many channels are drawn together (1 for a scalar volume)."""
        return self._inner.channels

    @property
    def times(self) -> Optional[Tuple[int, int]]:
        """For one time point of a series: (the time point held, how many the file holds)."""
        points = self._inner.time_points
        return None if points is None else tuple(points)

    @property
    def provenance(self) -> Dict[str, Any]:
        """Where the voxels came from, as ``volslice info`` says: format, frames, channels, the
        RAS directions and origin the file states, the orientation applied, details."""
        return dict(self._inner.provenance)

    @property
    def path(self) -> Optional[str]:
        """The file it was read from (``None`` for an array)."""
        return self._inner.path

    def __repr__(self) -> str:
        source = self.path or "array"
        kind = self._inner.kind
        return (f"<volslice.Volume {source}: shape (z, y, x) {self.shape}, {kind}, spacing "
                f"{self.spacing}, range {self.range}, {self.channels} channel(s)>")


def load(path: Union[str, "os.PathLike[str]"], *, series: Optional[str] = None,
         time: Optional[int] = None, level: Optional[int] = None,
         channel: Optional[int] = None, orientation: str = "ras") -> Volume:
    """Reads a volume as ``volslice render`` does: NRRD, NIfTI (.nii, .nii.gz, .hdr/.img),
    MetaImage, TIFF, DICOM (a file or a folder), OME-Zarr, or ``synthetic:NAME:N``.

    ``series`` picks a DICOM SeriesInstanceUID, ``time`` a time point (from 0), ``level`` an
    OME-Zarr level, ``channel`` a channel (default 0, with a warning naming the others).
    ``orientation="ras"`` turns a file that states where the patient is to the nearest RAS
    voxel order (no resampling); ``"data"`` keeps the stored order.
    Raises ``FormatError`` (with ``path`` and ``field``) for a file it cannot read.
    """
    inner = _volslice._Volume.load(os.fspath(path), series, time, level, channel, orientation)
    return Volume._of(inner)


class Image(np.ndarray):
    """A rendered image: a numpy uint8 array (H, W, 3), or (H, W, 4) with ``alpha=True``,
    which a notebook shows as a picture."""

    def _repr_png_(self) -> Optional[bytes]:
        if self.ndim != 3 or self.shape[2] not in (3, 4) or self.dtype != np.uint8:
            return None
        h, w, c = self.shape
        return bytes(_volslice.encode_png(np.ascontiguousarray(self).tobytes(), w, h, c))

    def save(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Writes the image as a PNG file."""
        png = self._repr_png_()
        if png is None:
            raise VolsliceError(f"an array of shape {self.shape} and dtype {self.dtype} is not "
                                "an image")
        with open(path, "wb") as f:
            f.write(png)


class Scene:
    """The scene contract (docs/scene-format.md): volume, TF, camera, clip, mode… as the viewer
    saves it. ``Scene()`` is the command line's defaults."""

    def __init__(self) -> None:
        self._inner = _volslice._Scene()

    @classmethod
    def _of(cls, inner: Any) -> "Scene":
        scene = cls.__new__(cls)
        scene._inner = inner
        return scene

    @classmethod
    def from_json(cls, source: Union[str, "os.PathLike[str]"]) -> "Scene":
        """A scene from a JSON file, or from JSON text (relative paths then from the current
        folder). A scene file's relative paths (its volume, a TF file) are from its folder."""
        if isinstance(source, str) and source.lstrip().startswith("{"):
            return cls._of(_volslice._Scene.from_text(source, os.getcwd()))
        return cls._of(_volslice._Scene.from_file(os.fspath(source)))

    def to_json(self, path: Optional[Union[str, "os.PathLike[str]"]] = None) -> str:
        """The scene as JSON text; written to ``path`` as well if given."""
        text = self._inner.to_json()
        if path is not None:
            with open(path, "w") as f:
                f.write(text)
        return text

    @property
    def volume(self) -> Optional[str]:
        """The volume the scene names, if any."""
        return self._inner.volume

    @property
    def budget(self) -> Optional[int]:
        """The budget the scene asks for, in bytes (a ``Renderer`` keeps its own)."""
        return self._inner.budget

    def load_volume(self) -> Volume:
        """Reads the volume the scene names, with the series, time point, level, channel and
        orientation it picks."""
        if self.volume is None:
            raise VolsliceError("the scene names no volume: pass one to render")
        series, time, level, channel, orientation = self._inner.selection
        return load(self.volume, series=series, time=time, level=level, channel=channel,
                    orientation=orientation)

    def __repr__(self) -> str:
        return f"<volslice.Scene volume={self.volume!r}>"


def _camera(camera: Any) -> Optional[tuple]:
    """``camera`` as (eye, target, up, fov): a mapping with ``eye`` and optionally ``target``
    (default the origin), ``up`` (default +z) and ``fov`` (degrees, default 30)."""
    if camera is None:
        return None
    if not isinstance(camera, Mapping) or "eye" not in camera:
        raise VolsliceError(f"camera={camera!r}: a dict with 'eye' (and 'target', 'up', 'fov')")
    unknown = set(camera) - {"eye", "target", "up", "fov", "fov_y_deg"}
    if unknown:
        raise VolsliceError(f"camera: unknown keys {sorted(unknown)}; eye, target, up, fov")
    fov = camera.get("fov", camera.get("fov_y_deg", 30.0))
    return (tuple(camera["eye"]), tuple(camera.get("target", (0.0, 0.0, 0.0))),
            tuple(camera.get("up", (0.0, 0.0, 1.0))), float(fov))


class Renderer:
    """One Vulkan device and its ledger, under ``budget`` (bytes, text such as ``"256MiB"``, or
    ``"auto"``: the device's own figure). ``device`` picks one by index or name substring.

    Renders of the same volume drawn the same way keep its blocks resident between calls (a TF,
    range or crop change re-plans them, as in the viewer); another volume replaces them. The
    GIL is released while the device works. ``close()`` (or leaving a ``with`` block) frees
    everything; the ledger then holds 0 bytes.
    """

    def __init__(self, budget: Union[int, str] = "256MiB", device: Optional[Union[int, str]] = None):
        self._inner = _volslice._Renderer(budget, None if device is None else str(device))
        self._scene_volume: Optional[Tuple[Tuple[Any, ...], Volume]] = None

    def render(self, volume: Optional[Volume] = None, *, tf: Optional[str] = None,
               camera: Optional[Mapping[str, Any]] = None,
               size: Optional[Tuple[int, int]] = None, mode: Optional[str] = None,
               blend: Optional[str] = None, step: Optional[float] = None,
               clip_box: Optional[Sequence[float]] = None,
               clip_plane: Optional[Sequence[float]] = None, shading: Optional[bool] = None,
               scene: Optional[Scene] = None, alpha: bool = False,
               range: Optional[Tuple[float, float]] = None,
               classification: Optional[str] = None,
               background: Optional[Sequence[float]] = None,
               light: Optional[Sequence[float]] = None, drawing: Optional[str] = None,
               azimuth: float = 0.0) -> Image:
        """Renders ``volume`` (or the volume ``scene`` names) and returns the image.

        Each keyword left ``None`` keeps the scene's field, or without a scene the default:
        ``tf="ct-bone"`` (a preset name, a ParaView/Slicer TF file, or inline points),
        ``size=(512, 512)`` as (width, height), ``mode="image"`` (or ``"object"``),
        ``blend="composite"`` (or ``"max"``, ``"min"``), ``step=1`` (voxels),
        ``classification="post"`` (or ``"pre-integrated"``), ``shading=False``, the data's
        ``range``, a black ``background`` and a camera framing the volume. ``camera`` is a dict
        with ``eye`` and optionally ``target``, ``up`` and ``fov`` (degrees), in world
        coordinates (x, y, z). ``clip_box`` is (x0, y0, z0, x1, y1, z1) and ``clip_plane``
        (nx, ny, nz, d), keeping n·p ≥ d. ``azimuth`` turns the camera about its up axis, in
        degrees. ``drawing`` is ``"marched"`` (default), ``"single-pass"`` or ``"slices"``.

        Returns an ``Image``: (H, W, 3) uint8 over the background, or with ``alpha=True``
        (H, W, 4) straight RGBA over transparency.
        """
        if volume is None:
            if scene is None:
                raise VolsliceError("render(): give a volume, or a scene that names one")
            volume = self._volume_of(scene)
        elif not isinstance(volume, Volume):
            raise VolsliceError(f"render({type(volume).__name__}): a volslice.Volume; make one "
                                "with volslice.Volume(array) or volslice.load(path)")
        if scene is not None and not isinstance(scene, Scene):
            raise VolsliceError(f"scene={type(scene).__name__}: a volslice.Scene")
        base = scene._inner if scene is not None else _volslice._Scene()
        if scene is None and tf is None:
            tf = "ct-bone"
        if not isinstance(azimuth, (int, float)) or not math.isfinite(azimuth):
            raise VolsliceError(f"azimuth={azimuth!r}: a finite angle in degrees")
        overrides = {
            "tf": tf, "camera": _camera(camera),
            "size": None if size is None else tuple(size), "mode": mode, "blend": blend,
            "classification": classification, "step": step,
            "range": None if range is None else tuple(range),
            "clip_box": None if clip_box is None else tuple(clip_box),
            "clip_plane": None if clip_plane is None else tuple(clip_plane),
            "shading": shading, "light": None if light is None else tuple(light),
            "background": None if background is None else tuple(background),
        }
        try:
            pixels = self._inner.render(volume._inner, base, overrides, drawing, alpha,
                                        float(azimuth))
        except (TypeError, OverflowError) as e:  # a keyword of the wrong type or size
            raise VolsliceError(f"render(): {e}") from None
        return pixels.view(Image)

    def _volume_of(self, scene: Scene) -> Volume:
        """The scene's volume, read once for the renders of one scene after another."""
        key = (scene.volume,) + tuple(scene._inner.selection)
        if self._scene_volume is None or self._scene_volume[0] != key:
            self._scene_volume = (key, scene.load_volume())
        return self._scene_volume[1]

    def report(self) -> Dict[str, Any]:
        """The residency report, as ``volslice render --report`` writes it: the budget, what the
        ledger holds and its peak, by category, beside what gpu-allocator reserves, and the
        kept renderer's block plan. After ``close()``, the report made as it closed."""
        return json.loads(self._inner.report())

    def close(self) -> None:
        """Frees the resident blocks and closes the device (a second call does nothing)."""
        self._scene_volume = None
        self._inner.close()

    @property
    def closed(self) -> bool:
        return self._inner.closed

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return f"<volslice.Renderer {state}>"
