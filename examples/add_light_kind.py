"""Adding a light kind: one Python module (this file), one WGSL file (linear_spot.wgsl, next
to it) and one registry line (`register_light_kind(LINEAR_SPOT)` below), nothing in wgpu_il.

The new kind, `LinearSpotLight`, is Mitsuba 3's built-in `spot` emitter (src/emitters/spot.cpp,
`falloff_curve`): a point light of radiant intensity I (the `intensity` × `color`, W/sr per
channel in the renderer's units, as SpotLight's candela) at the centre of its beam, whose
falloff is linear in the ANGLE α between the light's axis and the direction to the lit point:

    f(α) = 1                                     for α ≤ beam_width
         = (cutoff_angle − α) / (cutoff_angle − beam_width)   for beam_width < α < cutoff_angle
         = 0                                     for α ≥ cutoff_angle

(Mitsuba takes both angles in degrees and defaults beam_width to ¾ of cutoff_angle; here they
are radians, with the same default.) glTF's spot (the built-in SpotLight) is another curve: t²
with t linear in cos α between the cones; at the middle of a 15°–35° ramp it is 0.35 where this
one is 0.5. A Mitsuba scene's `spot` emitter and this kind light a surface alike:
E = I·f(α)·cos θ / d², L = ρ/π·E for a diffuse surface of albedo ρ.

Its flux into the cone (`view_power`, the share of the frame's trace budget its view gets:
lights/trace_budget.py), in closed form, with c the cutoff and b the beam width:

    Φ = I·2π ∫₀^c f(α) sin α dα = I·2π·(1 − (sin c − sin b) / (c − b))

(∫_b^c (c − α) sin α dα = (c − b)·cos b − (sin c − sin b), integrating by parts), which tends to
the uniform cone's I·2π·(1 − cos b) as c → b.

    python examples/add_light_kind.py [WIDTH HEIGHT]

renders a plane lit by a LinearSpotLight from 2 m above and prints how far the direct light is
from the closed form E above, how far it would be with glTF's falloff, the flux its RSM
reflects against ρ·Φ and, where Mitsuba is installed, how far it is from Mitsuba's own `spot`
emitter (the kind's `mitsuba` entry: the path-traced reference, wgpu_il.fidelity, uses it).

Its `SPEC` gives it a text form, `--light linear-spot:PX,PY,PZ:TX,TY,TZ:INTENSITY[:CUTOFF_DEG
[:BEAM_DEG]]`, and a batch spec's `{"type": "linear-spot", ...}`. The command line and batch
workers know it once it is installed: a package whose pyproject names this module as an entry
point, `[project.entry-points."wgpu_il.light_kinds"]` `linear-spot = "my_package.add_light_kind"`
(tests/test_light_kind_plugins.py installs it so and renders both forms).

How it is tested: tests/test_example_light_kind.py imports this file, registers the kind,
renders it on lavapipe against the closed form per pixel (shadow-mapped, traced, behind a
blocker), alone and together with a built-in spot in one frame, against Mitsuba's `spot`
emitter, checks view_power against a numeric integral of f and the RSM's flux, and that an
unregistered kind's light is a one-line SceneError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wgpu_il.core.projection import spot_projection, unit_direction
from wgpu_il.errors import SceneError
from wgpu_il.gpu.layouts import LIGHT_VIEW_FIELDS, Struct
from wgpu_il.lights.kinds import LightKind, luminance, register_light_kind
from wgpu_il.lights.specs import Field, LightSpec
from wgpu_il.scene import MAX_SPOT_OUTER_CONE

#: a hard edge (beam_width = cutoff_angle) ramps over this many radians: the shader's slope
#: 1 / (cutoff − beam) stays finite (Mitsuba's is infinite there, and its select picks 1 or 0)
HARD_EDGE = 1e-6


def check_angles(light, what: str = "linear spot") -> None:
    """Its angles, when it is made and (the kind's `check`) when a frame packs values edited
    since; colour × intensity, position and direction are core.numeric.check_light's."""
    b, c = light.beam_width, light.cutoff_angle
    if not (0.0 <= b <= c <= MAX_SPOT_OUTER_CONE and c > 0.0):
        raise SceneError(
            f"{what} angles must satisfy 0 ≤ beam_width ≤ cutoff_angle ≤ "
            f"{math.degrees(MAX_SPOT_OUTER_CONE):g}°, cutoff > 0, got beam_width={b:.4g}, "
            f"cutoff_angle={c:.4g} rad")


@dataclass
class LinearSpotLight:
    """Mitsuba 3's `spot` emitter: angles in radians, 0 ≤ beam_width ≤ cutoff_angle ≤ 85° (the
    widest cone one perspective shadow map holds, as SpotLight's outer cone); beam_width None:
    ¾ of cutoff_angle, Mitsuba's default."""

    position: np.ndarray
    direction: np.ndarray
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    intensity: float = 1.0  # radiant intensity at the centre (the renderer's cd, as SpotLight's)
    cutoff_angle: float = math.radians(20.0)
    beam_width: float | None = None
    name: str = "linear spot"

    def __post_init__(self):
        self.position = np.asarray(self.position, np.float64).reshape(3)
        self.direction = np.asarray(self.direction, np.float64).reshape(3)
        self.color = np.asarray(self.color, np.float64).reshape(3)
        if self.beam_width is None:
            self.beam_width = 0.75 * self.cutoff_angle
        check_angles(self)

    @property
    def radiant_color(self) -> np.ndarray:
        return self.color * self.intensity

    @property
    def outer_cone_angle(self) -> float:
        """The cone spot_projection views (its RSM and shadow map): the cutoff."""
        return self.cutoff_angle


def falloff(light: LinearSpotLight, alpha):
    """f(α) of the module docstring (numpy; the shader's cone_falloff)."""
    width = max(light.cutoff_angle - light.beam_width, HARD_EDGE)
    return np.clip((light.cutoff_angle - np.asarray(alpha, np.float64)) / width, 0.0, 1.0)


def cone_integral(light: LinearSpotLight) -> float:
    """2π ∫₀^c f(α) sin α dα in closed form (the module docstring): Φ / I. Written as
    (sin c − sin b)/(c − b) = cos m · sin h / h, m = (c + b)/2, h = (c − b)/2, which stays exact
    as the ramp narrows to a hard edge (h → 0: cos b)."""
    m, h = 0.5 * (light.cutoff_angle + light.beam_width), 0.5 * (light.cutoff_angle - light.beam_width)
    return 2 * math.pi * (1 - math.cos(m) * float(np.sinc(h / math.pi)))


#: its typed uniforms: the light view's fields first (the IL passes bind it as LightView), then
#: its own; declared to the shaders by `#include <layouts>` once registered
LINEAR_SPOT_LIGHT = Struct("LinearSpotLightUniforms", LIGHT_VIEW_FIELDS + [
    ("position", "vec4f"),   # xyz; w: 1 / range, 0: Mitsuba's spot has no range
    ("direction", "vec4f"),  # xyz: unit axis the light travels along
    ("radiant", "vec4f"),    # rgb: colour × intensity at the centre
    ("cone", "vec4f"),       # cutoff (rad), 1 / (cutoff − beam), cos(cutoff), tan(cutoff)
])


def _fields(light: LinearSpotLight, projection) -> dict:
    width = max(light.cutoff_angle - light.beam_width, HARD_EDGE)
    return dict(position=[*light.position, 0.0], direction=[*unit_direction(light), 0.0],
                radiant=[*light.radiant_color, 0.0],
                cone=[light.cutoff_angle, 1.0 / width, math.cos(light.cutoff_angle),
                      projection.tan_half_fov])


def _view_power(light: LinearSpotLight, projection) -> float:
    """The luminance of the flux into its one view, the cutoff cone: I·cone_integral."""
    return luminance(light.radiant_color) * cone_integral(light)


def _mitsuba(mi, light: LinearSpotLight) -> dict:
    """Mitsuba's own `spot` emitter, for the path-traced reference (wgpu_il.fidelity): this kind
    is that emitter, so the reference needs no plugin of ours. Mitsuba takes the angles in
    degrees and shines along the emitter's local +z: to_world looks from the position along
    the axis."""
    p, d = light.position, unit_direction(light)
    up = [0.0, 1.0, 0.0] if abs(d[1]) < 0.9 else [1.0, 0.0, 0.0]
    return {"type": "spot", "intensity": {"type": "rgb", "value": list(light.radiant_color)},
            "cutoff_angle": math.degrees(light.cutoff_angle),
            "beam_width": math.degrees(light.beam_width),
            "to_world": mi.ScalarTransform4f().look_at(origin=list(p), target=list(p + d), up=up)}


def _from_spec(values: dict) -> LinearSpotLight:
    """The light of its text or mapping form (SPEC), angles in degrees as Mitsuba's."""
    direction = np.subtract(values["target"], values["position"])
    if not np.linalg.norm(direction) > 0:
        raise SceneError("a linear spot's target must differ from its position")
    beam = values.get("beam_deg")
    return LinearSpotLight(values["position"], direction, intensity=values["intensity"],
                           color=values.get("color", np.ones(3)),
                           cutoff_angle=math.radians(values["cutoff_deg"]),
                           beam_width=None if beam is None else math.radians(beam))


#: its light as text, `--light linear-spot:0,2,0:0,0,0:10:35:15` (where this module has
#: registered the kind: in the process, or through the `wgpu_il.light_kinds` entry point of an
#: installed package), and as a batch spec's {"type": "linear-spot", "position": ..., ...}
SPEC = LightSpec("linear-spot", (
    Field("position", 3, "PX,PY,PZ"), Field("target", 3, "TX,TY,TZ"),
    Field("intensity", 1, "INTENSITY"),
    Field("cutoff_deg", 1, "CUTOFF_DEG", default=20.0, cli_required=False),
    Field("beam_deg", 1, "BEAM_DEG", default=None, cli_required=False),  # None: ¾ of the cutoff
    Field("color", 3, None, default=None)), _from_spec)

LINEAR_SPOT = LightKind(
    "linear-spot", LinearSpotLight, LINEAR_SPOT_LIGHT,
    str(Path(__file__).resolve().with_name("linear_spot.wgsl")),
    lambda light, bounds, r, near=None: [spot_projection(light, bounds, r, near)],
    _fields, view_power=_view_power, mitsuba=_mitsuba, check=check_angles, spec=SPEC)

register_light_kind(LINEAR_SPOT)  # the one registry line: now a LinearSpotLight renders


def expected_radiance(light: LinearSpotLight, albedo, x, n) -> np.ndarray:
    """ρ/π · I·f(α)·max(0, n·l)/d² at the points x (…×3) of normal n, no shadows."""
    v = light.position - x
    d2 = np.sum(v * v, -1)
    to_light = v / np.sqrt(d2)[..., None]
    axis = light.direction / np.linalg.norm(light.direction)
    alpha = np.arccos(np.clip(np.sum(-to_light * axis, -1), -1.0, 1.0))
    cos_theta = np.maximum(np.sum(n * to_light, -1), 0.0)
    return (np.asarray(albedo) / math.pi * light.radiant_color
            * (falloff(light, alpha) * cos_theta / d2)[..., None])


def plane_scene(light, albedo: float = 0.5, half: float = 10.0):
    """A 20 m plane of albedo `albedo` at y = 0 under `light`, seen from 4 m straight above."""
    from wgpu_il import Camera, Material, Mesh, Scene

    p = [[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]]
    plane = Mesh("plane", positions=p, indices=[[0, 2, 1], [0, 3, 2]])
    camera = Camera.look_at((0, 4, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=60)
    return Scene([plane], [Material("grey", [albedo, albedo, albedo, 1])], [camera], [light],
                 name="linear spot plane")


def main(width: int = 96, height: int = 80):
    from wgpu_il import Renderer

    light = LinearSpotLight(position=[0, 2, 0], direction=[0, -1, 0], intensity=10.0,
                            color=[1.0, 0.8, 0.6], cutoff_angle=math.radians(35),
                            beam_width=math.radians(15))
    scene = plane_scene(light)
    frame = Renderer(width, height, rsm_size=64).render(
        scene, buffers=["rsm.flux", "gbuffer.position", "direct"])
    x = frame.buffers["gbuffer.position"][..., :3].astype(np.float64)
    direct = frame.buffers["direct"][..., :3]
    want = expected_radiance(light, 0.5, x, np.array([0.0, 1.0, 0.0]))
    lit = want[..., 0] > 0.02 * want[..., 0].max()
    error = float((np.abs(direct - want)[lit] / want[lit]).max())
    # glTF's t² falloff with inner = beam, outer = cutoff, for comparison
    d = x - light.position
    cos_alpha = -d[..., 1] / np.linalg.norm(d, axis=-1)
    ci, co = math.cos(light.beam_width), math.cos(light.cutoff_angle)
    gltf = np.clip((cos_alpha - co) / (ci - co), 0, 1) ** 2
    ratio = gltf / np.maximum(falloff(light, np.arccos(np.clip(cos_alpha, -1, 1))), 1e-30)
    gltf_error = float(np.abs(ratio - 1)[lit].max())
    flux = frame.buffers["rsm.flux"][..., :3].astype(np.float64).sum((0, 1))
    share = flux / (0.5 * light.radiant_color * cone_integral(light))
    print(f"linear-spot on a plane, {width}×{height}: direct light within "
          f"{error:.2%} of ρ/π·I·f(α)·cosθ/d² (glTF's falloff would be {gltf_error:.0%} off); "
          f"RSM flux / (ρ·Φ) = {share.mean():.4f}; Φ/I = {cone_integral(light):.5f} sr")
    try:  # Mitsuba (the optional [reference] extra) traces its own `spot` emitter
        from wgpu_il.fidelity.mitsuba_scene import ReferenceUnavailable
        from wgpu_il.fidelity.reference import render_reference

        ref = render_reference(scene, width, height, spp=2, indirect=False).direct
    except (ImportError, ReferenceUnavailable) as e:
        print(f"(no Mitsuba reference: {e})")
    else:
        print(f"Mitsuba 3's spot emitter: max |direct − Mitsuba| = "
              f"{np.abs(direct - ref).max() / ref.max():.2%} of its peak")
    return frame, error, share


if __name__ == "__main__":
    from wgpu_il.cli.script import run_with_arguments, whole

    run_with_arguments(main, whole(1), whole(1))  # bad input: one line, exit status 1
