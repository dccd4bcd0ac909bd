"""gpu/cffi_types.py: cffi's type cache prefilled with the struct pointer and array types
wgpu-py asks for, each the very type object cffi's own parse of that string gives."""

import cffi
import pytest

from wgpu_il.gpu.cffi_types import prefill, typedef_types

SMALL_HEADER = """
typedef struct S { int a; float b; } S;
typedef struct Node { struct Node * next; } Node;
typedef const struct C { int x; } C;
typedef struct HImpl * H;
typedef struct Opaque Opaque;
typedef enum E { E_A = 0, E_B = 1 } E;
typedef uint32_t Flags;
typedef void (*Callback)(S const * s, void * user);
"""


def test_prefilled_types_are_cffis_own_parse():
    """Every prefilled type is identical to what ffi.typeof parses from the same string (cffi
    caches the built type per model type: a different model, a different object), and ffi.new
    makes it; a function-pointer typedef gets no "T *", an opaque struct no "T[]" (cffi's
    parse refuses it, and still does)."""
    ffi = cffi.FFI()
    ffi.cdef(SMALL_HEADER)
    types = typedef_types(ffi)
    assert set(types) == {"S *", "Node *", "C *", "S[]", "Node[]", "C[]", "H[]", "E[]",
                          "Flags[]", "Callback[]", "Opaque *"}
    for cdecl, btype in types.items():
        assert ffi.typeof(cdecl) is btype, cdecl  # parsed: nothing was prefilled yet
    assert ffi.sizeof(ffi.new("S *")[0]) == 8 and len(ffi.new("E[]", 3)) == 3
    fresh = cffi.FFI()
    fresh.cdef(SMALL_HEADER)
    assert prefill(fresh) == len(types) and prefill(fresh) == 0  # kept, not added twice
    with pytest.raises(ValueError, match="unknown size"):
        fresh.typeof("Opaque[]")
    assert fresh.new("C *").x == 0 and fresh.typeof("H[]").item is fresh.typeof("H")


def test_wgpu_types_are_prefilled_and_match_the_parse(gpu):
    """get_gpu() prefilled wgpu-native's cffi cache with every WGPU struct pointer and array
    type, and those the renderer uses are what cffi parses."""
    from wgpu.backends.wgpu_native._api import ffi

    types = typedef_types(ffi, "WGPU")
    assert len(types) > 150 and "WGPUBufferDescriptor *" in types
    missing = [c for c in types if c not in ffi._parsed_types]
    assert missing == [], missing[:10]
    with ffi._lock:
        for cdecl in ("WGPUBufferDescriptor *", "WGPUBindGroupEntry[]", "WGPUTextureFormat[]",
                      "WGPUBindGroupLayout[]"):
            assert ffi._get_cached_btype(ffi._parser.parse_type(cdecl)) is types[cdecl], cdecl
