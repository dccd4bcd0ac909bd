"""Alternative indirect-shadow structures (issue 6): the light map of triangle lists (plain and
depth-bucketed) against a CPU footprint reference and brute-force visibility, the occupancy grid's
guarantee and over-blocking, pool growth, and the structures in the frame."""

import math

import numpy as np
import pytest
import wgpu

from wgpu_il.passes.structures import structure_names
from wgpu_il.scenes.builtins import make_cornell, make_occluder

from conftest import build_once, grazing_segments, triangle_soup

#: every test here runs shaders (lavapipe in CI): `pytest -m "not gpu"` skips them
pytestmark = pytest.mark.gpu


def upload(gpu, tris):
    points = np.asarray(tris, np.float32).reshape(-1, 3)
    triangles = np.arange(len(points), dtype=np.uint32).reshape(-1, 3)
    d = gpu.device
    pos = d.create_buffer_with_data(data=points.ravel(), usage=wgpu.BufferUsage.STORAGE)
    idx = d.create_buffer_with_data(data=triangles.ravel(), usage=wgpu.BufferUsage.STORAGE)
    return points, triangles, pos, idx


def random_scene(rng, count, scale=(3.0, 1.5, 2.0)):
    """A random soup in a non-cubic box: triangles of mixed sizes, some axis-aligned."""
    return triangle_soup(rng, count, scale=scale).astype(np.float32)


def box_corners(points):
    lo, hi = points.min(0), points.max(0)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


#: lights over the random soup (box [0, 3] × [0, 1.5] × [0, 2]): a spot inside the soup (its
#: plane cuts through it: triangles behind it and across it exercise the near list), a spot above
#: it looking down at an angle, and a directional light (orthographic map)
LIGHTS = {
    "spot_inside": lambda: __import__("wgpu_il").SpotLight(
        position=[1.5, 1.1, 1.0], direction=[0.15, -1.0, 0.1], outer_cone_angle=math.radians(55)),
    "spot_above": lambda: __import__("wgpu_il").SpotLight(
        position=[0.5, 3.5, -0.5], direction=[0.4, -1.0, 0.5], outer_cone_angle=math.radians(40)),
    "directional": lambda: __import__("wgpu_il").DirectionalLight(direction=[0.3, -1.0, 0.2]),
}


def build_lightmap(gpu, tris, light_name, size, buckets, capacity=None, **kw):
    from wgpu_il import SpotLight
    from wgpu_il.lights.kinds import light_projection
    from wgpu_il.passes.structures.lightmap import LightmapPass, estimate_nodes, map_setup

    points, triangles, pos, idx = upload(gpu, tris)
    light = LIGHTS[light_name]()
    proj = light_projection(light, (points.min(0), points.max(0)), size)
    setup = map_setup(proj.clip_from_world, isinstance(light, SpotLight), size, buckets,
                      box_corners(points), np.array([[0, len(triangles)]], np.uint32), 0.0,
                      len(triangles))
    setup.estimate = estimate_nodes(points, triangles, setup)
    lm = LightmapPass(gpu, **kw)
    lm.configure(pos, idx, setup)
    lm.reserve(capacity)
    build_once(gpu, lm)
    return lm, points, triangles


