"""A batch spec's text read into plain values: JSON, or YAML (PyYAML) read as YAML 1.2 and JSON
read it, with one-line errors naming the key (SpecError). spec.py validates what it gives.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from ..errors import SettingsError


class SpecError(SettingsError):
    """The batch spec is malformed: the message names the key and what to write instead."""


def read_spec_text(path: Path, text: str):
    """The values of the spec file `path`, whose text is `text`: YAML for .yaml/.yml, else
    JSON; a malformed one is a SpecError naming the file."""
    if path.suffix.lower() in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise SpecError(f"{path}: YAML specs need PyYAML (pip install pyyaml), or write the "
                            "spec as JSON") from None
        try:
            data = yaml.load(text, Loader=_yaml_loader(yaml))  # noqa: S506 — a SafeLoader
            _check_aliases(data)
            _check_yaml_values(data)
        except SpecError as e:
            raise SpecError(f"{path}: {e}") from None
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark else ""
            raise SpecError(f"{path}: not valid YAML{where}: {getattr(e, 'problem', e)}") from None
    else:
        try:
            data = json.loads(text, object_pairs_hook=_no_duplicate_keys)
        except SpecError as e:
            raise SpecError(f"{path}: {e}") from None
        except json.JSONDecodeError as e:
            raise SpecError(f"{path}: not valid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    return data


def _no_duplicate_keys(pairs) -> dict:
    """A JSON object, refusing a key given twice: json (and PyYAML) keep the last silently, so
    a second "sweep" or "seed" further down replaced the first without a word."""
    data = {}
    for key, value in pairs:
        if key in data:
            raise SpecError(f"key {key!r} is given twice in one mapping (only the last would "
                            "count): keep one")
        data[key] = value
    return data


class _Base60(str):
    """A plain YAML scalar such as `1:30` or `1:30.5`: text in YAML 1.2 (how a spec is read),
    the base-60 number 90 or 90.5 in YAML 1.1. Kept as text with its line and YAML 1.1's
    number, for `_check_yaml_values`'s message."""

    line: int
    number: float


#: the plain scalars YAML 1.1 (PyYAML's resolver) reads as base-60 integers and floats
_BASE60 = re.compile(r"^[-+]?(?:[1-9][0-9_]*(?::[0-5]?[0-9])+"
                     r"|[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*)$")


def _base60_number(text: str):
    """YAML 1.1's value of a `_BASE60` scalar: 1:30 is 90, -1:30.5 is -90.5."""
    sign = -1 if text.startswith("-") else 1
    parts = text.lstrip("+-").replace("_", "").split(":")
    value = 0.0 if "." in parts[-1] else 0
    for part in parts:
        value = value * 60 + (float(part) if "." in part else int(part))
    return sign * value


#: values a YAML spec may stand for with its aliases (*name) written out: a spec is read
#: and checked as if written out (a sweep's values are compared as JSON text, each job's are
#: recorded), far beyond what any spec writes (a million jobs of a sweep list is a million)
MAX_SPEC_VALUES = 10_000_000


def _check_aliases(data) -> None:
    """YAML aliases that make the spec endless: a list or mapping inside itself (`&a [*a]`,
    "internal error: ValueError: Circular reference detected"), or one standing for more
    than MAX_SPEC_VALUES values (ten levels of `&b [*a, *a]` are 2¹⁰ copies: forty levels in
    a sweep were a batch that never started, its values being compared). Each list and
    mapping is looked into once: its size with the aliases written out is summed from its
    items' (iteratively, with no recursion to run out of)."""
    sizes: dict[int, int] = {}  # id → values it stands for, aliases written out
    open_ids: set[int] = set()  # the lists and mappings around the one being looked into
    stack = [(data, False)]

    def items(node):
        return list(node.values()) if isinstance(node, dict) else node

    while stack:
        node, closing = stack.pop()
        key = id(node)
        if closing:
            open_ids.discard(key)
            sizes[key] = 1 + sum(sizes.get(id(item), 1) for item in items(node))
            if sizes[key] > MAX_SPEC_VALUES:
                raise SpecError(f"its YAML aliases (*name) make it stand for more than "
                                f"{MAX_SPEC_VALUES:,} values (an alias of an alias of ...): "
                                "write the values out, or fewer of them")
            continue
        if key in sizes:
            continue
        open_ids.add(key)
        stack.append((node, True))
        for item in items(node):
            if isinstance(item, (dict, list)):
                if id(item) in open_ids:
                    raise SpecError("a YAML alias (*name) puts a list or mapping inside itself, "
                                    "which no spec can be: write its values out")
                if id(item) not in sizes:
                    stack.append((item, False))


