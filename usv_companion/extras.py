"""Optional dependencies, installed as extras: OpenCV (`[camera]`: the camera tracker, the
SITL's overhead camera) and matplotlib (`[plot]`: figures); `[all]` installs both. The default
install (the daemon, the SITL, the offline simulator) needs neither and never imports them."""

from __future__ import annotations

import importlib

EXTRAS = {"cv2": ("camera", "opencv-python-headless"), "matplotlib": ("plot", "matplotlib")}


class MissingExtra(ImportError):
    """An optional dependency is needed and not installed; the message names the extra."""


def require(module: str, what: str):
    """Import `module` (cv2 or matplotlib) for `what`, or raise MissingExtra naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        extra, package = EXTRAS[module.split(".")[0]]
        raise MissingExtra(
            f"{what} needs {package}, which is not installed: "
            f"pip install 'usv-companion[{extra}]' (or '[all]')") from exc
