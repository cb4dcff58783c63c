"""Import Open3D, loading a bundled libusb-1.0 first where the system lacks it.

Open3D's wheel links against the system library ``libusb-1.0``; minimal machines (CI
containers) do not have it. The ``libusb-package`` wheel ships a copy, which we load into the
process before importing open3d so that the dynamic linker finds it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from types import ModuleType


def import_open3d() -> ModuleType:
    """Return the ``open3d`` module, loading a bundled libusb-1.0 first if the system lacks it."""
    global _preloaded
    if not _preloaded and ctypes.util.find_library("usb-1.0") is None:
        try:
            import libusb_package
        except ImportError as exc:
            raise ImportError(
                "open3d needs the system library libusb-1.0; install it "
                "(apt-get install libusb-1.0-0) or `pip install libusb-package`"
            ) from exc
        ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
    _preloaded = True
    import open3d

    return open3d


_preloaded = False
