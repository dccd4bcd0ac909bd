"""Limits checked before work: what a file or an option declares against the memory budget,
the GPU's limits and sane bounds on counts and durations — so that a 10 kB file cannot make
us allocate gigabytes, and a GPU limit is a one-line message instead of a validation error.

Also here: translating the GPU's and Python's resource failures (wgpu out-of-memory and
validation errors, MemoryError) into the same one-line `WgpuIlError`s.
"""

from __future__ import annotations

import math
import os
import resource

from ..errors import DeviceLimitError, WgpuIlError, WgpuIlWarning

BUDGET_ENV = "WGPU_IL_MEMORY_BUDGET_MB"
#: Frames one `animate` run may plan: 100,000 is 69 minutes at 24 fps. A file whose keys span
#: 1e9 s would otherwise plan 2.4e10 frames.
MAX_FRAMES = 100_000
#: Fallback budget when the machine's free memory cannot be read.
DEFAULT_BUDGET = 4 << 30


class ResourceLimitError(WgpuIlError):
    """A declared size, count or duration exceeds the memory budget or a sane bound."""


class MemoryPressureWarning(WgpuIlWarning):
    """A frame's settings fit this machine's memory but not what is free of it now: the frame
    may swap, or end in the OOM killer, unless memory is freed first."""


def _meminfo(key: str) -> int | None:
    """/proc/meminfo's `key` (MemAvailable, MemTotal) in bytes; None where it cannot be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


#: where this process's control groups are named, and where their files are: a container's
#: memory limit (`docker run --memory 2g`, a CI runner's) is its machine's memory, while
#: /proc/meminfo shows the host's (64 GiB host, 2 GiB container: frames of up to 32 GiB were
#: allowed without a word, then ended by the OOM killer)
PROC_CGROUP = "/proc/self/cgroup"
CGROUP_ROOT = "/sys/fs/cgroup"
#: cgroup v1's "no limit" is 2^63 rounded down to a page; anything this large is none
_NO_LIMIT = 1 << 60


def _read_int(path: str) -> int | None:
    try:
        with open(path) as f:
            text = f.read().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None  # v2's "max": no limit


def _cgroup_memory() -> tuple[int, int | None] | None:
    """(limit, usage) in bytes of the tightest memory limit over this process's cgroup and its
    parents (v2: memory.max / memory.current; v1: the memory controller's limit_in_bytes /
    usage_in_bytes); None without one, or where none can be read."""
    try:
        with open(PROC_CGROUP) as f:
            lines = f.read().splitlines()
    except OSError:
        return None
    best = None
    for line in lines:
        hierarchy, _, rest = line.partition(":")
        controllers, _, path = rest.partition(":")
        if hierarchy == "0" and controllers == "":
            folder, files = CGROUP_ROOT, ("memory.max", "memory.current")
        elif "memory" in controllers.split(","):
            folder, files = f"{CGROUP_ROOT}/memory", ("memory.limit_in_bytes", "memory.usage_in_bytes")
        else:
            continue
        parts = [q for q in path.split("/") if q]
        for depth in range(len(parts), -1, -1):  # the group itself, then each parent
            here = "/".join([folder, *parts[:depth]])
            limit = _read_int(f"{here}/{files[0]}")
            if limit is not None and 0 < limit < _NO_LIMIT and (best is None or limit < best[0]):
                best = (limit, _read_int(f"{here}/{files[1]}"))
    return best


def _available_memory() -> int | None:
    """What is free now: MemAvailable, or less under a cgroup's limit (its limit − its usage)."""
    available, group = _meminfo("MemAvailable"), _cgroup_memory()
    if group is not None and group[1] is not None:
        free = max(group[0] - group[1], 0)
        available = free if available is None else min(available, free)
    return available


def _total_memory() -> int | None:
    """This machine's memory: MemTotal, or a cgroup's limit where that is smaller."""
    total, group = _meminfo("MemTotal"), _cgroup_memory()
    if group is not None:
        total = group[0] if total is None else min(total, group[0])
    return total


def _budget_from_env() -> int | None:
    """$WGPU_IL_MEMORY_BUDGET_MB in bytes, None when unset."""
    env = os.environ.get(BUDGET_ENV, "").strip()
    if not env:
        return None
    try:
        budget = float(env)
    except ValueError:
        budget = math.nan
    if not 0 < budget < math.inf:  # 0 or -1 was clamped to 1 MiB without a word; NaN, inf
        raise WgpuIlError(f"{BUDGET_ENV}={env!r} is not a positive number of MiB")
    return max(int(budget * (1 << 20)), 1 << 20)


