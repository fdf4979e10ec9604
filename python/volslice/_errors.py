"""volslice's exceptions. Each carries volslice's own message, naming the file and the reason."""

from typing import Optional


class VolsliceError(Exception):
    """Any error volslice reports: a bad array, scene, TF or argument, and the subclasses."""


class BudgetError(VolsliceError):
    """The device-memory budget cannot hold the scene.

    ``minimum_bytes`` is the least budget that would (from the planner: every block at its
    coarsest level plus the fixed resources), so ``Renderer(budget=e.minimum_bytes)`` renders.
    """

    def __init__(self, message: str, minimum_bytes: Optional[int] = None):
        super().__init__(message)
        self.minimum_bytes = minimum_bytes


class FormatError(VolsliceError):
    """A file or folder that cannot be read as a volume.

    ``path`` is the file, ``field`` the header field at fault where the reason names one
    (``'sizes'``, ``dim[0]``, ``ImageOrientationPatient``), else ``None``.
    """

    def __init__(self, message: str, path: Optional[str] = None, field: Optional[str] = None):
        super().__init__(message)
        self.path = path
        self.field = field


class DeviceError(VolsliceError):
    """No Vulkan device, a device that cannot do what was asked, or one that was lost."""
