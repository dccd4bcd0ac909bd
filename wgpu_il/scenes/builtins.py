"""Built-in scenes, in metres, +Y up: `cornell` (`cornell4`: four lights; `cornell_lamp`: lit
by its emissive ceiling lamp alone), `occluder` and the procedural `atrium`
(`atrium:DETAIL`, ~10k to ≥1M triangles, see atrium.py).

The first two are small enough (< 200 triangles) to check by hand and by brute-force ray
casting in the tests. Closed geometry (boxes) has outward normals and counter-clockwise front faces and is
single-sided; open panels face where the camera and light are.
"""

from __future__ import annotations

import math

import numpy as np

from ..scene import Camera, DirectionalLight, Material, Mesh, PointLight, Scene, SpotLight
from .transforms import placement

# ----------------------------------------------------------------------------- geometry helpers


def _panel(name: str, centre, normal, u_axis, half_u: float, half_v: float, material: int) -> Mesh:
    """A rectangle facing `normal` (two triangles, counter-clockwise seen from that side)."""
    c, n, u = (np.asarray(x, np.float64) for x in (centre, normal, u_axis))
    v = np.cross(n, u)  # so that u × v = n: (u, v) is counter-clockwise seen from +n
    corners = [c - half_u * u - half_v * v, c + half_u * u - half_v * v,
               c + half_u * u + half_v * v, c - half_u * u + half_v * v]
    return Mesh(name=name, positions=corners, indices=[[0, 1, 2], [0, 2, 3]], material=material,
                normals=np.tile(n, (4, 1)), uvs=[[0, 1], [1, 1], [1, 0], [0, 0]])


def _box(name: str, size, material: int, transform=None) -> Mesh:
    """A closed box centred on the object origin: 24 vertices so that every face is flat-shaded
    (shared corners would average the normals of three faces), outward normals."""
    half = np.asarray(size, np.float64) / 2
    positions, normals, indices = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            if sign < 0:
                u, v = v, u  # keep u × v = n, i.e. counter-clockwise seen from outside
            base = len(positions)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                positions.append((n + du * u + dv * v) * half)
                normals.append(n)
            indices += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return Mesh(name=name, positions=positions, indices=indices, material=material,
                normals=normals, transform=np.eye(4) if transform is None else transform)


# ----------------------------------------------------------------------------- Cornell box

CORNELL_SIZE = 0.555  # metres: the classic box is 555 mm on a side
CORNELL_FLOOR_RADIANCE = 1.0  # W/(sr·m²) of the floor directly under the light


def make_cornell() -> Scene:
    """The Cornell box: x, z ∈ [−0.2775, 0.2775], y ∈ [0, 0.555], origin at the floor centre,
    the open side toward +Z where the camera stands. Red wall at −X, green at +X; white
    floor, ceiling and back wall, a tall box back-left and a short box front-right.

    Wall albedos are the classic measured ones; the spot light hangs 1 cm under the ceiling's
    centre pointing down with a 60° outer / 45° inner cone, and its intensity makes the floor
    under it reflect CORNELL_FLOOR_RADIANCE: L = ρ/π · I/r², so I = L·π·r²/ρ.
    """
    s, h = CORNELL_SIZE, CORNELL_SIZE / 2
    white, red, green = 0, 1, 2
    materials = [Material("white", [0.73, 0.73, 0.73, 1.0]),
                 Material("red", [0.63, 0.065, 0.05, 1.0]),
                 Material("green", [0.14, 0.45, 0.091, 1.0])]
    meshes = [  # walls face into the box: single-sided is fine, camera and light are inside
        _panel("floor", (0, 0, 0), (0, 1, 0), (1, 0, 0), h, h, white),
        _panel("ceiling", (0, s, 0), (0, -1, 0), (1, 0, 0), h, h, white),
        _panel("back_wall", (0, h, -h), (0, 0, 1), (1, 0, 0), h, h, white),
        _panel("left_wall", (-h, h, 0), (1, 0, 0), (0, 0, 1), h, h, red),
        _panel("right_wall", (h, h, 0), (-1, 0, 0), (0, 0, 1), h, h, green),
        _box("tall_box", (0.165, 0.33, 0.165), white, placement(-0.09, 0.165, -0.09, 15.0)),
        _box("short_box", (0.165, 0.165, 0.165), white, placement(0.10, 0.0825, 0.09, -18.0)),
    ]
    light_height = s - 0.01
    albedo = float(materials[white].base_color[0])
    light = SpotLight(position=(0.0, light_height, 0.0), direction=(0.0, -1.0, 0.0),
                      intensity=CORNELL_FLOOR_RADIANCE * math.pi * light_height**2 / albedo,
                      outer_cone_angle=math.radians(60.0), inner_cone_angle=math.radians(45.0),
                      name="ceiling_spot")
    # The classic camera: 0.8 m in front of the open side, 39.3° field of view.
    camera = Camera.look_at((0.0, h, h + 0.8), (0.0, h, 0.0), yfov_degrees=39.3)
    return Scene(meshes=meshes, materials=materials, cameras=[camera], lights=[light],
                 name="cornell")