def _half_of(memory: int | None) -> int:
    """Half the smaller of `memory` and this process's address-space limit (DEFAULT_BUDGET when
    neither is known)."""
    candidates = [m for m in (memory,) if m]
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
        candidates.append(soft)
    return (min(candidates) // 2) if candidates else DEFAULT_BUDGET


def memory_budget() -> int:
    """Bytes one allocation from declared input may take: $WGPU_IL_MEMORY_BUDGET_MB, else half of
    the smaller of the memory available now and this process's address-space limit."""
    env = _budget_from_env()
    return env if env is not None else _half_of(_available_memory())


def settings_memory_budget() -> int:
    """Bytes a frame's settings may estimate: $WGPU_IL_MEMORY_BUDGET_MB, else half of the
    smaller of this machine's total memory and the address-space limit. Of the total, not of
    what is available now (memory_budget): settings are the user's choice, fixed for the whole
    session, and a Renderer's resize() was refused, or a command line that ran a minute ago,
    under a moment's memory pressure (check_render_memory warns of that instead)."""
    env = _budget_from_env()
    return env if env is not None else _half_of(_total_memory())


def mib(n: int) -> str:
    return f"{n / (1 << 20):,.1f} MiB" if n < (1 << 40) else f"{n / (1 << 40):,.3g} TiB"


def check_allocation(nbytes: int, what: str, fix: str = "", budget: int | None = None) -> None:
    """Refuse to allocate `nbytes` for `what` beyond the memory budget (`budget`: that one)."""
    budget = memory_budget() if budget is None else budget
    if nbytes > budget:
        hint = f"; {fix}" if fix else ""
        raise ResourceLimitError(f"{what} needs {mib(nbytes)}, beyond the memory budget of "
                                 f"{mib(budget)} (set {BUDGET_ENV} to change it){hint}")


def check_frame_plan(frames: int, fps: float, what: str) -> None:
    """Refuse a sequence longer than MAX_FRAMES before planning it."""
    if frames > MAX_FRAMES:
        raise ResourceLimitError(
            f"{what} would be {frames:,} frames at {fps:g} fps, more than the limit of "
            f"{MAX_FRAMES:,}; pass --frames N (or a lower --fps, a later --start)")


def check_gif_memory(frames: int, width: int, height: int) -> None:
    """A GIF keeps every frame in memory until it is encoded (pillow): bound that first."""
    check_allocation(frames * width * height * 4 * 2, f"a GIF of {frames} frames at "
                     f"{width}×{height} (frames held in memory)",
                     "write an .mp4 or numbered frames (frames/%04d.png) instead")


def check_declared_elements(count: int, ncomp: int, itemsize: int, source_bytes: int,
                            what: str) -> None:
    """An accessor without a bufferView is all zeros of the size it *declares*: bound that by
    the file's real size (a 10 kB file asking for 6 GB of zeros is hostile or broken) and the
    memory budget, before allocating."""
    nbytes = count * ncomp * itemsize
    allowed = max(64 << 20, 1000 * source_bytes)
    if nbytes > allowed:
        raise ResourceLimitError(
            f"{what} declares {count:,} elements without data ({mib(nbytes)} of zeros) in a "
            f"file of {source_bytes:,} bytes; refusing (limit {mib(allowed)})")
    check_allocation(nbytes, what)


def check_image_size(width: int, height: int, what: str) -> None:
    """A texture's decoded size, from its header, before decoding it (a small PNG can decode
    to gigabytes)."""
    if width * height > 1 << 28:  # 16384²: the largest texture any WebGPU device offers
        raise ResourceLimitError(f"{what} is {width}×{height} pixels, beyond 16384² ; scale "
                                 "the image down")
    check_allocation(width * height * 4 * 2, f"{what} ({width}×{height} pixels, decoded)")


#: Host and GPU bytes per image pixel and per RSM texel, all buffers of a frame together
#: (G-buffer 64 B, direct/IL/composite targets, readback): an upper estimate for the budget.
#: The RSM's texel: 96 B, plus the 24 of its packed raster targets (passes/rsm.py).
BYTES_PER_PIXEL = 192
BYTES_PER_RSM_TEXEL = 120


def check_render_memory(width: int, height: int, rsm_size: int,
                        shadow_map_size: int | None = None,
                        fix: str = "lower --width/--height, --rsm-size or --shadow-map-size") -> None:
    """The frame's buffers against the memory budget, before creating them (lavapipe's GPU
    memory is the host's: an oversized frame ends in the OOM killer, not an error). The GPU's
    texture limit is checked first: it is the more specific message. `shadow_map_size`: the
    direct light's S×S depth map (4 B a texel) when set; its default (≤ 2048²) is small.
    `fix`: what the message tells to lower (the command line's options, or the Renderer's
    settings). One rule for the command line, Renderer(), configure() and resize(): refused
    beyond settings_memory_budget (the machine's total memory, or $WGPU_IL_MEMORY_BUDGET_MB);
    beyond what is available now (and no budget set), a MemoryPressureWarning."""
    from ..gpu.device import get_gpu

    gpu = get_gpu()
    gpu.check_texture_size(width, height, "image size")
    gpu.check_texture_size(rsm_size, rsm_size, "RSM size")
    shadow_map = 0
    if shadow_map_size is not None:
        gpu.check_texture_size(shadow_map_size, shadow_map_size, "shadow map size")
        shadow_map = shadow_map_size * shadow_map_size * 4
    nbytes = width * height * BYTES_PER_PIXEL + rsm_size * rsm_size * BYTES_PER_RSM_TEXEL + shadow_map
    what = (f"a {width}×{height} frame with a {rsm_size}² RSM"
            + (f" and a {shadow_map_size}² shadow map" if shadow_map else ""))
    check_chosen_memory(nbytes, what, fix, "render a smaller frame or RSM")


def check_chosen_memory(nbytes: int, what: str, fix: str, smaller: str) -> None:
    """What the user chose (a frame's settings, a scene on the GPU) against the machine:
    refused beyond settings_memory_budget, a MemoryPressureWarning beyond what is available
    now (unless $WGPU_IL_MEMORY_BUDGET_MB sets the budget). `smaller`: the warning's other
    remedy, in the same words whatever `fix` names (the command line checks its options, then
    the Renderer its settings: said once, core.messages.cli_session)."""
    check_allocation(nbytes, what, fix, settings_memory_budget())
    available = _available_memory() if _budget_from_env() is None else None
    if available is not None and nbytes > available:
        from .messages import warn

        warn(f"{what} needs up to {mib(nbytes)}, more than the {mib(available)} of memory "
             f"available now: it may swap or be ended by the OOM killer (free memory first, or "
             f"{smaller})", MemoryPressureWarning, once_as=f"memory pressure: {what}")


# ----------------------------------------------------------------------------- GPU


def check_scene_for_gpu(scene, gpu) -> None:
    """The scene's textures and geometry against the GPU's limits and the memory budget."""
    top = gpu.limit("max-texture-dimension-2d")
    for m in scene.materials:
        # the emissive texture is uploaded only when the material emits (GpuScene._material)
        uploaded = (("texture", m.texture),
                    ("emissive texture", m.emissive_texture if m.emits else None))
        for what, texture in uploaded:
            if texture is None:
                continue
            h, w = texture.shape[:2]
            if w > top or h > top:
                raise DeviceLimitError(
                    f"material {m.name!r}: its {what} is {w}×{h}, beyond this GPU's texture "
                    f"limit of {top}×{top} ({gpu.name}); scale the image down")
    vertices = sum(len(m.positions) for m in scene.meshes)
    triangles = scene.triangle_count
    # World positions, normals, uvs (32 B) per vertex; indices (12 B) per triangle; the
    # shadow structures hold about as much again.
    nbytes = vertices * 32 + triangles * 12
    largest = max(gpu.limits.get("max-buffer-size", 1 << 62),
                  0) if isinstance(gpu.limits, dict) else 1 << 62
    if vertices * 16 > largest or triangles * 12 > largest:
        raise DeviceLimitError(
            f"scene {scene.name!r}: {vertices:,} vertices / {triangles:,} triangles exceed this "
            f"GPU's largest buffer ({mib(largest)}, {gpu.name})")
    # what the scene holds is in memory already: refused beyond the machine, not a moment's
    # pressure (then a warning), as a frame's settings are
    check_chosen_memory(2 * nbytes, f"scene {scene.name!r} ({triangles:,} triangles) on the GPU",
                        "", "decimate it")


def gpu_error(exc: BaseException) -> WgpuIlError | None:
    """A one-line WgpuIlError for a wgpu or memory failure, or None for anything else."""
    import sys

    from .messages import one_line

    wgpu = sys.modules.get("wgpu")  # not imported: no GPU error is possible yet
    if wgpu is not None and isinstance(exc, getattr(wgpu, "GPUError", ())):
        pass  # GPUOutOfMemoryError is also a MemoryError: the GPU's message says more
    elif isinstance(exc, MemoryError):
        return ResourceLimitError("out of memory: the scene or image is too large for this "
                                  "machine; try a smaller --width/--height or --rsm-size")
    if wgpu is None:
        return None

    text = one_line(exc)
    if len(text) > 300:
        text = text[:300] + "…"
    if isinstance(exc, getattr(wgpu, "GPUOutOfMemoryError", ())):
        return DeviceLimitError(f"the GPU ran out of memory: {text}; try a smaller image, RSM "
                                "or shadow structure")
    if isinstance(exc, getattr(wgpu, "GPUValidationError", ())):
        low = text.lower()
        if "out of memory" in low or "outofmemory" in low:
            return DeviceLimitError(f"the GPU ran out of memory: {text}")
        return DeviceLimitError(f"the GPU refused the work (a device limit?): {text}")
    if isinstance(exc, getattr(wgpu, "GPUError", ())):
        return DeviceLimitError(f"GPU error: {text}")
    return None
