"""Lights as a model: each light kind maps a scene light to its uniforms (one typed struct per
kind, layouts.SPOT_LIGHT / DIRECTIONAL_LIGHT / POINT_LIGHT, as pygfx does) and to its RSM
projection(s); its WGSL (the `<light>` include of the RSM, shadow-map and direct-light passes:
`wgsl/lights/<kind>.wgsl`, or any absolute path) aliases the struct to LightUniforms and defines
the kind's radiometry: cone_falloff, sample_light, view_scale, rsm_texel_measure,
shadow_segment_end. No shader branches on the light's type.

Every kind's struct begins with layouts.LIGHT_VIEW_FIELDS (projection, RSM texel measures,
shadow offsets), so the passes that need only the light's view (IL gather, blocked IL) bind
any kind's buffer as `LightView` and do not depend on the kind.

The kinds are a registry (`register_light_kind`, `unregister_light_kind`): the built-in spot,
directional and point lights are registered below, and a kind added from outside the package
the same way (examples/add_light_kind.py, tested by tests/test_example_light_kind.py). Every
place that looks at a light's type goes through `light_kind`; per-kind knowledge lives in the
LightKind's fields.
"""

from __future__ import annotations

import itertools
import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.projection import (
    CUBE_FACES,
    LightProjection,
    cube_face_projection,
    directional_projection,
    spot_projection,
    unit_direction,
)
from ..errors import SceneError, WgpuIlError
from ..gpu import layouts, shaders
from ..gpu.layouts import DIRECTIONAL_LIGHT, LIGHT_VIEW_FIELDS, POINT_LIGHT, SPOT_LIGHT, Struct
from ..gpu.uniforms import SLOT_ALIGNMENT
from ..scene import DirectionalLight, PointLight, SpotLight, check_spot_cone
from .specs import DIRECTIONAL_SPEC, POINT_SPEC, SPOT_SPEC, LightSpec

#: normal offset of the shadow lookup, in shadow-map texels (direct.wgsl scales it by slope).
#: The offset also moves shadow edges: Cornell 256² direct rel. RMSE against the path tracer at
#: a 1024² (2048²) shadow map is 0.034 (0.022) at 1.5 texels, 0.030 (0.019) at 0.75, 0.0297
#: (0.0185) at 0.5; the tangent-plane PCF taps and the map's slope bias keep acne away
SHADOW_NORMAL_OFFSET = 0.5
#: PCF filter radius in world units at the receiver: one texel side of a map of this size (for a
#: spot, proportional to the receiver's distance along the light's axis, as a texel is), so the
#: penumbra is the same whatever `shadow_map_size` is: ~0.4 mm on the Cornell box's floor. The
#: point light casts hard shadows, so PCF only anti-aliases: Cornell 128² direct rel. RMSE
#: against exact ray casting (benchmarks/fidelity_measure.py) at S = 2048 is 0.014 without PCF,
#: 0.032 with a 1024-texel radius, 0.017 with this one. (A fraction of the scene's size fails on
#: scenes with a large ground plane: 4 cm on a 20 m plane.) A map coarser than this widens the
#: radius to 0.35 of one of its own texels (direct.wgsl). The reference's point-like spot casts
#: hard shadows, so less filtering is closer to it: at S = 1024 the floor at 0.35 texels gives
#: 0.0290, at 0.5 0.0301, at 0.75 0.0335, and one bilinear tap alone 0.0285; 0.35 keeps the
#: 3×3 taps that anti-alias the edge within a texel.
PCF_REFERENCE_SIZE = 4096


def pcf_radius(texel_side: float, rsm_size: int) -> float:
    """The PCF radius in the units of LightView.rsm.z (texel_side of an rsm_size map)."""
    return texel_side * rsm_size / PCF_REFERENCE_SIZE


#: one number per LightKind made (LightKind.key)
_kind_serials = itertools.count()