def compare_with_footprint(lm, points, triangles):
    """The GPU's lists against the CPU's exact footprint: every touched texel listed, nothing
    listed beyond the padding (√2·pad: the padded square's projection on a slanted axis) plus
    float32 rounding; the near list exact up to its margin; the buckets cover the depth range."""
    from wgpu_il.passes.structures.lightmap import bucket_coord, bucket_range
    from wgpu_il.reference.lightmap import lightmap_footprint

    s = lm.setup
    lists, tris = lm.read_lists()
    assert len(lists) == lm.read_state()["nodes"], "nodes lost or listed twice"
    pairs = set(zip(lists.tolist(), tris.tolist()))
    assert len(pairs) == len(lists), "a (list, triangle) pair was inserted twice"
    ref = lightmap_footprint(points, triangles, s.clip, s.size,
                             s.w_near - s.near_margin if s.near_on else None, s.depth)
    # near list: must hold every triangle reaching below w_near, may hold those within the margin
    near_list = lists == s.size * s.size * s.buckets
    got_near = set(tris[near_list].tolist())
    if s.near_on:
        must = set(np.nonzero(ref["near_w"] < s.w_near - 1e-6 * s.w_near)[0].tolist())
        may = set(np.nonzero(ref["near_w"] < s.w_near + s.near_margin * 1.001)[0].tolist())
        assert must <= got_near <= may, (sorted(must - got_near), sorted(got_near - may))
    else:
        assert not got_near
    texel, bucket = lists[~near_list] // s.buckets, lists[~near_list] % s.buckets
    got = {}
    for t, b, tri in zip(texel.tolist(), bucket.tolist(), tris[~near_list].tolist()):
        got.setdefault((t, tri), set()).add(b)
    margin = dict(zip(zip(ref["texel"].tolist(), ref["triangle"].tolist()), ref["margin"].tolist()))
    want = {p for p, m in margin.items() if m <= 0}
    missing = want - set(got)
    assert not missing, f"{len(missing)} touched texels not listed: {sorted(missing)[:5]}"
    allowed = math.sqrt(2) * s.texel_pad + 1e-4
    beyond = [(p, margin.get(p, np.inf)) for p in got if margin.get(p, np.inf) > allowed]
    assert not beyond, f"{len(beyond)} listed beyond the padding: {beyond[:5]}"
    # every listed texel holds the triangle in a contiguous bucket range that covers the depths
    # of the triangle's part inside that texel's pyramid, within the triangle's whole range
    lo, hi = bucket_range(s, *np.nan_to_num(ref["depth"]).T)  # NaN: wholly near, never listed
    top = s.buckets - 1
    texel_depth = dict(zip(zip(ref["texel"].tolist(), ref["triangle"].tolist()),
                           map(tuple, ref["texel_depth"].tolist())))
    narrower = 0
    for (t, tri), bs in got.items():
        assert bs == set(range(min(bs), max(bs) + 1)), (t, tri, sorted(bs))
        assert lo[tri] <= min(bs) and max(bs) <= hi[tri], (t, tri, sorted(bs), lo[tri], hi[tri])
        d = texel_depth.get((t, tri), (np.nan, np.nan))
        if not np.isnan(d[0]):
            need = np.clip(np.floor(bucket_coord(s, np.array(d))), 0, top).astype(int)
            assert need[0] in bs and need[1] in bs, (t, tri, sorted(bs), d, need)
        narrower += len(bs) < hi[tri] - lo[tri] + 1
    extra = sum(1 for p in got if p not in want)
    if s.buckets > 1:
        print(f"  {narrower} of {len(got)} listed (texel, triangle) pairs in fewer buckets than the "
              "triangle's whole depth range spans")
    return len(want), extra, len(got_near)


@pytest.mark.parametrize("light,size,buckets,big_texels", [
    ("spot_inside", 32, 1, 64), ("spot_inside", 24, 16, 16), ("spot_above", 16, 4, 8),
    ("directional", 24, 3, 16)])
def test_insertion_matches_cpu_footprint(gpu, light, size, buckets, big_texels):
    """Every texel a triangle's projection touches is listed (in each bucket its depth range
    overlaps); nothing beyond the footprint's f32 padding; big triangles (one row per
    invocation) and triangles crossing a spot light's plane or lying behind it included."""
    rng = np.random.default_rng(20 + size)
    tris = random_scene(rng, 150)
    lm, points, triangles = build_lightmap(gpu, tris, light, size, buckets, big_texels=big_texels)
    state = lm.read_state()
    assert state["overflow"] == 0 and state["big"] > 0
    pairs, extra, near = compare_with_footprint(lm, points, triangles)
    print(f"{light} S={size} B={buckets}: {pairs} touched (texel, triangle) pairs all listed, "
          f"{extra} more within the {lm.setup.texel_pad:.2g}-texel padding, {near} on the near "
          f"list, {state['big']} big triangles")
    if light == "spot_inside":
        assert near > 10


