"""What a non-Vulkan adapter (wgpu's OpenGL/GLES backend) can do, probed on the device itself.

wgpu's GL backend advertises much the same WebGPU features as Vulkan but can fail later, inside
pipeline creation, with a multi-line shader-translation or format report. We probe what the
passes rely on with tiny pipelines, once per device, and either work around what is missing or
turn it into one line naming each capability and the passes that need it.

Measured on Mesa llvmpipe 15 through EGL (wgpu 0.32): rgba32float is not renderable there, which
no pass needs: the raster passes write packed integer targets (the G-buffer's and the RSM's,
unpacked into rgba32float by compute passes), the shadow maps depth only. Until the RSM was
packed it rendered into rgba16float on GL. `textureLoad` from a `texture_depth_2d` does not
translate to GLSL, so the unpack passes read their depth as an unfilterable-float texture on
every backend (WebGPU allows depth32float there). Timestamp queries need no probe: without them
Frame.timings is empty.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

#: (render-target format, who draws it), each probed as a render pipeline: missing → refused.
RENDER_TARGETS = (("rgba32uint", "the G-buffer and the RSM"), ("rg32uint", "the RSM"))

#: (capability, who needs it, WGSL compute probe) that have no work-around: missing → refused.
REQUIRED = (
    ("rgba32float write-only storage textures", "every compute pass's output",
     "@group(0) @binding(0) var t: texture_storage_2d<rgba32float, write>;\n"
     "@compute @workgroup_size(1) fn main() { textureStore(t, vec2i(0), vec4f(1.0)); }\n"),
    ("depth comparison sampling", "direct.wgsl's shadow map",
     "@group(0) @binding(0) var d: texture_depth_2d;\n"
     "@group(0) @binding(1) var s: sampler_comparison;\n"
     "@group(0) @binding(2) var<storage, read_write> o: array<f32>;\n"
     "@compute @workgroup_size(1) fn main() { o[0] = textureSampleCompareLevel(d, s, vec2f(0.5), 0.5); }\n"),
    ("textureLoad from depth textures read as float", "gbuffer_unpack.wgsl, rsm_unpack.wgsl",
     "@group(0) @binding(0) var d: texture_2d<f32>;\n"
     "@group(0) @binding(1) var<storage, read_write> o: array<f32>;\n"
     "@compute @workgroup_size(1) fn main() { o[0] = textureLoad(d, vec2i(0), 0).x; }\n"),
)

_FRAGMENT = ("@vertex fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f { return vec4f(0.0); }\n"
             "@fragment fn fs() -> @location(0) vec4u { return vec4u(1u); }\n")


@dataclass
class Capabilities:
    #: 'capability (needed by ...)' for each one missing with no work-around
    missing: list[str] = field(default_factory=list)


def _fails(make) -> bool:
    """Whether `make()` raises. wgpu-py raises GPUValidationError (and friends) synchronously
    from pipeline creation. The GL backend also logs its shader-translation report (several
    lines) through wgpu's logger first: a probe's failure is the answer, not something to print
    (nor a GPU error of the session: core.messages.cli_session counts logged errors)."""
    logger = logging.getLogger("wgpu")
    was_disabled, logger.disabled = logger.disabled, True
    try:
        make()
    except Exception:
        return True
    finally:
        logger.disabled = was_disabled
    return False


def _render_target_fails(device, fmt: str) -> bool:
    def make():
        module = device.create_shader_module(code=_FRAGMENT)
        device.create_render_pipeline(
            layout="auto", vertex={"module": module, "entry_point": "vs"},
            fragment={"module": module, "entry_point": "fs", "targets": [{"format": fmt}]},
            primitive={"topology": "triangle-list"})
    return _fails(make)


def _compute_fails(device, source: str) -> bool:
    return _fails(lambda: device.create_compute_pipeline(
        layout="auto", compute={"module": device.create_shader_module(code=source), "entry_point": "main"}))


def probe(device) -> Capabilities:
    """What `device` lacks of what the passes need."""
    found = Capabilities()
    found.missing += [f"{fmt} render targets (needed by {needed_by})"
                      for fmt, needed_by in RENDER_TARGETS if _render_target_fails(device, fmt)]
    found.missing += [f"{capability} (needed by {needed_by})" for capability, needed_by, source in REQUIRED
                      if _compute_fails(device, source)]
    return found
