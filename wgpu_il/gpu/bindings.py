"""Bindings, declared once by name.

A pass lists what its shader binds as a tuple of declarations, e.g.

    BINDINGS = (Uniform("params", UPSAMPLE_PARAMS), Texture("lowres"),
                StorageTexture("upsampled_out", "rgba32float"))

and from that one tuple come the bind group layout (`Group.layout`), the WGSL `var` lines the
shader receives through `#include <bindings>` (`Group.wgsl`, numbered in declaration order) and
the bind group, built from a dict of named resources (`Group.bind_group`). Host and shader
cannot disagree on a binding's number or type, and no pass counts binding indices by hand.

A per-frame uniform is declared `Uniform(name, struct, dynamic=True)`: its bind group binds
the frame's one uniform buffer (gpu.uniforms.FrameUniforms) once, one struct wide, and each
set_bind_group passes the slot's offset (`dynamic_offsets`, in declaration order).

`FRAME` is the one group every screen pass shares (group 1): the camera uniforms, the light's
RSM projection (`light_view`: the common head of every light kind's uniforms, lights/kinds.py) and
the G-buffer textures. The renderer builds its bind group once per texture generation.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import wgpu

from .layouts import CAMERA, LIGHT_VIEW, Struct

COMPUTE = wgpu.ShaderStage.COMPUTE


@dataclass(frozen=True)
class Uniform:
    """A uniform buffer of `struct` (a gpu.layouts.Struct, or the WGSL type name of one chosen per
    pipeline, e.g. "LightUniforms": the light kind's struct, aliased by its `<light>` include).
    `dynamic`: a slot of the frame's uniform buffer at a dynamic offset (gpu/uniforms.py), bound
    `size` bytes wide (default the struct's; required for a struct named by type only)."""
    name: str
    struct: Struct | str
    dynamic: bool = False
    size: int | None = None

    def __post_init__(self):
        if self.dynamic and self.size is None and isinstance(self.struct, str):
            raise ValueError(f"dynamic uniform {self.name!r} of type {self.struct}: give its size")

    @property
    def binding_size(self) -> int:
        return self.size if self.size is not None else self.struct.size

    def wgsl(self) -> str:
        type_name = self.struct if isinstance(self.struct, str) else self.struct.name
        return f"var<uniform> {self.name}: {type_name};"

    def entry(self) -> dict:
        return {"buffer": {"type": wgpu.BufferBindingType.uniform,
                           "has_dynamic_offset": self.dynamic}}


@dataclass(frozen=True)
class Storage:
    """A storage buffer; `type` is its WGSL type, e.g. "array<f32>", "array<atomic<u32>, 4>"."""
    name: str
    type: str = "array<u32>"
    rw: bool = False

    def wgsl(self) -> str:
        return f"var<storage, {'read_write' if self.rw else 'read'}> {self.name}: {self.type};"

    def entry(self) -> dict:
        kind = wgpu.BufferBindingType.storage if self.rw else wgpu.BufferBindingType.read_only_storage
        return {"buffer": {"type": kind}}


@dataclass(frozen=True)
class Texture:
    """A sampled 2D texture: "float" (read with textureLoad: unfilterable), "filterable"
    (sampled through a filtering sampler), "uint" or "depth"."""
    name: str
    sample: str = "float"

    def wgsl(self) -> str:
        kind = {"float": "texture_2d<f32>", "filterable": "texture_2d<f32>", "uint": "texture_2d<u32>",
                "depth": "texture_depth_2d"}[self.sample]
        return f"var {self.name}: {kind};"

    def entry(self) -> dict:
        kind = {"float": wgpu.TextureSampleType.unfilterable_float,
                "filterable": wgpu.TextureSampleType.float,
                "uint": wgpu.TextureSampleType.uint, "depth": wgpu.TextureSampleType.depth}
        return {"texture": {"sample_type": kind[self.sample], "view_dimension": "2d"}}


@dataclass(frozen=True)
class StorageTexture:
    """A write-only 2D storage texture of `format`."""
    name: str
    format: str = "rgba32float"

    def wgsl(self) -> str:
        return f"var {self.name}: texture_storage_2d<{self.format}, write>;"

    def entry(self) -> dict:
        return {"storage_texture": {"access": wgpu.StorageTextureAccess.write_only,
                                    "format": self.format, "view_dimension": "2d"}}


@dataclass(frozen=True)
class Sampler:
    name: str
    comparison: bool = False

    def wgsl(self) -> str:
        return f"var {self.name}: {'sampler_comparison' if self.comparison else 'sampler'};"

    def entry(self) -> dict:
        kind = wgpu.SamplerBindingType.comparison if self.comparison else wgpu.SamplerBindingType.filtering
        return {"sampler": {"type": kind}}


def merge(*declarations) -> tuple:
    """Concatenate binding tuples, keeping the first of two declarations with the same name
    (structure trace bindings overlap: every structure binds the blocker ranges)."""
    out: dict[str, object] = {}
    for group in declarations:
        for b in group:
            if b.name in out and out[b.name] != b:
                raise ValueError(f"binding {b.name!r} declared twice differently: {out[b.name]} / {b}")
            out.setdefault(b.name, b)
    return tuple(out.values())


class Group:
    """One bind group's declarations: its layout (made once per device), its WGSL, its bind
    groups built from named resources."""

    def __init__(self, declarations, label: str = "", visibility=COMPUTE):
        self.declarations = tuple(declarations)
        self.label = label
        self.visibility = visibility
        names = [b.name for b in self.declarations]
        if len(set(names)) != len(names):
            raise ValueError(f"{label}: duplicate binding names in {names}")
        self._layouts: dict[int, object] = {}
        #: the dynamic uniforms, in binding order: the order of set_bind_group's offsets
        self.dynamic = tuple(b.name for b in self.declarations if getattr(b, "dynamic", False))

    @property
    def names(self) -> list[str]:
        return [b.name for b in self.declarations]

    def wgsl(self, group: int) -> str:
        return "".join(f"@group({group}) @binding({i}) {b.wgsl()}\n"
                       for i, b in enumerate(self.declarations))

    def layout(self, device):
        key = id(device)
        if key not in self._layouts:
            self._layouts[key] = device.create_bind_group_layout(label=self.label, entries=[
                {"binding": i, "visibility": self.visibility, **b.entry()}
                for i, b in enumerate(self.declarations)])
        return self._layouts[key]

    def bind_group(self, device, resources: dict):
        """A bind group from `resources`: name → buffer (bound whole; a dynamic uniform: the
        frame's uniform buffer, or its FrameUniforms, bound one struct wide at offset 0),
        texture view, texture or sampler. Every declared name must be given; extra names are
        ignored."""
        missing = [n for n in self.names if n not in resources]
        if missing:
            raise KeyError(f"{self.label}: no resource for binding(s) {missing}")
        entries = []
        for i, b in enumerate(self.declarations):
            r = resources[b.name]
            if getattr(b, "dynamic", False):
                r = {"buffer": getattr(r, "buffer", r), "offset": 0, "size": b.binding_size}
            elif isinstance(r, wgpu.GPUBuffer):
                r = {"buffer": r, "offset": 0, "size": r.size}
            elif isinstance(r, wgpu.GPUTexture):
                r = r.create_view()
            entries.append({"binding": i, "resource": r})
        return device.create_bind_group(layout=self.layout(device), label=self.label,
                                        entries=entries)


#: the frame's shared group (group 1 of every screen pass): camera and light view are slots of
#: the frame's uniforms (offsets: FrameContext.frame_offsets), one bind group per texture
#: generation for every light view
FRAME = Group((Uniform("camera", CAMERA, dynamic=True),
               Uniform("light_view", LIGHT_VIEW, dynamic=True),
               Texture("gbuffer_position"), Texture("gbuffer_normal"), Texture("gbuffer_albedo")),
              "frame")
FRAME_GROUP = 1


def frame_resources(textures, uniforms) -> dict:
    return {"camera": uniforms, "light_view": uniforms,
            "gbuffer_position": textures["gbuffer.position"],
            "gbuffer_normal": textures["gbuffer.normal"],
            "gbuffer_albedo": textures["gbuffer.albedo"]}


def wgsl_for(groups) -> str:
    """`#include <bindings>` of a pipeline whose bind groups are `groups` (index → Group)."""
    return "".join(g.wgsl(i) for i, g in sorted(groups.items()))


def compute_pipelines(device, shader, groups: dict, entries=("main",), includes=None,
                      entry_groups: dict | None = None, **constants):
    """Compute pipelines, one per entry point of `shader`, on explicit layouts made from
    `groups` (index → Group; `#include <bindings>` declares them all). `entry_groups` limits an
    entry point's layout to the groups it uses (entry → list of indices; default all).
    `includes`: the shader's named generated includes besides <bindings> (e.g. <structure>)."""
    from . import shaders

    code = shaders.load(shader, bindings=wgsl_for(groups), **(includes or {}))
    consts = {k: float(v) for k, v in constants.items()}
    top = max(groups) + 1 if groups else 0
    plan = {}  # entry → its bind group layouts
    for e in entries:
        used = (entry_groups or {}).get(e, range(top))
        plan[e] = [groups[i].layout(device) for i in range(max(used) + 1)] if groups else []
    # the same source, constants and layouts give the same pipelines: a Renderer made after
    # another (the test suite makes ~214) reuses them instead of compiling its own (~0.3 s of
    # CPU each on lavapipe, ~2.6 s for the first)
    key = (code, tuple(sorted(consts.items())),
           tuple((e, tuple(id(layout) for layout in layouts)) for e, layouts in plan.items()))
    try:
        cache = _PIPELINE_CACHE.setdefault(device, {})
    except TypeError:  # a device that cannot be weakly referenced: no cache
        cache = {}
    if key not in cache:
        module = device.create_shader_module(label=str(shader), code=code)
        cache[key] = {e: device.create_compute_pipeline(
            label=f"{shader}:{e}",
            layout=device.create_pipeline_layout(bind_group_layouts=layouts),
            compute={"module": module, "entry_point": e, "constants": consts})
            for e, layouts in plan.items()}
    return dict(cache[key])


#: device → {(source, constants, layouts): {entry: pipeline}} (compute_pipelines); weak, so a
#: device's pipelines go with it
_PIPELINE_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
