"""What does a full-screen render pass cost on this GPU, by render-target format?

On the H100/H200 the G-buffer pass (34 triangles, three rgba32float targets + depth at
1280×1024) reads ~2.3 ms, and the RSM pass costs the same per texel: ~1.8 ns per pixel,
whatever the geometry. These are compute GPUs with few graphics-capable units, so the cost may
sit in the fragment/ROP path. This probe draws one full-screen triangle into a range of target
sets, and writes the same bytes from compute shaders, each timed with timestamp queries,
back-to-back on the GPU (so its clocks stay up); it prints JSON: median ms per variant.

    python benchmarks/raster_probe.py [--width 1280 --height 1024 --passes 30]
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np
import wgpu

RENDER_VARIANTS = {  # name → colour formats (each with a depth32float attachment)
    "depth only": [],
    "r32uint": ["r32uint"],
    "rgba8unorm x1": ["rgba8unorm"],
    "rgba32float x1": ["rgba32float"],
    "rgba32uint x1 (packed G-buffer)": ["rgba32uint"],
    # a packed G-buffer: distance along the camera ray, normal, albedo
    "r32float + rgba16float + rgba8unorm": ["r32float", "rgba16float", "rgba8unorm"],
    "rgba16float x3": ["rgba16float"] * 3,
    "rgba32float x3 (G-buffer)": ["rgba32float"] * 3,
}
COMPUTE_VARIANTS = {  # name → storage-texture formats written per pixel
    "compute r32uint": ["r32uint"],
    "compute rgba32float x3": ["rgba32float"] * 3,
}

VS = """
@vertex fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f {
    let p = vec2f(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4f(p * 2.0 - 1.0, 0.5, 1.0);
}
"""


def _wgsl_type(fmt):
    return "vec4u" if fmt.endswith("uint") else "vec4f"


def render_shader(formats):
    if not formats:
        return VS
    fields = "\n".join(f"  @location({i}) o{i}: {_wgsl_type(f)}," for i, f in enumerate(formats))
    sets = "\n".join(f"  o.o{i} = {_wgsl_type(f)}(vec4f(p.xy, p.x + p.y, 1.0));"
                     for i, f in enumerate(formats))
    return VS + f"""
struct Out {{
{fields}
}}
@fragment fn fs(@builtin(position) p: vec4f) -> Out {{
  var o: Out;
{sets}
  return o;
}}
"""


def compute_shader(formats):
    decl = "\n".join(f"@group(0) @binding({i}) var t{i}: texture_storage_2d<{f}, write>;"
                     for i, f in enumerate(formats))
    writes = "\n".join(f"  textureStore(t{i}, id.xy, {_wgsl_type(f)}(vec4f(vec2f(id.xy), 1.0, 1.0)));"
                       for i, f in enumerate(formats))
    return decl + f"""
@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) id: vec3u) {{
  if (id.x >= textureDimensions(t0).x || id.y >= textureDimensions(t0).y) {{ return; }}
{writes}
}}
"""


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=1024)
    p.add_argument("--passes", type=int, default=30)
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args(argv)

    from wgpu_il.gpu.device import get_gpu

    gpu = get_gpu()
    device = gpu.device
    size = (args.width, args.height, 1)
    n = args.passes
    query = device.create_query_set(type=wgpu.QueryType.timestamp, count=2 * n)
    resolved = device.create_buffer(size=16 * n, usage=wgpu.BufferUsage.QUERY_RESOLVE
                                    | wgpu.BufferUsage.COPY_SRC)
    usage = wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.STORAGE_BINDING

    def texture(fmt):
        u = wgpu.TextureUsage.RENDER_ATTACHMENT if fmt == "depth32float" or fmt == "rgba16float" \
            else usage
        return device.create_texture(size=size, format=fmt, usage=u)

    def timed(record):
        times = []
        for _ in range(args.rounds + 1):  # the first round warms up
            encoder = device.create_command_encoder()
            for i in range(n):
                record(encoder, {"query_set": query, "beginning_of_pass_write_index": 2 * i,
                                 "end_of_pass_write_index": 2 * i + 1})
            encoder.resolve_query_set(query, 0, 2 * n, resolved, 0)
            device.queue.submit([encoder.finish()])
            ticks = np.frombuffer(device.queue.read_buffer(resolved), np.uint64).astype(np.int64)
            times += list((ticks[1::2] - ticks[0::2]) * 1e-6)
        return statistics.median(times[n:])

    result = {"device": gpu.name, "size": [args.width, args.height], "ms": {}}
    depth = texture("depth32float")
    for name, formats in RENDER_VARIANTS.items():
        module = device.create_shader_module(code=render_shader(formats))
        targets = [texture(f) for f in formats]
        pipeline = device.create_render_pipeline(
            layout="auto", vertex={"module": module, "entry_point": "vs"},
            primitive={"topology": "triangle-list"},
            depth_stencil={"format": "depth32float", "depth_write_enabled": True,
                           "depth_compare": "less"},
            fragment={"module": module, "entry_point": "fs",
                      "targets": [{"format": f} for f in formats]} if formats else None)
        views = [t.create_view() for t in targets]

        def record(encoder, ts, draw=True, load=False):
            rp = encoder.begin_render_pass(
                color_attachments=[{"view": v, "load_op": "load" if load else "clear",
                                    "store_op": "store", "clear_value": (0, 0, 0, 0)}
                                   for v in views],
                depth_stencil_attachment={"view": depth.create_view(), "depth_clear_value": 1.0,
                                          "depth_load_op": "clear", "depth_store_op": "store"},
                timestamp_writes=ts)
            if draw:
                rp.set_pipeline(pipeline)
                rp.draw(3)
            rp.end()

        result["ms"][name] = timed(record)
        result["ms"][name + ", clear only"] = timed(lambda e, ts: record(e, ts, draw=False))
        if formats:  # colour loaded, not cleared (depth still cleared): the G-buffer's way
            result["ms"][name + ", colour loaded"] = timed(lambda e, ts: record(e, ts, load=True))
    for name, formats in COMPUTE_VARIANTS.items():
        module = device.create_shader_module(code=compute_shader(formats))
        targets = [device.create_texture(size=size, format=f, usage=usage) for f in formats]
        pipeline = device.create_compute_pipeline(layout="auto",
                                                  compute={"module": module, "entry_point": "main"})
        bg = device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=[
            {"binding": i, "resource": t.create_view()} for i, t in enumerate(targets)])

        def record(encoder, ts):
            cp = encoder.begin_compute_pass(timestamp_writes=ts)
            cp.set_pipeline(pipeline)
            cp.set_bind_group(0, bg)
            cp.dispatch_workgroups(-(-args.width // 8), -(-args.height // 8))
            cp.end()

        result["ms"][name] = timed(record)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