def test_triangle_filling_the_whole_map(gpu):
    """A triangle much larger than the light's view covers all S² texels of a 256² map (65,536
    texels in its bounds: one row per invocation keeps each within lavapipe's loop budget)."""
    tris = np.array([[[-50.0, 0.0, -50.0], [50.0, 0.0, -50.0], [0.0, 0.0, 60.0]],
                     [[-1.0, 0.5, -1.0], [1.0, 0.5, -1.0], [0.0, 0.5, 1.0]]], np.float32)
    from wgpu_il import SpotLight
    from wgpu_il.passes.structures.lightmap import LightmapPass, estimate_nodes, map_setup

    points, triangles, pos, idx = upload(gpu, tris)
    light = SpotLight(position=[0, 3, 0], direction=[0, -1, 0], outer_cone_angle=math.radians(45))
    from wgpu_il.lights.kinds import light_projection

    proj = light_projection(light, (points.min(0), points.max(0)), 256)
    setup = map_setup(proj.clip_from_world, True, 256, 1, box_corners(points),
                      np.array([[0, 2]], np.uint32), 0.0, 2)
    setup.estimate = estimate_nodes(points, triangles, setup)
    assert setup.estimate >= 256 * 256
    lm = LightmapPass(gpu)
    lm.configure(pos, idx, setup)
    lm.reserve(None)
    build_once(gpu, lm)
    occupancy = lm.occupancy()
    assert lm.read_state()["big"] == 2 and lm.read_state()["overflow"] == 0
    assert (occupancy >= 1).all() and occupancy.sum() > 256 * 256


def segments_for(rng, tris, count):
    """Random segments over (and beyond) the soup's box: long, short, ending on triangle edges,
    and grazing on purpose (through edge midpoints and vertices at mid-span)."""
    points = tris.reshape(-1, 3)
    lo, hi = points.min(0) - 0.5, points.max(0) + 0.5
    return grazing_segments(rng, tris, count, lo, hi, axis_parallel=False)


@pytest.mark.parametrize("buckets", [1, 4, 16])
def test_traversal_matches_brute_force(gpu, buckets):
    """≥ 10,000 random segments over three soups and lights (a spot whose plane cuts the soup, a
    spot above it, a directional light): the light-map walk finds a hit exactly when testing
    every triangle does (GPU brute force, same Möller–Trumbore), and both agree with a float64
    reference except for segments grazing a decision boundary (segment_hits: within 2e-5 m of
    an edge or 2e-5 of the t cut-offs), which are counted and reported."""
    from wgpu_il.passes.blocked import trace_segments
    from wgpu_il.reference.visibility import segment_hits

    total = 0
    report = []
    for seed, (light, count, size) in enumerate([("spot_inside", 150, 32), ("spot_above", 250, 48),
                                                 ("directional", 100, 24)]):
        rng = np.random.default_rng(40 + seed)
        tris = random_scene(rng, count)
        lm, *_ = build_lightmap(gpu, tris, light, size, buckets)
        assert lm.read_state()["overflow"] == 0
        p0, p1, on_purpose = segments_for(rng, tris, 3500)
        r = trace_segments(lm, p0, p1)
        assert r["structure_complete"].all() and r["brute_complete"].all()
        assert r["steps"].max() <= 2 * size, "DDA took more steps than a segment can cross texels"
        hit, graze = segment_hits(p0, p1, tris)
        vs_brute = r["structure"] != r["brute"]
        vs_f64 = r["structure"] != hit
        assert np.all(graze[vs_brute] < 1), f"non-grazing map ≠ brute: graze {graze[vs_brute][:5]}"
        assert np.all(graze[vs_f64] < 1), f"non-grazing map ≠ float64: graze {graze[vs_f64][:5]}"
        assert vs_brute.sum() <= 2 and (vs_f64 & ~on_purpose).sum() <= 0.001 * len(p0)
        total += len(p0)
        report.append(f"{light}: {int(hit.sum())}/{len(p0)} blocked, map≠GPU brute {int(vs_brute.sum())}, "
                      f"map≠float64 {int(vs_f64.sum())} ({int((vs_f64 & on_purpose).sum())} of them "
                      f"through edges/vertices on purpose), grazing segments {int((graze < 1).sum())}, "
                      f"≤ {int(r['visits'].max())} triangle tests and {int(r['steps'].max())} texels "
                      "per segment")
    print(f"B={buckets}, {total} segments; " + "; ".join(report))
    assert total >= 10_000


