"""What a non-Vulkan adapter (wgpu's OpenGL/GLES backend) can do, probed on the device itself.

wgpu's GL backend advertises the same WebGPU features as Vulkan for much of what we use but
fails later, inside pipeline creation, with a multi-line shader-translation or format report.
We probe the capabilities the passes rely on with tiny objects inside error scopes, once per
device, and turn what is missing into one line that names each capability and the passes that
need it. Measured on Mesa llvmpipe 15 through EGL (wgpu 0.32): both probes fail, so the GL
backend is refused there with that line; a GL driver that has them runs the passes unchanged.
Timestamp queries need no probe: without them Frame.timings is empty.
"""

from __future__ import annotations

import logging

#: (capability, who needs it, WGSL compute probe or None, render target format or None)
PROBES = (
    ("rgba32float render targets", "the RSM's position/normal/flux targets", None, "rgba32float"),
    ("textureLoad from depth textures", "gbuffer_unpack.wgsl",
     "@group(0) @binding(0) var d: texture_depth_2d;\n"
     "@group(0) @binding(1) var<storage, read_write> o: array<f32>;\n"
     "@compute @workgroup_size(1) fn main() { o[0] = textureLoad(d, vec2i(0), 0); }\n", None),
    ("rgba32float write-only storage textures", "every compute pass's output",
     "@group(0) @binding(0) var t: texture_storage_2d<rgba32float, write>;\n"
     "@compute @workgroup_size(1) fn main() { textureStore(t, vec2i(0), vec4f(1.0)); }\n", None),
)

_VERTEX = "@vertex fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f { return vec4f(0.0); }\n"


_FRAGMENT = _VERTEX + "@fragment fn fs() -> @location(0) vec4f { return vec4f(1.0); }\n"


def _try(device, make) -> str | None:
    """None if `make(device)` succeeds, else the error's first line. wgpu-py raises
    GPUValidationError (and friends) synchronously from pipeline creation."""
    # The GL backend also logs its shader-translation report (several lines) through wgpu's
    # logger before raising: the probe's failure is the expected answer, not something to print
    # (nor a GPU error of the session: messages.cli_session counts logged errors).
    logger = logging.getLogger("wgpu")
    was_disabled, logger.disabled = logger.disabled, True
    try:
        make(device)
    except Exception as e:
        lines = str(e).strip().splitlines()
        return lines[0] if lines else type(e).__name__
    finally:
        logger.disabled = was_disabled
    return None


def missing_capabilities(device) -> list[str]:
    """Each capability from PROBES the device lacks, as 'capability (needed by ...)'."""
    missing = []
    for capability, needed_by, compute_source, target_format in PROBES:
        if compute_source is not None:
            def make(dev, src=compute_source):
                dev.create_compute_pipeline(
                    layout="auto", compute={"module": dev.create_shader_module(code=src),
                                            "entry_point": "main"})
        else:
            def make(dev, fmt=target_format):
                module = dev.create_shader_module(code=_FRAGMENT)
                dev.create_render_pipeline(
                    layout="auto", vertex={"module": module, "entry_point": "vs"},
                    fragment={"module": module, "entry_point": "fs", "targets": [{"format": fmt}]},
                    primitive={"topology": "triangle-list"})
        if _try(device, make) is not None:
            missing.append(f"{capability} (needed by {needed_by})")
    return missing
