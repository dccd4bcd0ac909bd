"""What every pass shares: declared outputs, the texture table they live in, pipeline helpers."""

from __future__ import annotations

from dataclasses import dataclass

import wgpu

from .. import gpu as g
from ..gpu_scene import VERTEX_BUFFERS


@dataclass(frozen=True)
class Output:
    name: str     # the Frame.buffers key, e.g. "gbuffer.position"
    format: str
    size: str     # which resolution: "full", "il" (indirect light), "rsm", "shadow" (blocked IL)
    render_target: bool = False  # written by rasterisation rather than by a compute shader
    #: internal state, not a buffer of the frame: never read back into Frame.buffers (the
    #: temporal history carries over frames, the packed G-buffer is stale where nothing is drawn)
    scratch: bool = False
    #: a render target its pass loads and draws over rather than clears: poison mode fills it
    #: too (cleared targets need no poison), so that stale texels are seen to be ignored
    loaded: bool = False


class Textures:
    """Named textures of the frame, (re)allocated when a resolution changes."""

    def __init__(self, device):
        self.device = device
        self.textures: dict[str, wgpu.GPUTexture] = {}
        self.specs: dict[str, Output] = {}
        self.views: dict[str, object] = {}

    def ensure(self, outputs, sizes: dict[str, tuple[int, int]]):
        for out in outputs:
            size = sizes[out.size]
            tex = self.textures.get(out.name)
            if tex is not None and tuple(tex.size[:2]) == tuple(size):
                continue
            if tex is not None:
                tex.destroy()
            usage = g.TARGET_RW if out.render_target else g.TEXTURE_RW
            if out.format.startswith("depth"):
                usage = (wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.RENDER_ATTACHMENT
                         | wgpu.TextureUsage.COPY_SRC)
            self.textures[out.name] = g.texture(self.device, out.name, size, out.format, usage)
            self.specs[out.name] = out
            self.views[out.name] = self.textures[out.name].create_view()

    def __getitem__(self, name):
        return self.views[name]

    def texture(self, name):
        return self.textures[name]

    def generation(self):
        """Changes whenever any texture was reallocated: bind groups must then be rebuilt."""
        return tuple(id(t) for t in self.textures.values())


class ComputePass:
    """A full-screen compute pass: one pipeline, one bind group, 2D dispatch over an output."""

    name = "compute"
    shader = ""
    workgroup = 8
    outputs: tuple[Output, ...] = ()

    def __init__(self, gpu, **constants):
        self.gpu = gpu
        self.device = gpu.device
        self.constants = constants
        self.pipeline = g.compute_pipeline(self.device, self.shader, WORKGROUP=self.workgroup,
                                           **constants)
        self._bind_group = None
        self._bind_key = None

    def bind(self, key, resources):
        """Bind group for `resources`, rebuilt only when `key` (texture generation) changes."""
        if key != self._bind_key:
            self._bind_group = g.bind_group(self.device, self.pipeline, resources)
            self._bind_key = key
        return self._bind_group

    def dispatch(self, encoder, timer, bind_group, width: int, height: int):
        cp = encoder.begin_compute_pass(label=self.name, timestamp_writes=timer.writes(self.name))
        cp.set_pipeline(self.pipeline)
        cp.set_bind_group(0, bind_group)
        cp.dispatch_workgroups(g.workgroups(self.gpu, width, self.workgroup),
                               g.workgroups(self.gpu, height, self.workgroup), 1)
        cp.end()


def scene_pipelines(device, shader: str, targets: list[str], layouts, label: str,
                    depth_bias_slope_scale: float = 0.0, constants: dict | None = None):
    """Rasterisation pipelines for the scene: {double_sided: pipeline}. Single-sided glTF
    surfaces are culled from behind; double-sided ones are drawn from both sides.
    `constants`: WGSL override constants of the fragment stage."""
    module = g.shader_module(device, shader)
    layout = device.create_pipeline_layout(bind_group_layouts=layouts)
    pipelines = {}
    for double_sided in (False, True):
        pipelines[double_sided] = device.create_render_pipeline(
            label=f"{label} ({'double' if double_sided else 'single'}-sided)",
            layout=layout,
            vertex={"module": module, "entry_point": "vs_main", "buffers": VERTEX_BUFFERS},
            primitive={"topology": "triangle-list", "front_face": "ccw",
                       "cull_mode": "none" if double_sided else "back"},
            depth_stencil={"format": "depth32float", "depth_write_enabled": True,
                           "depth_compare": "less",
                           "depth_bias_slope_scale": depth_bias_slope_scale},
            fragment={"module": module, "entry_point": "fs_main",
                      "targets": [{"format": f} for f in targets],
                      "constants": {k: float(v) for k, v in (constants or {}).items()}},
        )
    return pipelines
