"""Loads WGSL sources from the top-level `wgsl/` folder (shipped in the wheel as
`wgpu_il.wgsl`). A line `#include "common/x.wgsl"` pastes that file (once per shader);
`#include <layouts>` pastes the struct declarations generated from `layouts.py`."""

from __future__ import annotations

import functools
import importlib.resources
import re
from pathlib import Path

from . import layouts

_INCLUDE = re.compile(r'^\s*#include\s+(?:"([^"]+)"|<(\w+)>)\s*$', re.M)


def _root():
    source_tree = Path(__file__).resolve().parent.parent / "wgsl"
    if source_tree.is_dir():  # running from a checkout
        return source_tree
    return importlib.resources.files("wgpu_il.wgsl")


def read(name: str) -> str:
    return (_root() / name).read_text(encoding="utf-8")


@functools.cache
def load(name: str) -> str:
    """The complete source of `wgsl/<name>` with includes resolved."""
    seen: set[str] = set()

    def expand(text: str) -> str:
        def repl(m):
            key = m.group(1) or f"<{m.group(2)}>"
            if key in seen:
                return ""
            seen.add(key)
            if m.group(2):
                if m.group(2) != "layouts":
                    raise KeyError(f"unknown generated include <{m.group(2)}>")
                return layouts.wgsl_declarations()
            return expand(read(m.group(1)))

        return _INCLUDE.sub(repl, text)

    return expand(read(name))
