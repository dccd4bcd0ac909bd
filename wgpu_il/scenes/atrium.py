"""A procedural, Sponza-like courtyard ("atrium") whose triangle count scales with one parameter.

Layout (metres, +Y up, origin at the courtyard floor's centre):

- floor: 24 × 12 m at y = 0 (x ∈ [−12, 12], z ∈ [−6, 6]), a (24d × 12d)-quad grid;
- courtyard: x ∈ [−9, 9], z ∈ [−3, 3], open to the sky; around it two storeys of arcades:
  columns on the courtyard's edge every 3 m (7 per long side, plus one mid-column on each short
  side: 16 per storey), round arches between them (6 bays per long side, 2 per short side);
- galleries 3 m deep behind the arcades, under gallery slabs (y 4.5–4.8) and roof slabs
  (y 9.0–9.3); outer walls enclose the 24 × 12 m footprint;
- six hanging cloths (two each red, green and blue, bright albedo, double-sided) in front of the
  ground-floor bays, facing the courtyard: they catch the light and bounce coloured light;
- "blocker": a grey slab standing in the courtyard; `blocker_offset` moves it along +X (metres)
  through its node transform (so a renderer sees a transform change: dynamic-scene tests);
- a spot light high above the south roof shining into the courtyard (like a low sun), and a
  camera at the courtyard's west end looking east along it.

Triangle count with d = detail (exact, `atrium_triangle_count`):

    T(d) = 3648·d² + 5696·d + 236

    columns   32 × n_seg·(10 + 2·n_ring), n_seg = 12d around, n_ring = 2d shaft bands
              = 1536d² + 3840d
    arcades   8 rows, 28·m·K + 4K + 4m each (K bays, 4m segments per arch, m = 2d)
              = 1856d + 128
    cloths    6 × 2·(8d)·(16d) = 1536d²
    floor     2·(24d)·(12d) = 576d²
    slabs     2 rings (gallery, roof) × 32 = 64
    walls     1 ring × 32 = 32
    blocker   1 box × 12 = 12

so d = 1 gives 9 580 triangles, d = 4 81 388, d = 16 1 025 260
(`atrium_for_triangles(n)` inverts it).

Closed parts (columns, arcades, walls, slabs, blocker) are watertight solids with outward normals
and counter-clockwise front faces (single-sided); the floor is an open sheet facing +Y, the
cloths open sheets with a double-sided material.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SceneError
from ..scene import Camera, Material, Mesh, Scene, SpotLight
from .transforms import placement

# ----------------------------------------------------------------------------- dimensions

FOOTPRINT = (12.0, 6.0)  # half extents (x, z) of the building: floor and outer walls
COURT = (9.0, 3.0)  # half extents of the courtyard: the column lines
BAY = 3.0  # column spacing
STOREYS = (  # (column base y, column height, spandrel top y)
    (0.0, 3.0, 4.5),
    (4.8, 2.6, 9.0),
)
SLAB = 0.3  # thickness of gallery and roof slabs
ARCH_RADIUS = 1.2
ARCADE_DEPTH = 0.5  # thickness of the arcade wall (the spandrels)
SHAFT_RADIUS = 0.25
PLINTH_RADIUS = 0.35
WALL_THICKNESS = 0.4
WALL_HEIGHT = 9.6
CLOTH_SIZE = (2.2, 3.6)  # width, height
CLOTH_TOP = 4.4
BLOCKER_SIZE = (1.0, 1.8, 0.25)
BLOCKER_CENTRE = (0.0, 0.9, 0.8)
#: lit floor radiance at the spot's aim point, W/(sr·m²): the intensity is derived from it
FLOOR_RADIANCE = 1.5

MAX_DETAIL = 64


def atrium_triangle_count(detail: int) -> int:
    """Exact triangle count of `make_atrium(detail)`: 3648·d² + 5696·d + 236."""
    d = _check_detail(detail)
    return 3648 * d * d + 5696 * d + 236


def atrium_for_triangles(n: float) -> int:
    """The detail whose triangle count is closest to `n` (at least 1, at most MAX_DETAIL)."""
    if not (isinstance(n, (int, float)) and math.isfinite(n) and n > 0):
        raise SceneError(f"atrium triangle target must be a positive number, got {n!r}")
    a, b, c = 3648.0, 5696.0, 236.0 - float(n)
    root = (-b + math.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a)
    candidates = {min(max(k, 1), MAX_DETAIL) for k in (math.floor(root), math.ceil(root))}
    return min(sorted(candidates), key=lambda d: abs(atrium_triangle_count(d) - n))


def _check_detail(detail) -> int:
    if isinstance(detail, bool) or not isinstance(detail, (int, np.integer)) or not 1 <= detail <= MAX_DETAIL:
        raise SceneError(f"atrium detail must be an integer in 1..{MAX_DETAIL}, got {detail!r}")
    return int(detail)


# ----------------------------------------------------------------------------- mesh builders


def _mesh(name, parts, material) -> Mesh:
    """One Mesh from [(positions, normals, triangles)] parts."""
    positions, normals, triangles, base = [], [], [], 0
    for p, n, t in parts:
        positions.append(np.asarray(p, np.float64).reshape(-1, 3))
        normals.append(np.asarray(n, np.float64).reshape(-1, 3))
        triangles.append(np.asarray(t, np.int64).reshape(-1, 3) + base)
        base += len(positions[-1])
    return Mesh(name=name, positions=np.concatenate(positions), normals=np.concatenate(normals),
                indices=np.concatenate(triangles), material=material)


def _lathe(profile, n_seg: int):
    """Closed surface of revolution about +Y from a profile [(r, y)] that starts and ends on the
    axis (r = 0), bottom to top. Each profile segment gets its own vertex rings (flat along the
    profile, smooth around it); segments touching the axis become triangle fans (the caps).
    Outward normals, counter-clockwise seen from outside. Triangles: n_seg per fan, 2·n_seg per
    band."""
    phi = 2 * np.pi * np.arange(n_seg) / n_seg
    cos, sin = np.cos(phi), np.sin(phi)
    j = np.arange(n_seg)
    j1 = (j + 1) % n_seg
    positions, normals, triangles, base = [], [], [], 0
    for (r0, y0), (r1, y1) in zip(profile[:-1], profile[1:]):
        nr, ny = y1 - y0, -(r1 - r0)  # outward normal in the (r, y) half-plane
        length = math.hypot(nr, ny)
        nr, ny = nr / length, ny / length
        normal = np.stack([nr * cos, np.full(n_seg, ny), nr * sin], -1)
        if r0 == 0.0 or r1 == 0.0:  # fan: centre vertex then one ring
            rr, yr = (r1, y1) if r0 == 0.0 else (r0, y0)
            yc = y0 if r0 == 0.0 else y1
            ring = np.stack([rr * cos, np.full(n_seg, yr), rr * sin], -1)
            positions += [[[0.0, yc, 0.0]], ring]
            normals += [[[0.0, ny, 0.0]], normal]
            centre, k = base, base + 1 + j
            k1 = base + 1 + j1
            tri = np.stack([np.full(n_seg, centre), k, k1], -1) if r0 == 0.0 else \
                np.stack([k, np.full(n_seg, centre), k1], -1)
            triangles.append(tri)
            base += 1 + n_seg
        else:
            ring0 = np.stack([r0 * cos, np.full(n_seg, y0), r0 * sin], -1)
            ring1 = np.stack([r1 * cos, np.full(n_seg, y1), r1 * sin], -1)
            positions += [ring0, ring1]
            normals += [normal, normal]
            p, p1, q, q1 = base + j, base + j1, base + n_seg + j, base + n_seg + j1
            triangles += [np.stack([p, q, p1], -1), np.stack([p1, q, q1], -1)]
            base += 2 * n_seg
    return (np.concatenate(positions), np.concatenate(normals), np.concatenate(triangles))


def _column_profile(height: float, n_ring: int):
    """Plinth, chamfer, shaft (n_ring bands), flare, capital: [(r, y)] from axis to axis."""
    R, r, h = PLINTH_RADIUS, SHAFT_RADIUS, height
    shaft = [(r, y) for y in np.linspace(0.35, h - 0.35, n_ring + 1)]
    return [(0.0, 0.0), (R, 0.0), (R, 0.25), *shaft, (R, h - 0.25), (R, h), (0.0, h)]


def _extrude(points2d, triangles2d, loops, z0: float, z1: float):
    """Closed prism from a triangulated 2D face (counter-clockwise in the plane) and its boundary
    `loops` (lists of vertex indices, each with the face's interior on its left: the outer
    boundary counter-clockwise, holes clockwise): front face at z1 facing +Z, back face at z0
    facing −Z, one flat quad per boundary edge facing outward."""
    p = np.asarray(points2d, np.float64)
    t = np.asarray(triangles2d, np.int64)
    n = len(p)
    front = np.column_stack([p, np.full(n, z1)])
    back = np.column_stack([p, np.full(n, z0)])
    positions = [front, back]
    normals = [np.tile([0.0, 0.0, 1.0], (n, 1)), np.tile([0.0, 0.0, -1.0], (n, 1))]
    triangles = [t, t[:, [0, 2, 1]] + n]
    base = 2 * n
    for loop in loops:
        a = p[np.asarray(loop)]
        b = np.roll(a, -1, axis=0)
        d = b - a
        out = np.column_stack([d[:, 1], -d[:, 0], np.zeros(len(d))])  # right of the edge
        out /= np.linalg.norm(out, axis=1, keepdims=True)
        m = len(a)
        quad = np.stack([np.column_stack([a, np.full(m, z0)]), np.column_stack([b, np.full(m, z0)]),
                         np.column_stack([b, np.full(m, z1)]), np.column_stack([a, np.full(m, z1)])], 1)
        positions.append(quad.reshape(-1, 3))
        normals.append(np.repeat(out, 4, axis=0))
        k = base + 4 * np.arange(m)[:, None]
        triangles.append(np.concatenate([k + [0, 1, 2], k + [0, 2, 3]]))
        base += 4 * m
    return np.concatenate(positions), np.concatenate(normals), np.concatenate(triangles)


#: world from "ring space": 2D (x, y) → world (x, ·, −y), extrusion axis → world +Y
_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _ring(outer, inner, y0: float, y1: float):
    """Closed rectangular ring between half extents `outer` and `inner` (x, z) from y0 to y1,
    centred on the Y axis: 32 triangles."""
    (a, b), (c, e) = outer, inner
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    pts = [(a * sx, b * sy) for sx, sy in corners] + [(c * sx, e * sy) for sx, sy in corners]
    tri = [t for k in range(4) for t in ((k, (k + 1) % 4, 4 + (k + 1) % 4), (k, 4 + (k + 1) % 4, 4 + k))]
    p, n, t = _extrude(pts, tri, [[0, 1, 2, 3], [4, 7, 6, 5]], y0, y1)
    return p @ _Y_UP.T, n @ _Y_UP.T, t


def _arcade_face(x0: float, bays: int, y0: float, yt: float, m: int):
    """A row of `bays` round arches (spring line y0, top yt) from x0 along +X, as a 2D face:
    points, counter-clockwise triangles and the counter-clockwise boundary loop.

    Each bay is a radial quad strip between its semicircle a_0 … a_n (n = 4m segments, left to
    right over the top) and its outer boundary b_0 … b_n: the bay's left edge (m segments, up),
    top edge (2m, rightward) and right edge (m, down); b_0 and b_n are the column tops on either
    side. Neighbouring bays' shared edges coincide in position. Triangles: 8m per bay."""
    n = 4 * m
    points, triangles = [], []
    s = np.arange(m + 1) / m
    for k in range(bays):
        xl, xc, xr = x0 + k * BAY, x0 + (k + 0.5) * BAY, x0 + (k + 1) * BAY
        theta = np.pi - np.pi * np.arange(n + 1) / n
        arc = np.column_stack([xc + ARCH_RADIUS * np.cos(theta), y0 + ARCH_RADIUS * np.sin(theta)])
        left = np.column_stack([np.full(m + 1, xl), y0 + s * (yt - y0)])
        top = np.column_stack([xl + np.arange(2 * m + 1) / (2 * m) * (xr - xl), np.full(2 * m + 1, yt)])
        right = np.column_stack([np.full(m + 1, xr), yt - s * (yt - y0)])
        base = len(points)
        points += list(arc) + list(left) + list(top[1:]) + list(right[1:])
        a, b = base + np.arange(n + 1), base + n + 1 + np.arange(n + 1)
        i = np.arange(n)
        triangles += list(np.stack([a[i], a[i + 1], b[i + 1]], -1))
        triangles += list(np.stack([a[i], b[i + 1], b[i]], -1))

    def A(k, i):
        return k * 2 * (n + 1) + i

    def B(k, i):
        return k * 2 * (n + 1) + n + 1 + i

    last = bays - 1
    loop = []
    for k in range(bays):  # bottom, left to right: column top (ledge), then the arch
        loop += [B(k, 0)] + [A(k, i) for i in range(n + 1)]
    loop += [B(last, i) for i in range(n, 3 * m - 1, -1)]  # bottom-right corner up to the top
    for k in range(last, -1, -1):  # top, right to left (bays' shared corners once)
        loop += [B(k, i) for i in range(3 * m - 1, m - 1, -1)]
    loop += [B(0, i) for i in range(m - 1, 0, -1)]  # down the left edge to the start
    return np.asarray(points), np.asarray(triangles), loop


