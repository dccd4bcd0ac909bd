"""What the scene readers share: paths a scene file may refer to (and base64 data: URIs), texture
images as 8-bit RGBA (and decoding them from a file's bytes), unique mesh names, and the cyclic
garbage collector held off while a big file's objects are made."""

from __future__ import annotations

import base64
import binascii
import contextlib
import gc
import io
import os
import urllib.parse
from pathlib import Path

import numpy as np

from ..core.limits import ResourceLimitError, check_image_size
from ..errors import SceneError


def decode_data_uri(uri: str, where: str) -> bytes:
    header, sep, payload = uri.partition(",")
    if not sep or not header.endswith(";base64"):
        raise SceneError(f"{where} has a data: URI that is not base64-encoded; only "
                         "'data:<type>;base64,...' is supported")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError) as e:
        raise SceneError(f"{where} has a data: URI with invalid base64: {e}") from e


class NoSuchSideFile(SceneError):
    """The file a scene refers to is not there, or is no file (a folder): glTF refuses it, an
    OBJ's mtllib or map_Kd is drawn without, as OBJ viewers do (obj._obj_side_file)."""


def resolve_inside(folder: Path, uri: str, where: str) -> Path:
    """Resolve a relative URI against the scene's folder, refusing anything that leaves it: a
    scene is data, and must not make us read (and maybe upload or echo) arbitrary files."""
    parsed = urllib.parse.urlsplit(uri)
    if len(parsed.scheme) > 1:  # one letter would be a Windows drive, handled as absolute below
        raise SceneError(f"{where} has URI {uri!r} with scheme '{parsed.scheme}:'; only data: URIs "
                         "and relative paths inside the scene's folder are allowed")
    rel = urllib.parse.unquote(uri)
    if "\0" in rel:  # no file can have it: os.path raised ValueError, an internal error
        raise NoSuchSideFile(f"{where} refers to {rel!r}, a name with a NUL character; no file "
                         "has one")
    if os.path.isabs(rel) or rel.startswith(("/", "\\")) or (len(rel) > 1 and rel[1] == ":"):
        raise SceneError(f"{where} refers to the absolute path {rel!r}; refusing: external files "
                         "must be given relative to the scene's folder")
    root = folder.resolve()
    target = (root / rel).resolve()
    if not target.is_relative_to(root):
        raise SceneError(f"{where} refers to {rel!r}, which resolves outside the scene's folder "
                         f"({root}); refusing to read files outside it")
    try:
        if target.is_file():
            return target
        # a folder (or a URI of "" or ".", the scene's own folder) was said not to exist
        why = ("is a folder, not a file" if target.is_dir() else "is not a regular file"
               if target.exists() else "does not exist")
    except OSError as e:  # a name past the file system's 255 bytes (ENAMETOOLONG): no file
        why = f"cannot be read ({e.strerror or e})"
    raise NoSuchSideFile(f"{where} refers to {rel!r}, which {why} (looked for {target})")


def read_file(path: Path, where: str) -> bytes:
    """The bytes of a file a scene is or refers to; an OSError (no read permission, an I/O
    error) is a SceneError naming it: it reached the user as an internal error."""
    try:
        return path.read_bytes()
    except OSError as e:
        raise SceneError(f"{where}: cannot read {path}: {e.strerror or e}") from e


def rgba8(image) -> np.ndarray:
    """H×W×4 uint8 of a PIL image. 16-bit greyscale (PIL modes I;16*, and I for it in older
    Pillows) is rounded to 8 bits by hand: Pillow's convert("RGBA") clips it at 255 of 65535,
    so every texel above 0.4 % grey came out white."""
    if image.mode.startswith("I"):
        wide = np.clip(np.asarray(image).astype(np.int64), 0, 65535)
        grey = ((wide + 128) // 257).astype(np.uint8)
        return np.stack([grey, grey, grey, np.full_like(grey, 255)], axis=-1)
    return np.array(image.convert("RGBA"), dtype=np.uint8)


def decode_image(data: bytes, where: str) -> np.ndarray:
    """The H×W×4 uint8 texels of a PNG or JPEG file's bytes (SceneError naming `where`)."""
    from PIL import Image  # imported here: only files with images need it

    try:
        with Image.open(io.BytesIO(data)) as im:
            check_image_size(im.width, im.height, where)  # from the header, before decoding
            return rgba8(im)
    except ResourceLimitError:
        raise
    except Exception as e:  # PIL raises many types (UnidentifiedImageError, OSError, ...)
        # not PIL's text: "cannot identify image file <_io.BytesIO object at 0x...>" names
        # our buffer, not the file's image
        why = "" if isinstance(e, Image.UnidentifiedImageError) else f" ({type(e).__name__}: {e})"
        raise SceneError(f"{where} is not a decodable PNG or JPEG image{why}") from e


class NameSet(set):
    """The names unique_name has given out, with the next suffix to try for each base: a file
    of n camera (or mesh) nodes of one name tried 2, 3, ... for each, n² in all (40,000
    nodes named "C", a 1 MB glTF, took minutes to load). Names are never taken back, so every
    suffix below a base's next one is in use and the names are those of the search from 2."""

    def __init__(self):
        super().__init__()
        self.next_suffix: dict[str, int] = {}


def unique_name(base: str, used: set) -> str:
    """`base`, else `base_2`, `base_3`, ...: the first not in `used` (a NameSet remembers
    where each base's search ended)."""
    name = base
    if name in used:
        suffixes = getattr(used, "next_suffix", {})
        k = suffixes.get(base, 2)
        while (name := f"{base}_{k}") in used:
            k += 1
        suffixes[base] = k + 1
    used.add(name)
    return name


@contextlib.contextmanager
def collector_paused():
    """Hold off Python's cyclic garbage collector while a scene file is read. A reader makes
    objects by the hundred thousand (the parsed JSON, then a mesh, node and matrices for each
    of its nodes), none of them garbage, and each of the collector's full passes walks every
    one made so far: a third of the time a 50,000-node file took to read (0.35 of 1.0 s).
    Garbage with cycles that the reading leaves is collected once it is over; the collector is
    turned back on only if it was on (a caller that turned it off keeps it off)."""
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()
