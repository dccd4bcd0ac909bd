"""The hybrid gather's far field (`il="hybrid"`, the talk's "multi-resolution RSM" direction;
docs/VPL_FORM_FACTOR.md "2. Hybrid gather").

The near field is the smooth K×K kernel of the indirect pass, unchanged. The far field adds, at
every ¼-res pixel, all C×C coarse VPLs (the RSM merged into C² clusters over the whole light's
view, `far_vpls`), each with the flux the kernel does not gather: Φ_c·(1 − w̄_c), w̄_c the
flux-weighted mean of the kernel's weight over the cluster's fine texels. Near + far so counts
every fine texel once: the full gather's energy, at the cost of (K+1)² + C² VPLs per pixel
instead of R². The far field is smooth (its VPLs are far or already mostly gathered by the
kernel), so it runs at ¼ resolution and is bilaterally upsampled onto the near field.

Passes, in frame order after the indirect pass: `NearUpsamplePass` (the near field to full res,
il.near_upsampled), `FarVplMapPass` (the C×C coarse VPL map, from the RSM), `FarFieldPass` (the
far field at ¼ res), `FarUpsamplePass` (full-res IL = upsampled near field + upsampled far
field, into il.upsampled, which the composite reads in every mode; after the blocked IL, which
may write the far field itself: `far_field_fused`).
"""

from __future__ import annotations

import os

from ..gpu.bindings import Group, Storage, StorageTexture, Texture, Uniform, compute_pipelines
from ..gpu.layouts import COARSE_VPL_RECORD, IL_PARAMS, UPSAMPLE_PARAMS
from .base import ComputePass, Output, shadows_on
from .indirect import receiver_step
from .upsample import DEPTH_SHARPNESS, MIN_WEIGHT, NORMAL_POWER, BilateralUpsamplePass

#: far-field resolution as a fraction of the output (it is smooth; ¼ as the blocked IL)
FAR_FIELD_SCALE = 0.25


#: With indirect shadows the blocked-IL trace (passes/blocked.py) weighs every coarse VPL of the
#: far field at every receiver anyway, to decide which to trace: where it runs at the far field's
#: resolution it also sums them into il.far_lowres (blocked_il.wgsl FUSED_FAR), the same sum as
#: far_field.wgsl's, and the far field pass is not recorded. On the H100 (1280×1024, cornell,
#: hybrid + grid, rev 2bc4562) the far field pass took 0.53 ms of the 3.66 ms frame, and the
#: hybrid frame was 1.72× the kernel's (issue 13's target: ≤ 1.5×). On lavapipe (cornell
#: 320×256, hybrid + grid, medians of 4 frames, interleaved, load ~4) the frame fell from
#: 1512–1827 ms to 902–1264 ms. False (or WGPU_IL_SEPARATE_FAR_FIELD=1, to compare): always the
#: separate pass (tests/test_far_field_fused.py compares the two).
FUSE_FAR_FIELD = os.environ.get("WGPU_IL_SEPARATE_FAR_FIELD", "") in ("", "0")


def hybrid_on(settings) -> bool:
    return settings.gather.far_field


def far_field_fused(settings, light_shadowed: bool = True) -> bool:
    """Whether a light view's far field comes from its blocked-IL trace (FUSE_FAR_FIELD): the
    hybrid gather with indirect shadows traced for the view (`light_shadowed`: within the
    shadow budget), at the far field's resolution (shadow_scale ¼)."""
    return (FUSE_FAR_FIELD and settings.gather.far_field and shadows_on(settings) and light_shadowed
            and settings.shadow_scale == FAR_FIELD_SCALE)