def _arcade_row(x0: float, bays: int, y0: float, yt: float, m: int, frame: np.ndarray):
    """Closed arcade solid: the face extruded ±ARCADE_DEPTH/2, placed by `frame` (world from
    row space, a rotation about Y plus translation; the row runs along its local +X)."""
    pts, tri, loop = _arcade_face(x0, bays, y0, yt, m)
    p, n, t = _extrude(pts, tri, [loop], -ARCADE_DEPTH / 2, ARCADE_DEPTH / 2)
    return p @ frame[:3, :3].T + frame[:3, 3], n @ frame[:3, :3].T, t


def _sheet(centre, normal, u_axis, size, nu: int, nv: int, folds: float = 0.0, amplitude: float = 0.0):
    """An (nu × nv)-quad sheet facing `normal`, counter-clockwise seen from that side; `folds`
    sine folds across its width displace it along the normal. Normals are left to Mesh
    (area-weighted), so they follow the folds."""
    c, n, u = (np.asarray(x, np.float64) for x in (centre, normal, u_axis))
    v = np.cross(n, u)  # u × v = n
    s = np.linspace(-0.5, 0.5, nu + 1)
    t = np.linspace(-0.5, 0.5, nv + 1)
    S, T = np.meshgrid(s, t, indexing="ij")  # vertex (i, j) at index i·(nv+1) + j
    offset = amplitude * np.sin(2 * np.pi * folds * (S + 0.5)) * (0.6 + 0.4 * (0.5 - T))
    p = (c + S[..., None] * size[0] * u + T[..., None] * size[1] * v + offset[..., None] * n).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    v00 = (i * (nv + 1) + j).reshape(-1)
    v10, v01 = v00 + (nv + 1), v00 + 1
    v11 = v10 + 1
    tri = np.concatenate([np.stack([v00, v10, v11], -1), np.stack([v00, v11, v01], -1)])
    uvs = np.column_stack([(S + 0.5).reshape(-1), (0.5 - T).reshape(-1)])
    return p, tri, uvs