def test_buckets_test_fewer_triangles(gpu):
    """The point of the buckets: the same answers with fewer triangle tests per segment."""
    from wgpu_il.passes.blocked import trace_segments

    rng = np.random.default_rng(60)
    tris = random_scene(rng, 300)
    p0, p1, _ = segments_for(rng, tris, 2000)
    visits, blocked = {}, {}
    for b in (1, 8):
        lm, *_ = build_lightmap(gpu, tris, "spot_above", 32, b)
        r = trace_segments(lm, p0, p1)
        visits[b], blocked[b] = int(r["visits"].sum()), r["structure"]
    assert (blocked[1] != blocked[8]).sum() <= 2
    print(f"triangle tests: B=1 {visits[1]}, B=8 {visits[8]}")
    assert visits[8] < visits[1]


def test_node_pool_overflow_grows_and_limit_raises(gpu):
    """A 10-node pool: the counter counts every node needed, check() grows the pool to ≥ 1.25×
    and the rebuilt map matches the footprint; past the binding limit: PoolOverflowError."""
    from wgpu_il.errors import PoolOverflowError

    rng = np.random.default_rng(70)
    tris = random_scene(rng, 120)
    lm, points, triangles = build_lightmap(gpu, tris, "spot_above", 16, 2, capacity=10)
    state = lm.read_state()
    assert state["overflow"] & 1 and state["nodes"] > 10
    assert lm.check() is False and lm.capacity >= 1.25 * state["nodes"]
    build_once(gpu, lm)
    assert lm.check() is True
    compare_with_footprint(lm, points, triangles)
    # 30 big triangles under a 2 KiB binding limit: the head (16² + 1 lists) and the packed
    # vertices (30 × 48 B) fit, the nodes do not
    big = rng.uniform(0, 1, (30, 3, 3)).astype(np.float32) * np.float32([3.0, 1.5, 2.0])
    small, *_ = build_lightmap(gpu, big, "directional", 16, 1, capacity=10, storage_limit=2048)
    assert small.read_state()["nodes"] * 8 > 2048
    with pytest.raises(PoolOverflowError, match=r"(?s)need \d+ list nodes.*2048 bytes.*lightmap_size"):
        small.check()


# ----------------------------------------------------------------------------- occupancy


def surface_segments(rng, points, triangles, count, offset):
    """Segments between random points of the surfaces, each lifted `offset` along its front
    normal and facing the other end: the segments the blocked-IL pass traces (receiver ↔ VPL)."""
    tri = np.asarray(points, np.float64)[np.asarray(triangles)]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(normal, axis=-1)
    normal /= np.maximum(area, 1e-30)[:, None]

    def sample(n):
        t = rng.choice(len(tri), n, p=area / area.sum())
        a, b = rng.uniform(size=(2, n))
        flip = a + b > 1
        a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
        x = tri[t, 0] + a[:, None] * (tri[t, 1] - tri[t, 0]) + b[:, None] * (tri[t, 2] - tri[t, 0])
        return x + offset * normal[t], normal[t]

    out0, out1 = [], []
    while sum(len(o) for o in out0) < count:
        x0, n0 = sample(4 * count)
        x1, n1 = sample(4 * count)
        facing = (np.sum(n0 * (x1 - x0), -1) > 0) & (np.sum(n1 * (x0 - x1), -1) > 0)
        out0.append(x0[facing])
        out1.append(x1[facing])
    return (np.concatenate(out0)[:count].astype(np.float32),
            np.concatenate(out1)[:count].astype(np.float32))


