"""Loads WGSL sources from the top-level `wgsl/` folder (shipped in the wheel as
`wgpu_il.wgsl`). A line `#include "common/x.wgsl"` pastes that file (once per shader). Generated
includes: `#include <layouts>` pastes the structs and constants generated from `gpu/layouts.py`,
`#include <bindings>` the pipeline's `var` declarations (from its `gpu.bindings.Group`s), and any
other `#include <name>` the file given for `name` when the pipeline is made (the blocked-IL pass
includes `<structure>`: the chosen shadow structure's trace). A missing one is an error."""

from __future__ import annotations

import functools
import importlib.resources
import re
from pathlib import Path

from . import layouts

_INCLUDE = re.compile(r'^\s*#include\s+(?:"([^"]+)"|<(\w+)>)\s*$', re.M)


def _root():
    source_tree = Path(__file__).resolve().parents[2] / "wgsl"  # gpu/ → wgpu_il/ → the checkout
    if source_tree.is_dir():  # running from a checkout
        return source_tree
    return importlib.resources.files("wgpu_il.wgsl")


def read(name) -> str:
    """`wgsl/<name>`, or the file itself for an absolute path (shaders outside the package,
    e.g. a shadow structure added by an example)."""
    path = Path(name)
    if path.is_absolute():
        return path.read_text(encoding="utf-8")
    return (_root() / str(name)).read_text(encoding="utf-8")


def load(name, bindings: str | None = None, **includes) -> str:
    """The complete source of `wgsl/<name>` with includes resolved. `bindings`: the text of
    `#include <bindings>`; `includes`: generated include name → WGSL file."""
    return _load(str(name), bindings, tuple(sorted((k, str(v)) for k, v in includes.items())))


def clear_cache() -> None:
    """Forget the sources loaded so far: `#include <layouts>` declares other structs now (a
    light kind was registered or unregistered: lights.kinds.register_light_kind)."""
    _load.cache_clear()


@functools.cache
def _load(name: str, bindings: str | None, includes: tuple) -> str:
    files = dict(includes)
    seen: set[str] = set()

    def expand(text: str) -> str:
        def repl(m):
            key = m.group(1) or f"<{m.group(2)}>"
            generated = m.group(2)
            if generated in files:
                key = files[generated]
            if key in seen:
                return ""
            seen.add(key)
            if generated == "layouts":
                return layouts.wgsl_declarations()
            if generated == "bindings":
                if bindings is None:
                    raise KeyError(f"{name} includes <bindings> but its pipeline declared none")
                return "// Generated from the pass's binding declarations (wgpu_il/gpu/bindings.py).\n" + bindings
            if generated is not None:
                if generated not in files:
                    raise KeyError(f"{name}: no file given for generated include <{generated}>")
                return expand(read(files[generated]))
            return expand(read(m.group(1)))

        return _INCLUDE.sub(repl, text)

    return expand(read(name))
