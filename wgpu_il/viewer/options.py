"""The Viewer's own keyword options checked before anything is made (audit 11): size=(32,)
ended in an IndexError, size="ab" in int()'s ValueError, renderer="x" in "'str' object has no
attribute 'gpu'", screenshot_dir=123 in pathlib's TypeError, and frames_in_flight=0 was taken
as 1 without a word. Out of app.py, which is at its length cap."""

from __future__ import annotations

import numbers
import os
from pathlib import Path

from ..errors import WgpuIlError


def _count(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 1


def check_viewer_options(size, renderer, screenshot_dir, frames_in_flight) -> tuple:
    """(size as two ints, screenshot_dir as a Path), or a WgpuIlError naming the option."""
    from ..renderer import Renderer

    if not (isinstance(size, (tuple, list)) and len(size) == 2 and all(map(_count, size))):
        raise WgpuIlError(f"size must be (width, height) in whole pixels ≥ 1, got {size!r}")
    if renderer is not None and not isinstance(renderer, Renderer):
        raise WgpuIlError(f"renderer must be a wgpu_il.Renderer (or None: a new one), got "
                          f"{type(renderer).__name__}")
    if not isinstance(screenshot_dir, (str, os.PathLike)):
        raise WgpuIlError(f"screenshot_dir must be a folder's path, got {screenshot_dir!r}")
    if frames_in_flight != "auto" and not _count(frames_in_flight):
        raise WgpuIlError(f"frames_in_flight must be 'auto' or an integer ≥ 1, got "
                          f"{frames_in_flight!r}")
    return (int(size[0]), int(size[1])), Path(screenshot_dir)