def check_occupancy(occ, p0, p1, tris):
    """The occupancy guarantee, segment by segment: a segment with a brute-force hit (float64)
    in a cell the walk does not ignore is blocked. Ignored: the first `skip` cells of the walk when
    p0 lies in the grid, the last `skip` when p1 does (ordered cells of the exact segment).
    Returns (violations that are not grazing, grazing ones, over-blocked, not blocked by brute)."""
    from wgpu_il.passes.blocked import trace_segments
    from wgpu_il.reference.lightmap import segment_cells, segment_hit_params
    from wgpu_il.reference.visibility import segment_hits

    s, skip = occ.setup, occ.skip
    r = trace_segments(occ, p0, p1)
    assert r["structure_complete"].all()
    hit, graze = segment_hits(p0, p1, tris)
    seg, _, t = segment_hit_params(p0, p1, tris)
    required = np.zeros(len(p0), bool)
    near_face = np.zeros(len(p0), bool)
    for i in np.unique(seg):
        cells, spans, inside0, inside1 = segment_cells(p0[i], p1[i], s.origin, s.cell, s.n)
        first = skip if inside0 else 0
        last = len(cells) - (skip if inside1 else 0)
        keep = cells[first:max(first, last)]
        x = p0[i].astype(np.float64) + t[seg == i][:, None] * (p1[i] - p0[i]).astype(np.float64)
        f = (x - s.origin) / s.cell
        hit_cells = np.floor(f).astype(int)
        near_face[i] = np.any(np.abs(f - np.round(f)) < 1e-4) or np.any(np.diff(spans.ravel()) < 1e-6)
        required[i] = any((keep == c).all(axis=1).any() for c in hit_cells)
    missed = required & ~r["structure"]
    grazing = missed & ((graze < 1) | near_face)
    over = r["structure"] & ~hit & (graze >= 1)
    return int((missed & ~grazing).sum()), int(grazing.sum()), int(over.sum()), int((~hit).sum()), r


def test_occupancy_bits_match_cpu_voxelisation(gpu):
    """A cell is occupied exactly when the CPU's SAT voxelisation says a triangle overlaps it."""
    from wgpu_il.passes.structures.grid import GridSetup, grid_box
    from wgpu_il.passes.structures.occupancy import OccupancyPass
    from wgpu_il.reference.visibility import voxelize

    rng = np.random.default_rng(80)
    tris = random_scene(rng, 200)
    points, triangles, pos, idx = upload(gpu, tris)
    n = 16
    origin, cell = grid_box(points, n)
    occ = OccupancyPass(gpu, big_cells=27)
    occ.configure(pos, idx, GridSetup(n, origin, cell, np.array([[0, len(triangles)]], np.uint32),
                                      0.0, len(triangles), 0))
    build_once(gpu, occ)
    assert occ.check() and occ.read_state()["big"] > 0
    flags = occ.occupancy().ravel()
    assert flags.sum() == occ.read_state()["occupied"]
    c, _, margin = voxelize(points, triangles, origin, cell, n)
    must = np.zeros(n ** 3, bool)
    must[c[margin <= 0]] = True
    may = np.zeros(n ** 3, bool)
    may[c[margin <= 1e-5]] = True
    assert np.all(flags[must] == 1) and np.all(flags[~may] == 0)


@pytest.mark.parametrize("scene,n,skip", [("soup", 16, 1), ("soup", 12, 2), ("cornell", 16, 1),
                                          ("occluder", 16, 1)])