def far_field_size(width: int, height: int) -> tuple[int, int]:
    """Far-field (width, height): ceil(full/4), the rounding of RenderSettings.il_size."""
    step = round(1 / FAR_FIELD_SCALE)
    return (-(-width // step), -(-height // step))


def far_field_shape(settings, light_kind=None, thin: bool = False) -> tuple[int, int]:
    """(C, q): coarse VPLs per side, and fine VPL-map texels per coarse VPL side, of a view of
    `light_kind` (its far_divisor: a cube face has C/2; None: a whole light's C); `thin`: half
    that again (view_far_thinned)."""
    divisor = getattr(light_kind, "far_divisor", 1) * (2 if thin else 1)
    far = max(1, settings.far_size // divisor)
    return far, settings.vpl_size // far


#: WGPU_IL_FAR_THIN=1 (an A/B for a GPU, off by default): a light view the shared trace budget
#: thins FAR_THIN_AT times or more (lights/trace_budget.py: it carries ~1/8 of the frame's light power
#: or less) gathers its far field at half its kind's C per side, when the far field comes from
#: its blocked-IL trace (far_field_fused), which then walks a quarter of its coarse VPLs. After
#: the budget the fused far field still walks every view's 2C² coarse VPLs (cornell4: 2,304 a
#: pixel; thin: 1,536). Lavapipe, cornell4 128² against every VPL traced: 0.32x per-light's
#: segments instead of 0.37x, indirect rel. RMSE 0.0241 instead of 0.0205, energy 99.44 %
#: instead of 100.00 % (benchmarks/results/trace-budget-lavapipe-2026-12-17.md); what it saves
#: in time waits for the H100 (benchmarks/gpu_session8.sh)
FAR_THIN = os.environ.get("WGPU_IL_FAR_THIN", "") not in ("", "0")
FAR_THIN_AT = 8


def view_far_thinned(ctx) -> bool:
    """The light view of `ctx` gathers its far field at half its kind's C (FAR_THIN)."""
    return (FAR_THIN and ctx.trace_thinning >= FAR_THIN_AT
            and getattr(ctx.light_kind, "far_divisor", 1) == 1
            and far_field_fused(ctx.settings, ctx.light_shadowed))


def view_far_shape(ctx) -> tuple[int, int]:
    """(C, q) of the far field of the light view of `ctx`."""
    return far_field_shape(ctx.settings, ctx.light_kind, view_far_thinned(ctx))


#: the frame's buffer of the coarse VPLs' records (Textures.buffer): FarVplMapPass writes them
#: beside the coarse map, the far field and the blocked IL read them
COARSE_VPLS = "vplfar.records"
#: the records fit a uniform binding up to WebGPU's default maxUniformBufferBindingSize (64 KiB:
#: 2C² × 48 B for C ≤ 16, the default far_vpls); more are read as storage. A uniform array read
#: at the same index by every invocation is a constant-cache broadcast on NVIDIA, and on
#: lavapipe a vector gather, where a storage load is a loop over the SIMD lanes (Mesa 22.3
#: lp_bld_nir_soa.c emit_load_mem): the far field at 320×256 took 290 ms with storage records
#: against 180 ms with the map's textures (cornell, C = 16)
UNIFORM_RECORDS_BYTES = 65536


def coarse_vpl_count(far_size: int) -> int:
    return 2 * far_size ** 2


def coarse_vpl_records(ctx, far_size: int):
    """The frame's buffer of the 2C² coarse VPL records (gpu.layouts.COARSE_VPL_RECORD), C =
    `far_size`: the same buffer for the pass that writes them and those that read them."""
    return ctx.textures.buffer(COARSE_VPLS, coarse_vpl_count(far_size) * COARSE_VPL_RECORD.size)


def records_in_uniform(far_size: int) -> bool:
    return coarse_vpl_count(far_size) * COARSE_VPL_RECORD.size <= UNIFORM_RECORDS_BYTES


def records_binding(far_size: int, cpu: bool) -> str:
    """How the passes that gather the coarse VPLs bind them: "uniform" (the records as a uniform
    array, when they fit one), else "storage" (the records as storage) on a GPU, "map" (the
    coarse map's textures, the same values) on a CPU adapter: lavapipe's storage loads loop over
    the SIMD lanes one by one (the far field at 320×256, C = 32: 690 ms of CPU with storage
    records against 450 ms with the map's textures)."""
    if STORAGE_RECORDS and not cpu:
        return "storage"
    if records_in_uniform(far_size):
        return "uniform"
    return "map" if cpu else "storage"


#: WGPU_IL_STORAGE_RECORDS=1 (a GPU's A/B): storage records even where a uniform array fits. The
#: far field reads record i in every invocation at once (a constant-cache broadcast), but the
#: blocked IL's lanes read different records (a lane without a kernel skips ahead; the deferred
#: units each lane's own), which an NVIDIA constant cache serves one address at a time
STORAGE_RECORDS = os.environ.get("WGPU_IL_STORAGE_RECORDS", "") not in ("", "0")


#: records_binding → the WGSL that reads the coarse VPLs (<coarse_vpls>)
RECORD_SOURCES = {"uniform": "common/coarse_vpl_buffer.wgsl",
                  "storage": "common/coarse_vpl_buffer.wgsl", "map": "common/coarse_vpl_map.wgsl"}
#: the coarse map's textures by the names the "map" binding declares
MAP_TEXTURES = {"far_position": "vplfar.position", "far_normal": "vplfar.normal",
                "far_flux_map": "vplfar.flux"}
#: (C, binding) → the bind group the readers bind the records in (made once: pipelines made
#: later reuse the same layouts, gpu.bindings.compute_pipelines)
_RECORD_GROUPS: dict[tuple[int, str], Group] = {}


class CoarseVplRecords:
    """How a pass reads the coarse VPLs: `group`, their own bind group, as records_binding says
    (a uniform array of the 2C² records, storage, or the map's textures), and `includes`, the
    WGSL that reads them (<coarse_vpls>: coarse_vpl and coarse_record either way). Their own
    group, not bindings of the pass's group 0: lavapipe (Mesa 22.3) crashed running the far
    field with the uniform array in group 0 beside `params` (not as group 2)."""

    def __init__(self, far_size: int, cpu: bool):
        self.count = coarse_vpl_count(far_size)
        self.far_size = far_size
        self.binding = records_binding(far_size, cpu)
        self.includes = {"coarse_vpls": RECORD_SOURCES[self.binding]}
        self.group = _RECORD_GROUPS.get((far_size, self.binding))
        if self.group is None:
            record = COARSE_VPL_RECORD
            declarations = {
                "uniform": (Uniform("coarse_vpls", f"array<{record.name}, {self.count}>",
                                    size=self.count * record.size),),
                "storage": (Storage("coarse_vpls", f"array<{record.name}>"),),
                "map": tuple(Texture(name) for name in MAP_TEXTURES)}[self.binding]
            self.group = _RECORD_GROUPS[(far_size, self.binding)] = Group(
                declarations, "coarse VPL records")
        self._bound = (None, None)  # (what it binds, its bind group)

    def bind_group(self, device, ctx, buffer=None):
        """The bind group of the frame's coarse VPLs (`buffer`: these records instead), made
        again only when the buffer or the textures are new."""
        if self.binding == "map":
            key = ctx.textures.generation()
            resources = {name: ctx.textures[texture] for name, texture in MAP_TEXTURES.items()}
        else:
            key = buffer if buffer is not None else coarse_vpl_records(ctx, self.far_size)
            resources = {"coarse_vpls": {"buffer": key, "offset": 0,
                                         "size": self.count * COARSE_VPL_RECORD.size}}
        if self._bound[0] != key:
            self._bound = (key, self.group.bind_group(device, resources))
        return self._bound[1]


def far_vpl_evaluations(settings, light_kind=None, thin: bool = False) -> int:
    """Coarse VPLs the far field of one view of `light_kind` visits per frame: 2C² per ¼-res
    pixel (two orientation groups per cluster; an empty group B costs a record load, not an
    evaluation); `thin`: a thinned view's (view_far_thinned)."""
    far = far_field_size(settings.width, settings.height)
    return far[0] * far[1] * 2 * far_field_shape(settings, light_kind, thin)[0] ** 2


class NearUpsamplePass(BilateralUpsamplePass):
    """il="hybrid": the near field (the kernel's IL) upsampled as in the other modes, into
    il.near_upsampled; the far-field upsampler adds the far field into il.upsampled. Timed as
    "upsample", as the IL upsampling of the other modes."""

    source, target = "il.lowres", "il.near_upsampled"
    outputs = (Output(target, "rgba32float", "full"),)


class FarVplMapPass(ComputePass):
    """The coarse VPL map, 2C×C: each cluster of q×q texels of the fine VPL map (the one the
    kernel gathers, ctx.vpls) as up to two VPLs, one per orientation group of its texels'
    normals (far_vpl_split.wgsl says how and why): summed flux and area, flux-weighted normal,
    the position snapped to the group's texel nearest its flux-weighted mean. The same VPLs go
    to their records (COARSE_VPLS), which the far field and the blocked IL read."""

    name = "far_vpl_map"
    shader = "far_vpl_split.wgsl"
    workgroup = 8  # far_vpl_split.wgsl's LANES (64): one workgroup per cluster
    uses_frame = False
    #: one instance per light kind: its views' C (LightKind.far_divisor); the 2C×C map fills the
    #: top left of the frame's vplfar.* textures (sized for a whole light's C)
    light_dependent = True
    bindings = (Texture("fine_position"), Texture("fine_normal"), Texture("fine_flux"),
                StorageTexture("vpl_position"), StorageTexture("vpl_normal"),
                StorageTexture("vpl_flux"),
                Storage("coarse_vpls", f"array<{COARSE_VPL_RECORD.name}>", rw=True))
    outputs = (
        Output("vplfar.position", "rgba32float", "far_vpl"),
        Output("vplfar.normal", "rgba32float", "far_vpl"),
        Output("vplfar.flux", "rgba32float", "far_vpl"),
    )

    @staticmethod
    def key(settings):
        return far_field_shape(settings)

    def __init__(self, gpu, settings, light_kind=None):
        self.far_shape = far_field_shape(settings, light_kind)
        self._shaped: dict[tuple, object] = {}
        super().__init__(gpu, settings, light_kind)

    def constants(self, settings):
        far_size, cluster = self.far_shape
        return {"FAR_SIZE": far_size, "CLUSTER": cluster}

    def pipeline_for(self, shape):
        """The pipeline of far-field shape `shape` (a thinned view's: view_far_shape)."""
        if shape == self.far_shape:
            return self.pipeline
        pipeline = self._shaped.get(shape)
        if pipeline is None:
            pipeline = self._shaped[shape] = compute_pipelines(
                self.device, self.shader, {0: self.group}, WORKGROUP=self.workgroup,
                FAR_SIZE=shape[0], CLUSTER=shape[1])["main"]
        return pipeline

    def record(self, encoder, ctx):
        t = ctx.textures
        prefix, _ = ctx.vpls
        shape = view_far_shape(ctx)
        bg = self.bind((ctx.generation, prefix), {
            "fine_position": t[f"{prefix}.position"], "fine_normal": t[f"{prefix}.normal"],
            "fine_flux": t[f"{prefix}.flux"], "vpl_position": t["vplfar.position"],
            "vpl_normal": t["vplfar.normal"], "vpl_flux": t["vplfar.flux"],
            "coarse_vpls": coarse_vpl_records(ctx, shape[0])})
        # one 8×8 workgroup per cluster (far_vpl_split.wgsl): far_size² workgroups
        far_size = shape[0] * self.workgroup
        self.dispatch(encoder, ctx, bg, far_size, far_size, pipeline=self.pipeline_for(shape))


class FarFieldPass(ComputePass):
    name = "far_field"
    shader = "far_field.wgsl"
    # params.size: far-field w, h, full w, h; params.scale: full-res pixels per far-field pixel,
    # d_min², the fine VPL map's side (the one the near-field kernel gathers)
    bindings = (Uniform("params", IL_PARAMS, dynamic=True), Texture("fine_flux"),
                Texture("fine_normal"), StorageTexture("far_out"))
    #: the bind group of the coarse VPL records (CoarseVplRecords)
    records_group = 2
    outputs = (Output("il.far_lowres", "rgba32float", "far_il"),)
    #: one instance per light kind, for its views' C (LightKind.far_divisor)
    light_dependent = True

    @staticmethod
    def key(settings):
        return (settings.kernel, *far_field_shape(settings))

    def constants(self, settings):
        far_size, cluster = self.far_shape
        return {"KERNEL_SIZE": settings.kernel, "FAR_SIZE": far_size, "CLUSTER": cluster}

    def __init__(self, gpu, settings, light_kind=None):
        self.far_shape = far_field_shape(settings, light_kind)
        self.records = CoarseVplRecords(self.far_shape[0], gpu.info.get("adapter_type") == "CPU")
        super().__init__(gpu, settings, light_kind)
        self.far_size = self.far_shape[0]

    def extra_groups(self, settings):
        return {self.records_group: self.records.group}

    def extra_includes(self, settings):
        return self.records.includes

    def record(self, encoder, ctx):
        """Weighs the coarse VPLs by the fine VPLs of ctx.vpls, the map the kernel gathers
        (nothing where the view's blocked-IL trace writes its far field: far_field_fused)."""
        if far_field_fused(ctx.settings, ctx.light_shadowed):
            return
        t, full_size = ctx.textures, ctx.full
        low_size = ctx.sizes["far_il"]
        prefix, side = ctx.vpls
        d_min = ctx.settings.d_min
        params = self.param_slot(ctx, (low_size, full_size, d_min, side), lambda: IL_PARAMS.pack(
            size=[*low_size, *full_size],
            scale=[*receiver_step(low_size, full_size), d_min ** 2, side], rows=[0, 0, 1, 1]))
        bg = self.bind((ctx.generation, prefix), {
            "params": ctx.uniforms, "fine_flux": t[f"{prefix}.flux"],
            "fine_normal": t[f"{prefix}.normal"],
            "far_out": t["il.far_lowres"]})
        records = self.records.bind_group(self.device, ctx)
        self.dispatch(encoder, ctx, bg, *low_size, (params,), {self.records_group: records})


class FarUpsamplePass(ComputePass):
    """il.upsampled = il.near_upsampled + bilateral upsampling of il.far_lowres (the same
    weights as the IL upsampler, passes/upsample.py)."""

    name = "far_upsample"
    shader = "far_upsample.wgsl"
    bindings = (Uniform("params", UPSAMPLE_PARAMS, dynamic=True), Texture("lowres"),
                Texture("near_field"),
                StorageTexture("upsampled_out"))
    outputs = (Output("il.upsampled", "rgba32float", "full"),)

    def record(self, encoder, ctx):
        t, low, full = ctx.textures, ctx.sizes["far_il"], ctx.full
        params = self.param_slot(ctx, (low, full), lambda: UPSAMPLE_PARAMS.pack(
            size=[*low, *full], weights=[NORMAL_POWER, DEPTH_SHARPNESS, MIN_WEIGHT, 0]))
        bg = self.bind(ctx.generation, {"params": ctx.uniforms, "lowres": t["il.far_lowres"],
                                        "near_field": t["il.near_upsampled"],
                                        "upsampled_out": t["il.upsampled"]})
        self.dispatch(encoder, ctx, bg, *full, (params,))