def make_cornell4() -> Scene:
    """The Cornell box with four lights of every kind (the many-lights benchmark, issue 15): the
    ceiling spot at half its intensity, a spot on the front-left corner aimed at the back
    wall's far corner, a point light (six cube faces) above the short box, and a directional
    light through the open side. Each has its shadow map, RSM, IL and blocked IL; the frame
    sums them."""
    scene = make_cornell()
    s, h = CORNELL_SIZE, CORNELL_SIZE / 2
    ceiling = scene.lights[0]
    ceiling.intensity *= 0.5
    corner = dict(intensity=0.25 * ceiling.intensity, outer_cone_angle=math.radians(40.0),
                  inner_cone_angle=math.radians(25.0))
    scene.lights += [
        SpotLight.look_at((-h + 0.03, s - 0.05, h - 0.03), (h, 0.1, -h), color=(1.0, 0.85, 0.7),
                          name="corner_spot_left", **corner),
        PointLight(position=(0.12, 0.36, 0.1), color=(0.7, 0.85, 1.0),
                   intensity=0.25 * ceiling.intensity, name="bulb"),
        DirectionalLight(direction=(0.25, -0.35, -1.0), intensity=0.5, color=(1.0, 0.95, 0.9),
                         name="sun"),
    ]
    scene.name = "cornell4"
    return scene


#: the classic Cornell box's ceiling lamp: 130 × 105 mm
CORNELL_LAMP_HALF = (0.065, 0.0525)


def make_cornell_lamp() -> Scene:
    """The Cornell box lit as the original is, by the emissive lamp in its ceiling (issue 15):
    a 130 × 105 mm quad 1 mm under the ceiling facing down, white L_e chosen so that the floor
    under it reflects about CORNELL_FLOOR_RADIANCE (E ≈ L_e·A/h² for a lamp small against its
    height h), and no punctual light: its emissive VPLs light the box."""
    scene = make_cornell()
    s = CORNELL_SIZE
    hu, hv = CORNELL_LAMP_HALF
    height = s - 0.001
    albedo = float(scene.materials[0].base_color[0])
    strength = CORNELL_FLOOR_RADIANCE * math.pi * height**2 / (albedo * 4 * hu * hv)
    scene.materials.append(Material("lamp", [0.78, 0.78, 0.78, 1.0], emissive=[1.0, 1.0, 1.0],
                                    emissive_strength=strength))
    scene.meshes.append(_panel("lamp", (0, height, 0), (0, -1, 0), (1, 0, 0), hu, hv,
                               len(scene.materials) - 1))
    scene.lights = []
    scene.name = "cornell_lamp"
    return scene


# ----------------------------------------------------------------------------- occluder

#: (xmin, xmax, zmin, zmax) on the floor (y = 0): just behind the blocker as seen from the wall,
#: where the blocker hides (nearly all of) the lit wall: the predicted indirect shadow.
OCCLUDER_SHADOW_REGION = (-0.2, 0.2, -0.1, 0.2)
#: Same distance from the wall, off to the side: a clear line to the lit wall.
OCCLUDER_CLEAR_REGION = (1.0, 1.4, -0.1, 0.2)
OCCLUDER_WALL_CENTRE = (0.0, 0.75, -1.0)  # centre of the wall's lit (+Z) face
OCCLUDER_WALL_RADIANCE = 2.0  # red-channel radiance, W/(sr·m²), at the wall centre