def test_occupancy_blocks_every_hit_outside_the_end_cells(gpu, scene, n, skip):
    """Every segment with a brute-force hit in a cell the walk does not ignore is blocked by the
    occupancy grid (up to hits within f32 rounding of a cell face or the grazing rule); the rate
    at which it over-blocks (blocked, though no triangle is hit) is reported. Soup: random
    segments; Cornell box and occluder: segments between their surfaces, lifted as the blocked-IL
    pass lifts receivers and VPLs, facing each other."""
    from wgpu_il import Renderer
    from wgpu_il.passes.structures.base import SHADOW_OFFSET
    from wgpu_il.passes.structures.occupancy import OccupancyPass

    rng = np.random.default_rng(90 + n + skip)
    occ = OccupancyPass(gpu)
    if scene == "soup":
        tris = random_scene(rng, 150)
        points, triangles, pos, idx = upload(gpu, tris)
        from wgpu_il.passes.structures.grid import GridSetup, grid_box

        origin, cell = grid_box(points, n)
        occ.configure(pos, idx, GridSetup(n, origin, cell, np.array([[0, len(triangles)]], np.uint32),
                                          0.0, len(triangles), 0), skip)
        p0, p1, _ = segments_for(rng, tris, 3000)
    else:
        sc = make_cornell() if scene == "cornell" else make_occluder()
        gpu_scene = Renderer(8, 8).upload(sc)
        occ.prepare(sc, gpu_scene, n, None, skip)
        points, triangles = gpu_scene.world_positions, gpu_scene.world_triangles
        tris = points[triangles]
        offset = SHADOW_OFFSET * float(np.linalg.norm(np.subtract(*gpu_scene.bounds)))
        p0, p1 = surface_segments(rng, points, triangles, 3000, offset)
    build_once(gpu, occ)
    missed, grazing, over, clear, r = check_occupancy(occ, p0, p1, tris)
    blocked = int(r["brute"].sum())
    print(f"{scene} N={n} skip={skip}: {len(p0)} segments, {blocked} blocked by brute force; "
          f"misses outside the end cells: {missed} (+{grazing} grazing); over-blocked "
          f"{over} of {clear} clear segments = {over / max(clear, 1):.1%}")
    assert missed == 0
    assert grazing <= 0.002 * len(p0)


# ----------------------------------------------------------------------------- in the frame


@pytest.mark.parametrize("mode", [m for m in structure_names() if m.startswith("lightmap")])
@pytest.mark.parametrize("scene,settings", [
    ("cornell", dict(il="kernel", rsm_size=32, kernel=7, vpl_level=0)),
    ("occluder", dict(il="full", rsm_size=16))])
def test_frame_equals_brute_force(mode, scene, settings):
    """The blocked IL through the light map equals brute force's in the frame (the occluder's
    blocker straddles the spot's plane: its shadow comes through the near list); the occluder's
    dense walks exceed lavapipe's loop budget at 64 VPLs per invocation, which the pass notices
    and retraces with fewer."""
    from wgpu_il import Renderer

    make = make_cornell if scene == "cornell" else make_occluder
    size = 128 if scene == "occluder" else 64  # 128: long texel walks
    kw = dict(shadow_scale=0.5, lightmap_size=size, **settings)
    brute = Renderer(48, 40, shadows="brute", **kw).render(make(), buffers=["shadow.blocked_lowres"])
    f = Renderer(48, 40, shadows=mode, **kw).render(make())
    a, b = f.buffers["shadow.blocked_lowres"], brute.buffers["shadow.blocked_lowres"]
    np.testing.assert_array_equal(a[..., 3], b[..., 3])
    # partial sums may group VPLs differently after a retrace: float rounding only
    np.testing.assert_allclose(a[..., :3], b[..., :3], rtol=1e-5, atol=1e-7)
    assert b[..., :3].sum() > 0
    occupancy = f.buffers["lightmap.occupancy"]
    assert occupancy.shape == (size, size) and occupancy.dtype == np.uint32
    near = f.stats["lightmap_nodes"] - int(occupancy.sum())  # near-list entries
    assert near >= 0 and f.stats["lightmap_size"] == size
    if scene == "occluder" and mode == "lightmap" and Renderer(8, 8).gpu.info.get("adapter_type") == "CPU":
        assert f.stats["blocked_retraces"] >= 1, "lavapipe's loop limit was expected here"
    assert f.stats["lightmap_buckets"] == (4 if mode == "lightmap-buckets" else 1)
    print(f"{scene} {mode}: {f.stats['segments_traced']} segments, {f.stats['lightmap_nodes']} "
          f"nodes ({near} on the near list), VPLs per invocation {f.stats['vpl_chunk']} after "
          f"{f.stats['blocked_retraces']} retraces")


