"""The process environment, prepared before wgpu loads.

Mesa's Vulkan drivers (lavapipe included) print ``error: XDG_RUNTIME_DIR is invalid or not
set`` (four times per run) when that variable is missing or names no usable folder. We set a
private, empty runtime folder for this process when there is none; it is removed at exit.
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import tempfile

RUNTIME_ENV = "XDG_RUNTIME_DIR"
_prepared = False


def _usable_runtime_dir(path: str) -> bool:
    try:
        st = os.stat(path)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and os.access(path, os.W_OK | os.X_OK)


def ensure_runtime_dir() -> str | None:
    """Set $XDG_RUNTIME_DIR to a private 0700 folder if it is unset or unusable; returns the
    folder made (None if the existing one was kept)."""
    current = os.environ.get(RUNTIME_ENV, "")
    if current and _usable_runtime_dir(current):
        return None
    try:
        folder = tempfile.mkdtemp(prefix="wgpu-il-runtime-")
    except OSError:
        return None
    os.chmod(folder, 0o700)
    os.environ[RUNTIME_ENV] = folder
    atexit.register(shutil.rmtree, folder, True)
    return folder


def prepare_environment() -> None:
    """Everything the process needs before the GPU library loads (idempotent)."""
    global _prepared
    if not _prepared:
        ensure_runtime_dir()
        _prepared = True