def make_occluder() -> Scene:
    """A lit wall bouncing light onto a floor, and a blocker that should cast an indirect shadow.

    - floor: 4 × 4 m at y = 0, x, z ∈ [−2, 2], albedo 0.7 grey, facing +Y.
    - wall: orange-red (0.8, 0.3, 0.1) box 2 m wide (x ∈ [−1, 1]) × 1.5 m tall × 0.1 m thick,
      lit face at z = −1 facing +Z.
    - blocker: grey box 0.6 m wide (x ∈ [−0.3, 0.3]) × 0.8 m tall × 0.05 m thick,
      z ∈ [−0.225, −0.175], standing on the floor between the wall and the region below.
    - spot light at (0, 1.0, −0.45), between the wall and the blocker, aimed at the wall centre
      with a 60° outer cone. Every ray of that cone travels toward −Z (the z component of a
      unit ray direction is at most −0.096), so nothing at z > −0.45 is lit directly: the blocker gets no
      direct light and casts no direct shadow; the light reaches only the wall and the floor
      strip at its foot (z ≲ −0.55).

    (a) OCCLUDER_SHADOW_REGION, x ∈ [−0.2, 0.2], z ∈ [−0.1, 0.2]: floor just behind the blocker
        (seen from the wall). From there the blocker covers nearly the whole lit wall.
    (b) OCCLUDER_CLEAR_REGION, x ∈ [1.0, 1.4], z ∈ [−0.1, 0.2]: same distance from the wall,
        off to the side, with a clear line to all of the wall's lit face.

    Neither region receives direct light. A brute-force estimate (wall face sampled 40 × 30,
    spot falloff linear between the cones, 5 × 5 points per region) of the light bounced off
    the wall: without indirect shadows the shadow region gets ≈ 2.6× the clear region's (it is
    nearer the bright centre of the wall); with them it keeps ≈ 1% of that (≤ 7% at any
    point), i.e. ≈ 1/40 of the clear region's, while the clear region loses nothing.

    The camera looks from the front right, above the floor, and sees the floor, the wall, the
    blocker and both regions.
    """
    grey, orange, blocker_grey = 0, 1, 2
    materials = [Material("floor_grey", [0.7, 0.7, 0.7, 1.0]),
                 Material("wall_orange", [0.8, 0.3, 0.1, 1.0]),
                 Material("blocker_grey", [0.5, 0.5, 0.5, 1.0])]
    meshes = [
        _panel("floor", (0, 0, 0), (0, 1, 0), (1, 0, 0), 2.0, 2.0, grey),
        _box("wall", (2.0, 1.5, 0.1), orange, placement(0.0, 0.75, -1.05)),
        _box("blocker", (0.6, 0.8, 0.05), blocker_grey, placement(0.0, 0.4, -0.2)),
    ]
    light_position = np.array([0.0, 1.0, -0.45])
    to_wall = np.asarray(OCCLUDER_WALL_CENTRE) - light_position
    r2 = float(to_wall @ to_wall)
    cos_incidence = float(-to_wall[2] / math.sqrt(r2))  # wall normal is +Z
    albedo = float(materials[orange].base_color[0])
    # L = ρ/π · I·cosθ/r²  =>  I = L·π·r² / (ρ·cosθ)
    intensity = OCCLUDER_WALL_RADIANCE * math.pi * r2 / (albedo * cos_incidence)
    light = SpotLight(position=light_position, direction=to_wall, intensity=intensity,
                      outer_cone_angle=math.radians(60.0), inner_cone_angle=math.radians(40.0),
                      name="wall_spot")
    # Frames the wall, the blocker and both regions within ±0.65 of the image (square aspect).
    camera = Camera.look_at((1.6, 1.6, 2.6), (0.4, 0.55, -0.4), yfov_degrees=50.0)
    return Scene(meshes=meshes, materials=materials, cameras=[camera], lights=[light],
                 name="occluder")


# ----------------------------------------------------------------------------- atrium


def make_atrium(detail: int = 1, blocker_offset: float = 0.0) -> Scene:
    """The procedural Sponza-like courtyard of `atrium.py`, ~10k triangles at detail 1 and
    ≥ 1M at detail 16; as a built-in name, "atrium:N" is detail N."""
    from .atrium import make_atrium as make

    return make(detail, blocker_offset)


BUILTIN_SCENES = {"cornell": make_cornell, "cornell4": make_cornell4,
                  "cornell_lamp": make_cornell_lamp, "occluder": make_occluder,
                  "atrium": make_atrium}
#: built-ins that take an integer parameter as "NAME:N" (the atrium's detail)
PARAMETRIC_SCENES = ("atrium",)


def builtin_scene(spec: str) -> Scene | None:
    """The built-in scene `spec` names ("cornell", "atrium", "atrium:4"), or None if it names
    none; a malformed parameter of a built-in raises SceneError."""
    from ..errors import SceneError

    name, sep, arg = spec.partition(":")
    if name not in BUILTIN_SCENES or (sep and name not in PARAMETRIC_SCENES):
        return None
    if not sep:
        return BUILTIN_SCENES[name]()
    try:
        value = int(arg)
    except ValueError:
        raise SceneError(f"built-in scene {spec!r}: the parameter after ':' must be an integer "
                         f"(e.g. {name}:4)") from None
    return BUILTIN_SCENES[name](value)