def test_tiny_node_pool_grows_to_the_same_result():
    """A 16-node light-map pool overflows, grows and rebuilds the frame: bit-identical to the
    frame with an estimated pool."""
    from wgpu_il import Renderer

    kw = dict(il="full", rsm_size=16, lightmap_size=32, shadow_scale=0.5)
    for mode in ("lightmap", "lightmap-buckets"):
        normal = Renderer(48, 40, shadows=mode, **kw).render(make_occluder())
        tiny = Renderer(48, 40, shadows=mode, node_capacity=16, **kw).render(make_occluder())
        assert tiny.stats["lightmap_rebuilds"] >= 1 and normal.stats["lightmap_rebuilds"] == 0
        assert tiny.stats["lightmap_capacity"] >= 1.25 * tiny.stats["lightmap_nodes"] > 16
        assert tiny.stats["lightmap_nodes"] == normal.stats["lightmap_nodes"]
        for name in ("shadow.blocked_lowres", "lightmap.occupancy", "hdr"):
            np.testing.assert_array_equal(tiny.buffers[name], normal.buffers[name], err_msg=name)


def test_occupancy_in_the_frame():
    """The occupancy grid's debug view reuses grid.occupancy (0/1 per cell); it darkens the
    occluder's shadow region as the exact grid does (it may only over-block there)."""
    from test_shadows import OCCLUDER, SIZE, region_radiance

    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import OCCLUDER_SHADOW_REGION

    off = Renderer(*SIZE, shadows="off", **OCCLUDER).render(make_occluder(), buffers=["gbuffer.position"])
    f = Renderer(*SIZE, shadows="occupancy", **OCCLUDER).render(make_occluder())
    grid = Renderer(*SIZE, shadows="grid", **OCCLUDER).render(make_occluder(), buffers=["gbuffer.position"])
    flags = f.buffers["grid.occupancy"]
    assert flags.shape == (16, 16, 16) and flags.dtype == np.uint32 and set(np.unique(flags)) <= {0, 1}
    assert flags.sum() == f.stats["occupied_cells"] > 0 and f.stats["occupancy_skip"] == 1
    keep = region_radiance(f, OCCLUDER_SHADOW_REGION) / region_radiance(off, OCCLUDER_SHADOW_REGION)
    keep_grid = region_radiance(grid, OCCLUDER_SHADOW_REGION) / region_radiance(off, OCCLUDER_SHADOW_REGION)
    print(f"occluder shadow region keeps {keep[0]:.3f} (occupancy) vs {keep_grid[0]:.3f} (grid)")
    assert np.all(keep <= keep_grid + 1e-6)
    # blocked IL over-blocks: never less blocked light than the exact structure per pixel
    lowres = ["shadow.blocked_lowres"]
    exact = Renderer(48, 40, shadows="grid", **OCCLUDER).render(make_occluder(), buffers=lowres)
    approx = Renderer(48, 40, shadows="occupancy", **OCCLUDER).render(make_occluder(), buffers=lowres)
    assert approx.buffers[lowres[0]][..., :3].sum() >= exact.buffers[lowres[0]][..., :3].sum()


