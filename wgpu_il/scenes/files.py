"""What the scene readers share: paths a scene file may refer to, and unique mesh names."""

from __future__ import annotations

import os
import urllib.parse
from pathlib import Path

from ..errors import SceneError


def resolve_inside(folder: Path, uri: str, where: str) -> Path:
    """Resolve a relative URI against the scene's folder, refusing anything that leaves it: a
    scene is data, and must not make us read (and maybe upload or echo) arbitrary files."""
    parsed = urllib.parse.urlsplit(uri)
    if len(parsed.scheme) > 1:  # one letter would be a Windows drive, handled as absolute below
        raise SceneError(f"{where} has URI {uri!r} with scheme '{parsed.scheme}:'; only data: URIs "
                         "and relative paths inside the scene's folder are allowed")
    rel = urllib.parse.unquote(uri)
    if os.path.isabs(rel) or rel.startswith(("/", "\\")) or (len(rel) > 1 and rel[1] == ":"):
        raise SceneError(f"{where} refers to the absolute path {rel!r}; refusing: external files "
                         "must be given relative to the scene's folder")
    root = folder.resolve()
    target = (root / rel).resolve()
    if not target.is_relative_to(root):
        raise SceneError(f"{where} refers to {rel!r}, which resolves outside the scene's folder "
                         f"({root}); refusing to read files outside it")
    if not target.is_file():
        raise SceneError(f"{where} refers to {rel!r}, which does not exist (looked for {target})")
    return target


def unique_name(base: str, used: set) -> str:
    name, k = base, 2
    while name in used:
        name, k = f"{base}_{k}", k + 1
    used.add(name)
    return name
