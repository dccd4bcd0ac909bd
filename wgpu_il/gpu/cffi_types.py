"""Prefill cffi's type cache with wgpu-native's struct pointer and array types, before wgpu-py
asks for them.

wgpu-py makes every C struct it passes with `ffi.new("WGPUSomething *")`, and arrays of structs,
handles and enums with `ffi.new("WGPUSomething[]", n)`. cffi turns each new type string into a
type by running pycparser over it, and to parse it at all it first re-parses a `typedef int
NAME;` line for every one of the header's ~440 typedefs: 30-60 ms a type. A process's first
device and small frame asked for 84 types, 70 of them these: 2-5 s of a `wgpu-il render` start
on a 2-core lavapipe host (measured: 4.5-5.4 -> 2.8-3.1 s wall), more than the rest of it, and
paid again by every worker, viewer and CLI subprocess the tests start.

The header's typedefs are already parsed (`ffi.cdef`, at wgpu's import). For a struct typedef
`T`, cffi's own parse of "T *" is `model.PointerType` of T's declared type with its qualifiers
(cparser.Parser._get_type_and_quals' typedef branch, then _get_type_pointer without a
declarator name), and of "T[]" `model.ArrayType(T's type, None)`; cffi builds one type object
per model type, so building these models here gives the very objects its parse would
(tests/test_cffi_types.py checks that against cffi's parse). This reads cffi internals
(`_parser._declarations`, `_parsed_types`, `_get_cached_btype`, `_lock`; cffi 2.1.1 here): a
cffi without them gets nothing prefilled, and wgpu-py parses as before.
"""

from __future__ import annotations


def typedef_types(ffi, prefix: str = "") -> dict:
    """{"T *": cffi type} for every struct typedef T of `ffi`'s cdefs whose name starts with
    `prefix`, and {"T[]": cffi type} for every such typedef (the arrays wgpu-py passes: of
    structs, handles, enums), each as cffi's parse of that string would give it."""
    from cffi import model

    found = {}
    with ffi._lock:  # _get_cached_btype asserts it is held
        for key, (tp, quals) in list(ffi._parser._declarations.items()):
            name = key[len("typedef "):]
            if not key.startswith("typedef ") or not name.startswith(prefix):
                continue
            models = {name + "[]": model.ArrayType(tp, None)}  # the array branch, no length
            if isinstance(tp, model.StructType):
                models[name + " *"] = model.PointerType(tp, quals)
            for cdecl, m in models.items():
                try:
                    found[cdecl] = ffi._get_cached_btype(m)
                except Exception:  # e.g. an array of an opaque struct: cffi's parse says so
                    pass
    return found


def prefill(ffi, prefix: str = "") -> int:
    """Put `typedef_types(ffi, prefix)` in ffi's cache of parsed types (keeping what is there
    already); the number added, 0 where this cffi's internals differ."""
    try:
        types = typedef_types(ffi, prefix)
        cache = ffi._parsed_types
    except (AttributeError, TypeError, ValueError, ImportError):
        return 0
    added = 0
    for cdecl, btype in types.items():
        if cdecl not in cache:
            cache[cdecl] = (btype, False)  # (type, really_a_function_type), as _typeof_locked
            added += 1
    return added


def prefill_wgpu() -> int:
    """prefill() wgpu-native's ffi (wgpu-py's wgpu_native backend), if that is the backend."""
    try:
        from wgpu.backends.wgpu_native._api import ffi
    except ImportError:
        return 0
    return prefill(ffi, "WGPU")
