"""Type stubs of the native module; the documented API is `volslice` (python/volslice)."""

from typing import Any, Dict, List, Optional, Tuple

import numpy as np

__version__: str

def validation_message_count() -> int: ...
def encode_png(pixels: bytes, width: int, height: int, channels: int) -> bytes: ...
def tf_presets() -> List[str]: ...

class _Volume:
    @staticmethod
    def from_array(array: np.ndarray, kind: str, spacing: Tuple[float, float, float],
                   channels: bool, label: str) -> "_Volume": ...
    @staticmethod
    def load(path: str, series: Optional[str] = ..., time: Optional[int] = ...,
             level: Optional[int] = ..., channel: Optional[int] = ...,
             orientation: str = ...) -> "_Volume": ...
    dims: Tuple[int, int, int]
    spacing: Tuple[float, float, float]
    range: Tuple[float, float]
    channels: int
    path: Optional[str]
    kind: str
    shares_array: bool
    data_address: int
    time_points: Optional[Tuple[int, int]]
    provenance: Dict[str, Any]
    def voxels(self) -> np.ndarray: ...

class _Scene:
    def __init__(self) -> None: ...
    @staticmethod
    def from_file(path: str) -> "_Scene": ...
    @staticmethod
    def from_text(text: str, base: str) -> "_Scene": ...
    def to_json(self) -> str: ...
    volume: Optional[str]
    selection: Tuple[Optional[str], Optional[int], Optional[int], Optional[int], str]
    budget: Optional[int]

class _Renderer:
    def __init__(self, budget: Any, device: Optional[str] = ...) -> None: ...
    def render(self, volume: _Volume, scene: _Scene, overrides: Dict[str, Any],
               drawing: Optional[str] = ..., alpha: bool = ..., azimuth: float = ...) -> np.ndarray: ...
    def report(self) -> str: ...
    def close(self) -> None: ...
    closed: bool