def _check_yaml_values(data, where: str = "", seen: set | None = None) -> None:
    """What a YAML spec holds that a JSON one could not, refused in one line naming its key,
    anywhere but the free-text `name`:

    - a base-60 scalar: PyYAML's YAML 1.1 float resolver read `exposure: 1:30.5` as 90.5,
      silently another number than a YAML 1.2 reader (or its writer) sees, and `seed: 1:30`
      was text that failed as "must be a non-negative integer, got '1:30'", without saying
      why it is text;
    - values of explicit tags (`!!binary`, `!!set`, `!!omap`, `!!timestamp`) and keys that
      are not text: in a sweep they were "internal error: TypeError: Object of type bytes is
      not JSON serializable", a number key beside a text one "'<' not supported between
      instances of 'str' and 'int'".

    Each mapping and list is looked into once: YAML aliases share them (ten levels of
    `[*a, *a]` are 2¹⁰ paths to one list; _check_aliases has refused cycles)."""
    seen = set() if seen is None else seen
    if isinstance(data, (dict, list)):
        if id(data) in seen:
            return
        seen.add(id(data))
    if isinstance(data, dict):
        for key, value in data.items():
            if not isinstance(key, str):
                raise SpecError(f"{where or 'the spec'}: the key {key!r} is not text; a spec's "
                                "keys are names (quote it if it is one)")
            if not (where == "" and key == "name"):
                _check_yaml_values(value, f"{where}.{key}" if where else key, seen)
    elif isinstance(data, list):
        for i, value in enumerate(data):
            _check_yaml_values(value, f"{where}[{i}]", seen)
    elif isinstance(data, _Base60):
        number = repr(data.number)  # 685230, not :g's 685230 or 6.8523e+06
        raise SpecError(f"line {data.line}: {where}: {data} is read as YAML 1.2, where it is text, "
                        f"not YAML 1.1's base-60 number {number}; write {number} for that "
                        f"number, or quote it ('{data}') where text is meant")
    elif not isinstance(data, (str, int, float, type(None))):  # (bool is an int)
        raise SpecError(f"{where}: {data!r}"[:200] + f" is a YAML {type(data).__name__}, which "
                        "no spec value is (a JSON spec could not hold it either): write text, "
                        "a number, true/false, null, a list or a mapping")


def _yaml_loader(yaml):
    """PyYAML's SafeLoader, reading floats and booleans as YAML 1.2 and JSON do: PyYAML follows
    YAML 1.1, where `1e3` and `2E-4` (no dot) are strings, so `exposure: 1e3` would fail as
    "not a number" in a spec that looks right, `off` is false and `010` is eight."""
    import re

    class SpecLoader(yaml.SafeLoader):
        pass

    def mapping(loader, node, deep=False):
        # the keys written in this mapping, once each; those a merge (<<: *base) brings may
        # be overridden, as YAML says
        seen = []
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = loader.construct_object(key_node, deep=deep)
            if key in seen:
                raise SpecError(f"line {key_node.start_mark.line + 1}: key {key!r} is given "
                                "twice in one mapping (only the last would count): keep one")
            seen.append(key)
        return loader.construct_mapping(node, deep=deep)

    SpecLoader.add_constructor("tag:yaml.org,2002:map", mapping)
    # booleans as YAML 1.2 and JSON have them (true/false): YAML 1.1 also reads on/off/yes/no
    # as booleans, so `shadows: [off, grid]`, the docs' sweep written as YAML, was refused as
    # "shadows must be one of [...], got False"
    bool_tag, int_tag = "tag:yaml.org,2002:bool", "tag:yaml.org,2002:int"
    # and no timestamps (YAML 1.2 has none: `2001-12-14` is text): a date in a sweep was
    # "internal error: TypeError: Object of type date is not JSON serializable", elsewhere
    # "got datetime.date(2001, 12, 14)"
    dropped = (bool_tag, int_tag, "tag:yaml.org,2002:timestamp")
    SpecLoader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag not in dropped]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    SpecLoader.add_implicit_resolver(
        bool_tag, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
    # integers too: YAML 1.1 reads `seed: 010` as octal 8 and `seed: 1:30` as 90 (base 60),
    # silently another seed than the one written; here 010 is ten, 0o10 eight, 0x10 sixteen
    SpecLoader.add_implicit_resolver(
        int_tag, re.compile(r"^(?:[-+]?[0-9][0-9_]*|0o[0-7_]+|0x[0-9a-fA-F_]+)$"),
        list("-+0123456789"))

    def integer(loader, node):
        text = loader.construct_scalar(node).replace("_", "")
        base = {"0o": 8, "0x": 16}.get(text[:2], 10)
        return int(text[2:] if base != 10 else text, base)

    SpecLoader.add_constructor(int_tag, integer)
    # base-60 (`1:30`), ahead of SafeLoader's float resolver, which reads `1:30.5` as 90.5:
    # text here, as in YAML 1.2, and kept as a _Base60 for _check_yaml_values's line
    base60_tag = "tag:wgpu-il,2025:base60"
    for first in "-+0123456789":
        SpecLoader.yaml_implicit_resolvers.setdefault(first, []).insert(0, (base60_tag, _BASE60))

    def base60(loader, node):
        text = _Base60(loader.construct_scalar(node))
        text.line, text.number = node.start_mark.line + 1, _base60_number(text)
        return text

    SpecLoader.add_constructor(base60_tag, base60)
    SpecLoader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"""^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$""", re.X),
        list("-+0123456789."))
    # YAML 1.1 allows a float that starts with its dot only unsigned (.5): `exposure: -.5`
    # was the text '-.5', refused as not a number; YAML 1.2 and JSON-minded writers sign it
    SpecLoader.add_implicit_resolver(
        "tag:yaml.org,2002:float", re.compile(r"^[-+]\.[0-9][0-9_]*$"), list("-+"))
    return SpecLoader