@dataclass(frozen=True)
class LightKind:
    name: str
    scene_type: type              # the scene's light class
    struct: Struct                # its uniforms (starts with LIGHT_VIEW_FIELDS)
    #: the <light> include: a path under wgsl/ ("lights/<name>.wgsl"), or an absolute path (a
    #: kind added outside the package: shaders.read)
    shader: str
    #: (light, scene bounds, RSM size, lights.near_plane.NearGeometry or None) → list of RSM
    #: projections (one for spot and directional; six for a cube)
    projections: Callable[..., list[LightProjection]]
    #: (light, projection) → the kind's own fields of `struct` (besides the view's)
    fields: Callable[..., dict]
    #: il="hybrid": each of the kind's views has far_vpls / far_divisor coarse VPLs per side
    #: (passes/far_field.py far_field_shape), so that a light of several views does not pay
    #: for the far field of each as if it were a whole light (POINT says why)
    far_divisor: int = 1
    #: each of the kind's views rasterises its shadow map at shadow_map_size / this per side,
    #: into the top left of the frame's map (light.shadow.w: the share of the map's side its
    #: lookups scale to; POINT says why)
    shadow_map_divisor: int = 1
    #: (light, projection) → the luminance of the radiant flux the light sends into that view
    #: (W, Rec. 709 weights): what the views of a frame share its trace budget by
    #: (lights/trace_budget.py)
    view_power: Callable[..., float] = lambda light, projection: 0.0
    #: (mi, light) → the Mitsuba emitter dict that lights as this kind does, for the path-traced
    #: reference (fidelity/mitsuba_scene.py light_dict). None: the built-in kinds' emitters are
    #: the reference's own (their glTF falloffs as Python plugins: mitsuba_scene.EMITTERS); a
    #: kind from outside without one has no reference (a one-line error says so)
    mitsuba: Callable[..., dict] | None = None
    #: (light, what) → None, or a SceneError whose message begins with `what` (the light's
    #: name): the kind's own checks of a light's values (its cone), which core.numeric.check_light
    #: runs after its shared ones (colour × intensity, position, direction, range) at load and
    #: where view_uniforms packs values no frame has rendered (an edit between frames too)
    check: Callable[..., None] | None = None
    #: the kind's light as text (`--light type:…`) and as a mapping (a batch spec's light):
    #: lights.specs.LightSpec; None: the Python API only
    spec: LightSpec | None = None

    def __post_init__(self):
        # what caches of pipelines and packed uniforms key a kind by: its name alone would let
        # another kind registered under an unregistered kind's name reuse the old one's passes
        object.__setattr__(self, "key", (self.name, next(_kind_serials)))

    def pack(self, light, projection: LightProjection, rsm_size: int,
             shadow_map_size: int) -> np.ndarray:
        """The uniform buffer contents for `light` seen through `projection`: an rsm_size² RSM
        and the direct light's own shadow_map_size² shadow map (passes/shadow_map.py), both
        through the same projection."""
        side = projection.texel_side
        drawn = max(1, shadow_map_size // self.shadow_map_divisor)  # the view's own map side
        return self.struct.pack(
            clip_from_world=projection.clip_from_world,
            rsm=[rsm_size, 1 / rsm_size, side, projection.texel_area],
            shadow=[SHADOW_NORMAL_OFFSET, side * rsm_size / drawn,
                    pcf_radius(side, rsm_size), drawn / shadow_map_size],
            **self.fields(light, projection))


def inverse_range(light) -> float:
    """position.w of a spot or point light's uniforms: 1 / glTF `range` (0: unlimited), for
    the smooth cutoff clamp(1 − (d/range)⁴, 0, 1)² (common/lighting.wgsl range_window)."""
    r = getattr(light, "range", None)
    return 0.0 if r is None or not r > 0 or not np.isfinite(r) else 1.0 / float(r)


def _spot_fields(light: SpotLight, projection: LightProjection) -> dict:
    cos_i, cos_o = np.cos(light.inner_cone_angle), np.cos(light.outer_cone_angle)
    return dict(position=[*light.position, inverse_range(light)],
                direction=[*unit_direction(light), 0.0], radiant=[*light.radiant_color, 0.0],
                cone=[cos_i, cos_o, 1 / max(1e-3, cos_i - cos_o), projection.tan_half_fov])


def _directional_fields(light: DirectionalLight, projection: LightProjection) -> dict:
    return dict(direction=[*unit_direction(light), 0.0], radiant=[*light.radiant_color, 0.0])


#: Rec. 709 luminance weights (common/orientation_groups.wgsl `luminance`)
LUMINANCE = (0.2126, 0.7152, 0.0722)


def luminance(rgb) -> float:
    return float(sum(w * float(c) for w, c in zip(LUMINANCE, rgb)))


def _spot_power(light: SpotLight, projection: LightProjection) -> float:
    """I·∫ falloff dΩ over the outer cone, with spot.wgsl's falloff t² where t = (cos α −
    cos_o) / max(1e-3, cos_i − cos_o) clamped to [0, 1]: with u = cos α and w that width,
    2π·(w/3 + 1 − cos_o − w), or 2π·(1 − cos_o)³ / (3w²) where t never reaches 1."""
    cos_i, cos_o = np.cos(light.inner_cone_angle), np.cos(light.outer_cone_angle)
    w = max(1e-3, cos_i - cos_o)
    cone = w / 3 + (1 - cos_o - w) if cos_o + w <= 1 else (1 - cos_o) ** 3 / (3 * w * w)
    return luminance(light.radiant_color) * 2 * np.pi * float(cone)


def _directional_power(light: DirectionalLight, projection: LightProjection) -> float:
    """E × the area of the orthographic view fitted to the scene's bounds (its RSM's side
    in metres, squared)."""
    side = projection.resolution * projection.texel_side
    return luminance(light.radiant_color) * side * side


def _point_face_power(light: PointLight, projection: LightProjection) -> float:
    """I·4π/6: a face sees a sixth of the sphere."""
    return luminance(light.radiant_color) * 4 * np.pi / 6


SPOT = LightKind("spot", SpotLight, SPOT_LIGHT, "lights/spot.wgsl",
                 lambda light, bounds, r, near=None: [spot_projection(light, bounds, r, near)],
                 _spot_fields, view_power=_spot_power, check=check_spot_cone, spec=SPOT_SPEC)
DIRECTIONAL = LightKind("directional", DirectionalLight, DIRECTIONAL_LIGHT,
                        "lights/directional.wgsl",
                        lambda light, bounds, r, near=None: [directional_projection(light, bounds,
                                                                                    r)],
                        _directional_fields, view_power=_directional_power,
                        spec=DIRECTIONAL_SPEC)



def _point_projections(light: PointLight, bounds, resolution: int,
                       near=None) -> list[LightProjection]:
    return [cube_face_projection(light, bounds, resolution, face, near)
            for face in range(len(CUBE_FACES))]


def _point_fields(light: PointLight, projection: LightProjection) -> dict:
    axis, sign = CUBE_FACES[projection.face]
    direction = [0.0, 0.0, 0.0, float(axis)]
    direction[axis] = sign
    return dict(position=[*light.position, inverse_range(light)], direction=direction,
                radiant=[*light.radiant_color, 0.0])


#: a point light: six faces, each rendered as one light view (shadow map, RSM, IL, blocked IL)
#: of a 90° square perspective; the face's `<light>` lights only the directions whose major
#: axis is its own (wgsl/lights/point.wgsl), so the six faces partition the sphere.
#: far_divisor 2: each face's far field has C/2 coarse VPLs per side, six faces 1.5× a spot's
#: C² (at C, 6×: on the H100 the point light's far field took 4.17 ms and its blocked IL, whose
#: far segments follow the coarse VPLs, 9.26 ms, against a spot's 0.53 and 1.40). A face spans
#: 90°, the Cornell spot's view 120°: per unit of its image plane C/2 is 0.75× the spot's
#: density. Point-lit Cornell at 160×128 against the full gather (every RSM texel, no shadows):
#: rel. RMSE 0.143 at C, 0.146 at C/2 (0.168 at C/4); energy 99.3 %, 97.8 % (93.9 %).
#: shadow_map_divisor 2: each face's shadow map is S/2 per side (six faces 1.5× a spot's S²
#: texels): the raster is output-bound on the H100, 0.15 ms a 1024² view (0.91 ms of a point
#: light's frame), and a face spans 90° where the Cornell spot's map spans 120°. Point-lit
#: Cornell at 192×160 against the traced (exact) direct light: rel. RMSE 0.0124 with S per face,
#: 0.0149 with S/2; lit/shadowed agreement 99.66 %, 99.56 %
POINT = LightKind("point", PointLight, POINT_LIGHT, "lights/point.wgsl", _point_projections,
                  _point_fields, far_divisor=2, shadow_map_divisor=2,
                  view_power=_point_face_power, spec=POINT_SPEC)

#: scene light class → its kind: the one place a light's type is looked at (light_kind). Kept
#: by register_light_kind / unregister_light_kind
LIGHT_KINDS: dict[type, LightKind] = {}

#: bytes of one light view's uniforms as the passes bind them: every kind's struct must fit
#: (register_light_kind refuses a larger one). Fixed rather than the largest registered struct:
#: the passes' binding declarations are made at import (passes/direct.py, rsm.py, gpu/scene.py),
#: before a kind from outside the package is registered, and the frame's uniform slots are
#: SLOT_ALIGNMENT apart anyway (gpu/uniforms.py), so a binding this wide always lies inside the buffer
UNIFORM_BYTES = SLOT_ALIGNMENT

#: changes with every registration: caches keyed by the lights' identity (frame.plan.LightPlans)
#: add it, so a light whose kind was unregistered is looked up (and refused) again
_registry_version = 0


def registry_version() -> int:
    return _registry_version


def register_light_kind(kind: LightKind) -> LightKind:
    """Make `kind` the kind of `kind.scene_type` lights (and of their subclasses): the renderer,
    the loader's `light=` check and the `<layouts>` include (its struct) then know it. A
    ValueError for a kind that cannot work: a struct that does not begin with
    layouts.LIGHT_VIEW_FIELDS or is wider than UNIFORM_BYTES, a name or struct name another
    kind has (the name is in pass labels and messages, the struct's in the WGSL), a spec type
    another kind's has (any case) or a spec that cannot be read (LightSpec.problems), a scene
    type another kind has, a missing absolute shader file."""
    global _registry_version
    problems = []
    if list(kind.struct.fields[:len(LIGHT_VIEW_FIELDS)]) != list(LIGHT_VIEW_FIELDS):
        problems.append(f"its struct {kind.struct.name} must begin with "
                        "layouts.LIGHT_VIEW_FIELDS")
    if kind.struct.size > UNIFORM_BYTES:
        problems.append(f"its struct {kind.struct.name} is {kind.struct.size} bytes, more "
                        f"than the {UNIFORM_BYTES} a light view's slot holds")
    if kind.spec is not None:
        problems += kind.spec.problems()
    for other in LIGHT_KINDS.values():
        if other is kind:
            continue
        if other.name == kind.name:
            problems.append(f"the name {kind.name!r} is taken ({other.scene_type.__name__}'s kind)")
        if (kind.spec is not None and other.spec is not None
                and other.spec.type.lower() == kind.spec.type.lower()):
            problems.append(f"the light spec type {kind.spec.type!r} is taken "
                            f"({other.name!r}'s)")
        if other.struct.name == kind.struct.name and other.struct is not kind.struct:
            problems.append(f"the struct name {kind.struct.name} is taken ({other.name!r}'s)")
    if kind.scene_type in LIGHT_KINDS and LIGHT_KINDS[kind.scene_type] is not kind:
        problems.append(f"{kind.scene_type.__name__} already has the kind "
                        f"{LIGHT_KINDS[kind.scene_type].name!r} (unregister it first)")
    if Path(kind.shader).is_absolute() and not Path(kind.shader).is_file():
        problems.append(f"its shader {kind.shader} does not exist")
    if problems:
        raise ValueError(f"light kind {kind.name!r}: " + "; ".join(problems))
    layouts.declare_struct(kind.struct)
    LIGHT_KINDS[kind.scene_type] = kind
    shaders.clear_cache()  # sources loaded before declared the structs known then
    _registry_version += 1
    return kind


def unregister_light_kind(kind: LightKind | str) -> None:
    """Forget a kind (a LightKind or its name); its lights are then an unsupported type."""
    global _registry_version
    name = kind if isinstance(kind, str) else kind.name
    for cls, each in list(LIGHT_KINDS.items()):
        if each.name == name:
            del LIGHT_KINDS[cls]
            if all(other.struct is not each.struct for other in LIGHT_KINDS.values()):
                layouts.forget_struct(each.struct)  # (unless another kind shares it)
            shaders.clear_cache()
    _registry_version += 1


def light_type_names() -> list[str]:
    """The registered scene light classes' names (for messages naming what is supported)."""
    return [k.scene_type.__name__ for k in LIGHT_KINDS.values()]


for _kind in (SPOT, POINT, DIRECTIONAL):  # the order messages and --help list them in
    register_light_kind(_kind)


#: the entry-point group through which an installed package adds light kinds, each entry a
#: module that registers its kinds when imported, a LightKind, or a function that registers or
#: returns them:
#:   [project.entry-points."wgpu_il.light_kinds"]
#:   linear-spot = "my_package.linear_spot"
#: The command line, run_batch and every batch worker (a spawned process or a Ray actor, which
#: imports nothing the parent registered by hand) load them: load_light_kind_plugins
PLUGIN_GROUP = "wgpu_il.light_kinds"
_plugins_loaded = False
#: the message of the plugin that failed to load, said again by every later call: the plugins
#: after it never loaded, so a second run_batch() in the same process would go on without them
_plugin_failure: str | None = None


def light_kind_plugins_loaded() -> bool:
    """True once load_light_kind_plugins() loaded them all in this process (a later call
    returns at once); False before, and after a failure (each call raises it again)."""
    return _plugins_loaded and _plugin_failure is None


def load_light_kind_plugins() -> None:
    """Load the installed packages' light kinds (PLUGIN_GROUP), once per process. A plugin that
    fails to load is a one-line WgpuIlError naming it and its package: a kind half there would
    turn its lights into 'unsupported' errors in some processes and not in others."""
    global _plugins_loaded, _plugin_failure
    if _plugin_failure is not None:
        raise WgpuIlError(_plugin_failure)
    if _plugins_loaded:
        return
    _plugins_loaded = True
    from importlib.metadata import entry_points

    for entry in entry_points(group=PLUGIN_GROUP):
        package = f" (package {entry.dist.name})" if getattr(entry, "dist", None) else ""
        try:
            _load_plugin(entry.load())
        # any failure of outside code, said in one line; SystemExit too (a module that parses
        # sys.argv when imported ended the command silently, with its own exit status)
        except (Exception, SystemExit) as e:  # noqa: BLE001
            text = " ".join(str(e).split()) or type(e).__name__
            _plugin_failure = (f"light kind plugin {entry.name!r} = {entry.value!r}{package} "
                               f"failed to load: {type(e).__name__}: {text}; fix or uninstall it")
            raise WgpuIlError(_plugin_failure) from None


def _load_plugin(loaded) -> None:
    """Register what an entry point names: a module has registered its kinds when imported; a
    LightKind, or a function's returned LightKind(s), are registered here. Anything else (its
    LightSpec, say) is refused: passed over, its lights were 'not of the form' errors."""
    if isinstance(loaded, types.ModuleType):
        return
    if callable(loaded) and not isinstance(loaded, LightKind):
        name = getattr(loaded, "__name__", type(loaded).__name__)
        loaded = loaded()  # it registers, or returns its kinds
        if loaded is None:
            return
        what = f"its function {name}() returned"
    else:
        what = "it names"
    kinds = list(loaded) if isinstance(loaded, (list, tuple)) else [loaded]
    if not kinds or not all(isinstance(k, LightKind) for k in kinds):
        raise TypeError(f"{what} a {type(loaded).__name__}, not a LightKind: an entry point "
                        "names a module that registers its kinds, a LightKind, or a function "
                        "that registers or returns them")
    for kind in kinds:
        register_light_kind(kind)  # (a kind registered already: nothing new)


def light_spec(type_name: str) -> LightSpec | None:
    """The text and mapping form of the registered kind whose spec is named `type_name`
    (any case), or None."""
    wanted = str(type_name).strip().lower()
    for kind in LIGHT_KINDS.values():
        if kind.spec is not None and kind.spec.type.lower() == wanted:
            return kind.spec
    return None


def light_specs() -> list[LightSpec]:
    """Every registered kind's text and mapping form, in registration order."""
    return [k.spec for k in LIGHT_KINDS.values() if k.spec is not None]


def light_kind(light) -> LightKind:
    for cls in type(light).__mro__:
        if cls in LIGHT_KINDS:
            return LIGHT_KINDS[cls]
    raise SceneError(f"unsupported light type {type(light).__name__}; supported: "
                     f"{', '.join(light_type_names())} (lights.register_light_kind adds a kind)")


def light_projection(light, bounds, resolution: int) -> LightProjection:
    """The RSM projection of `light`: its kind's first projection."""
    return light_kind(light).projections(light, bounds, resolution)[0]
