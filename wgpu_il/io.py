"""Writing images and buffers: the extension picks the format, and files are written whole or
not at all (a temporary file in the target folder, then an atomic rename)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import SettingsError, WgpuIlError

FORMATS = (".png", ".exr", ".npy")


@contextlib.contextmanager
def atomic_path(path: Path):
    """Yields a temporary path beside `path`; on success renames it into place."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WgpuIlError(f"cannot write {path}: folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=folder)
    except OSError as e:
        raise WgpuIlError(f"cannot write {path}: {e.strerror}") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except OSError as e:
        raise WgpuIlError(f"cannot write {path}: {e.strerror or e}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def check_output_path(path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise SettingsError(f"output {path}: unknown extension {path.suffix!r}; use one of "
                            f"{', '.join(FORMATS)} (.png is sRGB 8-bit, .exr/.npy linear float32)")
    if path.is_dir():
        raise WgpuIlError(f"cannot write {path}: it is a directory")
    return path


def write_exr(path: Path, array: np.ndarray):
    import OpenEXR

    a = np.ascontiguousarray(array, np.float32)
    if a.ndim == 2:
        a = a[..., None]
    names = "RGBA"[: a.shape[2]] if a.shape[2] in (3, 4) else None
    channels = ({c: a[..., i].copy() for i, c in enumerate(names)} if names
                else {"Y": a[..., 0].copy()})
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))


def save(path, array: np.ndarray):
    """Write `array` to `path`: uint8 H×W×3/4 → PNG; float arrays → EXR or NPY as given."""
    path = check_output_path(path)
    suffix = path.suffix.lower()
    if suffix == ".png" and array.dtype != np.uint8:
        raise SettingsError(f"{path}: PNG holds 8-bit display images; use .exr or .npy for float data")
    with atomic_path(path) as tmp:
        if suffix == ".png":
            import imageio.v3 as iio

            iio.imwrite(tmp, array, extension=".png")
        elif suffix == ".exr":
            write_exr(tmp, np.asarray(array, np.float32))
        else:
            with open(tmp, "wb") as f:
                np.save(f, array)
    return path