def _box(name, size, material, transform=None) -> Mesh:
    """A closed box of `size` centred on the object origin (a rectangle extruded along Z:
    12 triangles, flat faces, outward normals), placed by `transform`."""
    hx, hy, hz = (float(v) / 2 for v in size)
    rect = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
    p, n, t = _extrude(rect, [(0, 1, 2), (0, 2, 3)], [[0, 1, 2, 3]], -hz, hz)
    return Mesh(name=name, positions=p, normals=n, indices=t, material=material,
                transform=np.eye(4) if transform is None else transform)


# ----------------------------------------------------------------------------- the scene


def make_atrium(detail: int = 1, blocker_offset: float = 0.0) -> Scene:
    """The atrium at `detail` (1 … MAX_DETAIL; triangles: `atrium_triangle_count`), with the
    blocker moved `blocker_offset` metres along +X from its rest position (0, 0.9, 0.8)."""
    d = _check_detail(detail)
    if not (isinstance(blocker_offset, (int, float)) and math.isfinite(blocker_offset)):
        raise SceneError(f"blocker_offset must be a finite number of metres, got {blocker_offset!r}")
    n_seg, n_ring, m = 12 * d, 2 * d, 2 * d
    stone, floor_m, wall, red, green, blue, grey = range(7)
    materials = [
        Material("stone", [0.62, 0.55, 0.45, 1.0]),
        Material("floor", [0.50, 0.47, 0.42, 1.0]),
        Material("plaster", [0.70, 0.66, 0.58, 1.0]),
        Material("cloth_red", [0.85, 0.08, 0.06, 1.0], double_sided=True),
        Material("cloth_green", [0.08, 0.70, 0.12, 1.0], double_sided=True),
        Material("cloth_blue", [0.08, 0.15, 0.85, 1.0], double_sided=True),
        Material("blocker_grey", [0.5, 0.5, 0.5, 1.0]),
    ]
    cx, cz = COURT
    fx, fz = FOOTPRINT
    xs = np.arange(-cx, cx + 1e-9, BAY)  # 7 column positions along the long sides
    zs = np.arange(-cz, cz + 1e-9, BAY)  # 3 along the short sides (corners shared)
    column_xz = [(x, z) for z in (-cz, cz) for x in xs] + [(x, 0.0) for x in (-cx, cx)]
    meshes = []

    floor_p, floor_t, floor_uv = _sheet((0, 0, 0), (0, 1, 0), (1, 0, 0), (2 * fx, 2 * fz), 24 * d, 12 * d)
    meshes.append(Mesh("floor", positions=floor_p, indices=floor_t, material=floor_m,
                       normals=np.tile([0.0, 1.0, 0.0], (len(floor_p), 1)), uvs=floor_uv))

    for storey, (y_base, height, y_top) in enumerate(STOREYS):
        col = _lathe(_column_profile(height, n_ring), n_seg)
        parts = [(col[0] + [x, y_base, z], col[1], col[2]) for x, z in column_xz]
        meshes.append(_mesh(f"columns_{storey}", parts, stone))
        y0 = y_base + height
        rows = []
        for z in (-cz, cz):  # long sides, along +X
            frame = placement(0.0, 0.0, z)
            rows.append(_arcade_row(-cx, len(xs) - 1, y0, y_top, m, frame))
        for x in (-cx, cx):  # short sides: the row's +X is the world's −Z (yaw 90°)
            frame = placement(x, 0.0, 0.0, 90.0)
            rows.append(_arcade_row(-cz, len(zs) - 1, y0, y_top, m, frame))
        meshes.append(_mesh(f"arcades_{storey}", rows, stone))

    # gallery and roof slabs: rings around the courtyard opening (inner edge: the arcades'
    # courtyard face); the outer walls: a ring around the footprint
    inner = (cx - ARCADE_DEPTH / 2, cz - ARCADE_DEPTH / 2)
    gallery_y, roof_y = STOREYS[1][0] - SLAB, STOREYS[1][2]
    meshes.append(_mesh("slabs", [_ring((fx, fz), inner, gallery_y, gallery_y + SLAB),
                                  _ring((fx, fz), inner, roof_y, roof_y + SLAB)], stone))
    t = WALL_THICKNESS
    meshes.append(_mesh("walls", [_ring((fx + t, fz + t), (fx, fz), 0.0, WALL_HEIGHT)], wall))

    # cloths hang in front of ground-floor bays, just inside the arcades, facing the courtyard
    cloth_z = cz - ARCADE_DEPTH / 2 - 0.15
    w, h = CLOTH_SIZE
    cloths = [("north", +1, -7.5, red), ("north", +1, -1.5, green), ("north", +1, 4.5, blue),
              ("south", -1, -4.5, blue), ("south", -1, 1.5, red), ("south", -1, 7.5, green)]
    for k, (side, sign, x, mat) in enumerate(cloths):
        p, tri, uv = _sheet((x, CLOTH_TOP - h / 2, sign * cloth_z), (0, 0, -sign), (sign, 0, 0),
                            (w, h), 8 * d, 16 * d, folds=3.0, amplitude=0.06)
        meshes.append(Mesh(f"cloth_{materials[mat].name[6:]}_{side}_{k}", positions=p,
                           indices=tri, uvs=uv, material=mat))

    bx, by, bz = BLOCKER_CENTRE
    meshes.append(_box("blocker", BLOCKER_SIZE, grey, placement(bx + float(blocker_offset), by, bz, 20.0)))

    # the spot: high above the south roof, into the courtyard toward the north cloths
    position = np.array([-4.0, 20.0, -8.0])
    target = np.array([1.0, 0.0, 1.5])
    to_target = target - position
    r2 = float(to_target @ to_target)
    cos_incidence = float(-to_target[1] / math.sqrt(r2))  # floor normal is +Y
    albedo = float(materials[floor_m].base_color[0])
    intensity = FLOOR_RADIANCE * math.pi * r2 / (albedo * cos_incidence)
    light = SpotLight(position=position, direction=to_target, intensity=intensity,
                      color=(1.0, 0.95, 0.85), outer_cone_angle=math.radians(35.0),
                      inner_cone_angle=math.radians(25.0), name="sun_spot")
    camera = Camera.look_at((-8.2, 1.7, -1.2), (4.0, 3.4, 0.8), yfov_degrees=60.0)
    scene = Scene(meshes=meshes, materials=materials, cameras=[camera], lights=[light],
                  name="atrium")
    assert scene.triangle_count == atrium_triangle_count(d), (scene.triangle_count, d)
    return scene
