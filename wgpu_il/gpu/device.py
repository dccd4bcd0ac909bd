"""GPU device setup, in one place.

We ask for a Vulkan adapter explicitly: lavapipe's OpenGL adapter lacks features we need, and
Vulkan is what both lavapipe (CI) and real GPUs offer. `WGPU_IL_ADAPTER=<substring>` picks an
adapter by name (case-insensitive); `WGPU_IL_ADAPTER_INDEX=<i>` picks the i-th of the matching
adapters (GPUs before CPU rasterisers, else in Vulkan's order): several identical GPUs share one
name, so a process per GPU (wgpu_il.batch) needs the index. `WGPU_IL_BACKEND=opengl` (or `any`)
allows wgpu's OpenGL/GLES backend: its device is probed for what the passes need
(gpu/backend_probe.py): anything it lacks is refused with one line naming each missing capability.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

from ..errors import DeviceLimitError

ADAPTER_ENV = "WGPU_IL_ADAPTER"
ADAPTER_INDEX_ENV = "WGPU_IL_ADAPTER_INDEX"
BACKEND_ENV = "WGPU_IL_BACKEND"
#: WGPU_IL_BACKEND's values: an adapter's backend_type (lowercased), or any
BACKENDS = ("vulkan", "opengl", "opengles", "metal", "d3d12", "d3d11", "any")

#: Features used when the adapter has them. Timestamps give per-pass GPU times; without them
#: Frame.timings is empty. Timestamps inside passes let a frame's compute passes share one
#: (frame/encoder.py). float32-filterable lets the viewer sample rgba32float debug views.
OPTIONAL_FEATURES = ("timestamp-query", "timestamp-query-inside-passes", "float32-filterable")

#: Limits we take at the adapter's maximum rather than WebGPU's defaults: the G-buffer and the
#: RSM write three rgba32float targets (48 bytes/sample, default limit 32); node pools and
#: geometry want large storage buffers.
ADAPTER_LIMITS = (
    "max-color-attachment-bytes-per-sample",
    "max-storage-buffer-binding-size",
    "max-buffer-size",
    "max-texture-dimension-2d",
    "max-compute-workgroup-storage-size",
    "max-compute-invocations-per-workgroup",
    "max-storage-buffers-per-shader-stage",
    "max-storage-textures-per-shader-stage",
    "max-sampled-textures-per-shader-stage",
    "max-compute-workgroups-per-dimension",
)


@dataclass
class Gpu:
    adapter: object
    device: object
    info: dict
    features: frozenset
    limits: dict

    @property
    def name(self) -> str:
        return f"{self.info.get('device', '?')} ({self.info.get('backend_type', '?')})"

    @property
    def has_timestamps(self) -> bool:
        return "timestamp-query" in self.features

    def limit(self, key: str) -> int:
        return int(self.limits[key])

    def check_texture_size(self, width: int, height: int, what: str) -> None:
        top = self.limit("max-texture-dimension-2d")
        if width > top or height > top:
            raise DeviceLimitError(
                f"{what} {width}×{height} exceeds this GPU's texture limit of {top}×{top} "
                f"({self.name})")


def candidate_adapters(wgpu=None) -> list:
    """The adapters WGPU_IL_BACKEND and WGPU_IL_ADAPTER allow, real GPUs first (a stable sort:
    Vulkan's enumeration order otherwise); WGPU_IL_ADAPTER_INDEX indexes this list."""
    if wgpu is None:
        from .environment import prepare_environment

        prepare_environment()  # before wgpu loads (see get_gpu)
        import wgpu
    backend = os.environ.get(BACKEND_ENV, "").strip().lower() or "vulkan"
    if backend not in BACKENDS:
        # "gl" matched no adapter's backend_type and was refused as "no gl GPU adapter found
        # (available: llvmpipe (OpenGL))", with advice to install lavapipe
        import difflib

        near = difflib.get_close_matches(backend, BACKENDS, n=1, cutoff=0.5)
        raise DeviceLimitError(f"{BACKEND_ENV}={backend!r} is not a backend"
                               + (f" (did you mean {near[0]!r}?)" if near else "")
                               + f": use {', '.join(BACKENDS)}, or unset it for Vulkan")
    adapters = wgpu.gpu.enumerate_adapters_sync()
    wanted = os.environ.get(ADAPTER_ENV, "").strip().lower()
    candidates = [a for a in adapters
                  if backend == "any" or a.info.get("backend_type", "").lower() == backend]
    described = ", ".join(f"{a.info.get('device')} ({a.info.get('backend_type')})" for a in adapters)
    if wanted:
        candidates = [a for a in candidates if wanted in a.info.get("device", "").lower()
                      or wanted in a.info.get("description", "").lower()]
        if not candidates:
            raise DeviceLimitError(f"no adapter matches {ADAPTER_ENV}={wanted!r} "
                                   f"(backend {backend}); available: {described or 'none'}: set "
                                   f"{ADAPTER_ENV} to part of one of these names, or unset it")
    if not candidates:
        if backend != "vulkan":  # lavapipe is no fix for a backend the user chose
            fix = f"Unset {BACKEND_ENV} (Vulkan) or set {BACKEND_ENV}=any"
        else:
            fix = "On Debian/Ubuntu without a GPU install lavapipe: apt-get install mesa-vulkan-drivers"
            if any(str(a.info.get("backend_type", "")).lower() == "opengl" for a in adapters):
                fix += f"; or try the OpenGL adapter: {BACKEND_ENV}=opengl"
        raise DeviceLimitError(f"no {backend} GPU adapter found (available: {described or 'none'}). {fix}")
    # Prefer real GPUs over CPU rasterisers; stable order otherwise.
    rank = {"DiscreteGPU": 0, "IntegratedGPU": 1, "VirtualGPU": 2, "CPU": 3}
    return sorted(candidates, key=lambda a: rank.get(a.info.get("adapter_type"), 4))


def _pick_adapter(wgpu):
    candidates = candidate_adapters(wgpu)
    index = os.environ.get(ADAPTER_INDEX_ENV, "").strip()
    if not index:
        return candidates[0]
    if not index.isdigit() or int(index) >= len(candidates):
        names = ", ".join(f"{i}: {a.info.get('device')}" for i, a in enumerate(candidates))
        raise DeviceLimitError(f"{ADAPTER_INDEX_ENV}={index!r} must be an adapter index "
                               f"0..{len(candidates) - 1} ({names})")
    return candidates[int(index)]


@functools.cache
def get_gpu() -> Gpu:
    """The process-wide GPU: adapter, device, enabled features and limits."""
    from .environment import prepare_environment

    prepare_environment()  # before wgpu loads: a private XDG_RUNTIME_DIR against Mesa's noise
    import wgpu

    from .cffi_types import prefill_wgpu

    prefill_wgpu()  # 84 struct types wgpu-py would parse one by one: 2-5 s on lavapipe
    adapter = _pick_adapter(wgpu)
    features = [f for f in OPTIONAL_FEATURES if f in adapter.features]
    limits = {k: adapter.limits[k] for k in ADAPTER_LIMITS if k in adapter.limits}
    try:
        device = adapter.request_device_sync(
            label="wgpu_il", required_features=features, required_limits=limits)
    except Exception as e:  # e.g. WGPU_IL_BACKEND=any picking an OpenGL adapter
        from ..core.messages import one_line

        raise DeviceLimitError(f"the adapter {adapter.info.get('device')} "
                               f"({adapter.info.get('backend_type')}) refused a device: "
                               f"{one_line(e)[:200]}") from None
    if str(adapter.info.get("backend_type", "")).lower() != "vulkan":
        # probed, not assumed: wgpu's GL backend lacks some of it on some drivers (~5 ms)
        from .backend_probe import probe

        found = probe(device)
        if found.missing:
            raise DeviceLimitError(
                f"the {adapter.info.get('backend_type')} adapter {adapter.info.get('device')} lacks "
                f"{'; '.join(found.missing)}; use Vulkan ({BACKEND_ENV}=vulkan, the default)")
    return Gpu(adapter, device, dict(adapter.info), frozenset(device.features), dict(device.limits))


def describe(gpu: Gpu | None = None) -> str:
    """Human-readable adapter report for `wgpu-il info`."""
    gpu = gpu or get_gpu()

    def field(name: str) -> str:
        # a driver may leave a field empty: the GL backend's vendor read "vendor:    (CPU)"
        return str(gpu.info.get(name) or "").strip() or "(not reported)"

    lines = [f"adapter:  {field('device')}",
             f"vendor:   {field('vendor')} ({field('adapter_type')})",
             f"backend:  {field('backend_type')}",
             f"driver:   {field('description')}",
             f"features: {', '.join(sorted(gpu.features))}"]
    lines += ["limits:"]
    lines += [f"  {k}: {v}" for k, v in sorted(gpu.limits.items())]
    return "\n".join(lines)
