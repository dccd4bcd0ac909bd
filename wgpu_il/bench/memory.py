"""GPU memory of a Renderer: the bytes of every wgpu buffer and texture reachable from it."""

from __future__ import annotations

#: bytes per texel of texture formats, for the memory count
TEXEL_BYTES = {
    "r8unorm": 1, "r8snorm": 1, "r8uint": 1, "r8sint": 1, "stencil8": 1,
    "r16uint": 2, "r16sint": 2, "r16float": 2, "rg8unorm": 2, "rg8snorm": 2, "rg8uint": 2,
    "rg8sint": 2, "depth16unorm": 2,
    "r32uint": 4, "r32sint": 4, "r32float": 4, "rg16uint": 4, "rg16sint": 4, "rg16float": 4,
    "rgba8unorm": 4, "rgba8unorm-srgb": 4, "rgba8snorm": 4, "rgba8uint": 4, "rgba8sint": 4,
    "bgra8unorm": 4, "bgra8unorm-srgb": 4, "rgb10a2unorm": 4, "rgb10a2uint": 4,
    "rg11b10ufloat": 4, "rgb9e5ufloat": 4, "depth24plus": 4, "depth24plus-stencil8": 4,
    "depth32float": 4, "depth32float-stencil8": 8,
    "rg32uint": 8, "rg32sint": 8, "rg32float": 8, "rgba16uint": 8, "rgba16sint": 8,
    "rgba16float": 8,
    "rgba32uint": 16, "rgba32sint": 16, "rgba32float": 16,
}
MEMORY_METHOD = ("sum over the wgpu buffers (size) and textures (w×h×layers×texel bytes×samples, "
                 "all mips) reachable from the Renderer, after each timed frame; peak over frames")

def texture_bytes(tex) -> int | None:
    w, h, layers = (tuple(tex.size) + (1, 1))[:3]
    texel = TEXEL_BYTES.get(str(tex.format))
    if texel is None:
        return None
    total = 0
    for level in range(int(getattr(tex, "mip_level_count", 1) or 1)):
        lw, lh = max(w >> level, 1), max(h >> level, 1)
        ll = layers if str(getattr(tex, "dimension", "2d")) != "3d" else max(layers >> level, 1)
        total += lw * lh * ll * texel
    return total * int(getattr(tex, "sample_count", 1) or 1)


def renderer_gpu_memory(renderer) -> dict:
    """Bytes of the wgpu buffers and textures reachable from `renderer` (see MEMORY_METHOD)."""
    import wgpu

    seen: set[int] = set()
    buffers: dict[int, object] = {}
    textures: dict[int, object] = {}
    stack = [renderer]
    while stack:
        obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        if isinstance(obj, wgpu.GPUBuffer):
            buffers[id(obj)] = obj
        elif isinstance(obj, wgpu.GPUTexture):
            textures[id(obj)] = obj
        elif isinstance(obj, dict):
            stack.extend(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        elif type(obj).__module__.startswith("wgpu_il"):
            if hasattr(obj, "__dict__"):
                stack.extend(vars(obj).values())
            for slot in getattr(type(obj), "__slots__", ()):
                if hasattr(obj, slot):
                    stack.append(getattr(obj, slot))
    buffer_bytes = sum(int(b.size) for b in buffers.values())
    texture_total, unknown = 0, set()
    for t in textures.values():
        n = texture_bytes(t)
        if n is None:
            unknown.add(str(t.format))
            n = int(getattr(t, "_nbytes", 0) or 0)  # wgpu-py's own estimate
        texture_total += n
    out = {"total_bytes": buffer_bytes + texture_total, "textures_bytes": texture_total,
           "buffers_bytes": buffer_bytes, "textures": len(textures), "buffers": len(buffers)}
    if unknown:
        out["unknown_formats"] = sorted(unknown)
    return out


def wgpu_resource_mem() -> int | None:
    """wgpu-py's process-wide count of live buffer and texture bytes, if it reports one."""
    try:
        import wgpu

        total = wgpu.diagnostics.object_counts.get_dict().get("total", {})
        value = total.get("resource_mem")
        return int(value) if value is not None else None
    except Exception:  # diagnostics are best-effort: never fail a benchmark over them
        return None