def test_structures_follow_a_moving_blocker():
    """Every structure is rebuilt each frame: moving the occluder's blocker changes the light
    map's lists and the occupancy bits, and the exact ones still equal brute force."""
    from wgpu_il import Renderer

    scene = make_occluder()
    blocker = next(m for m in scene.meshes if m.name == "blocker")
    home = blocker.transform.copy()
    moved = home.copy()
    moved[0, 3] += 0.8
    kw = dict(il="full", rsm_size=16, lightmap_size=32, grid=8, shadow_scale=0.5)
    renderers = {m: Renderer(48, 40, shadows=m, **kw)
                 for m in ("brute", "lightmap-buckets", "occupancy")}
    views = {}
    for transform in (home, moved):
        blocker.transform = transform
        frames = {m: r.render(scene) for m, r in renderers.items()}
        np.testing.assert_allclose(frames["lightmap-buckets"].buffers["shadow.blocked_lowres"],
                                   frames["brute"].buffers["shadow.blocked_lowres"], rtol=1e-5,
                                   atol=1e-7)
        views[transform is moved] = (frames["lightmap-buckets"].buffers["lightmap.occupancy"],
                                     frames["occupancy"].buffers["grid.occupancy"])
    assert not np.array_equal(views[False][0], views[True][0])
    assert not np.array_equal(views[False][1], views[True][1])


def test_cli_structures(tmp_path):
    from wgpu_il.cli import main

    for mode, extra in (("lightmap-buckets", ["--lightmap-size", "32", "--lightmap-buckets", "2"]),
                        ("occupancy", ["--grid", "8", "--occupancy-skip", "2"])):
        out = tmp_path / f"{mode}.png"
        assert main(["render", "occluder", "--width", "32", "--height", "24", "--rsm-size", "16",
                     "--il", "full", "--shadows", mode, *extra, "--shadow-scale", "0.5",
                     "-o", str(out)]) == 0
        assert out.stat().st_size > 0
    # the debug views as pictures: the map's S×S counts, the grid's slice mosaic
    from PIL import Image

    for mode, name, shape in (("lightmap", "lightmap.occupancy", (32, 32, 3)),
                              ("occupancy", "grid.occupancy", (28, 28, 3))):
        out = tmp_path / f"{name}.png"
        assert main(["render", "occluder", "--width", "32", "--height", "24", "--rsm-size", "16",
                     "--il", "full", "--shadows", mode, "--grid", "8", "--lightmap-size", "32",
                     "--buffer", name, "-o", str(out)]) == 0
        assert np.asarray(Image.open(out)).shape == shape


def test_compare_shadows_writes_table(tmp_path):
    """`wgpu-il compare-shadows` (wgpu_il.bench.compare) on a tiny Cornell box: one row per structure,
    exact structures at zero error against brute force, occupancy above it; JSON and markdown."""
    import json

    from wgpu_il.cli.compare_shadows import main

    out = tmp_path / "cmp.json"
    assert main(["cornell", "--size", "32x24", "--kernel", "3", "--rsm-size", "16", "--frames", "1",
                 "--warmup", "1", "--repeat", "1", "--set", "grid=8", "--set", "lightmap_size=16",
                 "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    rows = {r["structure"]: r for r in doc["scenes"][0]["rows"]}
    assert list(rows) == ["grid", "lightmap", "lightmap-buckets", "occupancy", "bvh", "proxies",
                          "brute"]
    assert doc["scenes"][0]["reference"] == "brute"
    for mode in ("grid", "lightmap", "lightmap-buckets", "bvh"):
        assert rows[mode]["rel_rmse"] < 1e-6 and rows[mode]["memory_bytes"] > 0
    assert rows["brute"]["memory_bytes"] == 0 and rows["occupancy"]["rel_rmse"] > 0
    assert rows["proxies"]["rel_rmse"] > 0
    assert all(rows[m]["segments"] == rows["brute"]["segments"] > 0 for m in rows)
    md = out.with_suffix(".md").read_text()
    assert md.count("| cornell") == 7 and "rel. RMSE" in md
    assert main(["--structures", "bogus", "--out", str(out)]) == 1
    assert main(["--set", "grid", "--out", str(out)]) == 1
    assert main(["--scene-set", "occluder:nope=1", "--out", str(out)]) == 1
