"""Indirect shadows through a GPU-built BVH (issue 16): the build against its numpy reference
(Morton codes, sorted order, hierarchy, boxes), the traversal against brute force, refit against
rebuild, and shadows="bvh" in the frame against shadows="brute"."""

import numpy as np
import pytest
import wgpu

from wgpu_il.reference import bvh as ref

from conftest import build_once, grazing_segments, move_blocker, triangle_soup


def random_scene(rng, count):
    """A triangle soup (conftest.triangle_soup) with some exact duplicates (equal Morton codes:
    the sort's stability and Karras' index tie-break)."""
    tris = triangle_soup(rng, count, sizes=(0.02, 0.2, 0.6))
    dup = rng.integers(0, count, count // 10)
    tris[rng.integers(0, count, len(dup))] = tris[dup]
    return tris.astype(np.float32)


def build(gpu, tris, refit=False, max_groups=None, storage_limit=None):
    from wgpu_il.passes.structures.bvh import BvhSetup, BvhStructure

    points = tris.reshape(-1, 3).astype(np.float32)
    d = gpu.device
    usage = wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST
    pos = d.create_buffer_with_data(data=points.ravel(), usage=usage)
    idx = d.create_buffer_with_data(data=np.arange(points.shape[0], dtype=np.uint32), usage=usage)
    bvh = BvhStructure(gpu, storage_limit=storage_limit, refit=refit)
    if max_groups:
        bvh.max_groups = max_groups
    lo, hi = points.min(0).astype(np.float64), points.max(0).astype(np.float64)
    bvh.configure(pos, idx, BvhSetup(lo, hi, np.array([[0, len(tris)]], np.uint32), 0.0, len(tris)))
    record(gpu, bvh)
    return bvh, pos


def record(gpu, bvh):
    build_once(gpu, bvh)
    assert bvh.check()


def assert_wide_nodes(nodes, bounds, children, pad):
    """4-wide trace nodes (reference.pack_wide's layout, the GPU's or numpy's) against the exact
    boxes `bounds` of their hierarchy: each slot names the node reference.wide_slots picks; its
    dequantised box contains the exact box and the padded one the trace tests
    (conservative: lower bounds rounded down, upper up), by less than one step of the node's
    scale more (tight); an empty slot is WIDE_EMPTY with the whole node's box. Returns the
    number of empty slots."""
    n = (len(bounds) + 1) // 2
    u = ref.unpack_wide(nodes)
    slots = ref.wide_slots(children, n, bounds)
    valid = slots >= 0
    want_refs = np.where(slots >= n - 1, ref.LEAF | (slots - (n - 1)), slots)
    np.testing.assert_array_equal(u["refs"], np.where(valid, want_refs, ref.WIDE_EMPTY))
    box = u["boxes"][valid]                                       # (slots, lo/hi, axis)
    exact = np.asarray(bounds, np.float32)[slots[valid]]
    padded = ref.padded_bounds(bounds, pad)[slots[valid]]
    step = np.broadcast_to(u["scale"][:, None, :], valid.shape + (3,))[valid]
    assert np.all(box[:, 0] <= exact[:, 0]) and np.all(box[:, 1] >= exact[:, 1]), \
        "a quantised box cuts into its exact box"
    # the GPU pads in float32 too: an ulp either way of numpy's padding
    assert np.all(box[:, 0] <= np.nextafter(padded[:, 0], np.float32(np.inf)))
    assert np.all(box[:, 1] >= np.nextafter(padded[:, 1], -np.float32(np.inf)))
    assert np.all(padded[:, 0] - box[:, 0] <= step) and np.all(box[:, 1] - padded[:, 1] <= step), \
        "a quantised bound lies more than one step outside its box"
    # dequantising rounds nothing: origin + q·scale in float64 is the float32 box
    exact64 = (u["origin"][:, None, None, :].astype(np.float64)
               + u["q"].astype(np.float64) * u["scale"][:, None, None, :])
    np.testing.assert_array_equal(exact64, u["boxes"].astype(np.float64))
    empty = ~valid
    assert np.all(u["q"][empty][:, 0] == 0) and np.all(u["q"][empty][:, 1] == ref.QUANT_MAX)
    return int(empty.sum())


def assert_matches_reference(bvh, tris):
    """The GPU build equals reference.build bit for bit, and is a valid hierarchy; its 4-wide
    trace nodes are conservative and tight (assert_wide_nodes) and equal reference.pack_wide's
    (bit for bit on lavapipe; a GPU that fuses the box padding's multiply-add may move an
    origin by a quantisation step)."""
    setup = bvh.setup
    want = ref.build(tris, setup.lo, setup.hi)
    got = bvh.read_build()
    n = len(tris)
    np.testing.assert_array_equal(got["sorted_codes"], want["sorted_codes"])  # codes + sort
    np.testing.assert_array_equal(got["order"], want["order"])  # stable: ties in blocker order
    np.testing.assert_array_equal(got["children"], want["children"])
    np.testing.assert_array_equal(got["parents"], want["parents"])
    np.testing.assert_array_equal(got["bounds"], want["bounds"])
    np.testing.assert_array_equal(got["leaves"], tris[want["order"]])
    shape = ref.check_hierarchy(got["children"], got["parents"], n)
    assert_wide_nodes(got["nodes"], got["bounds"], got["children"], setup.pad)
    wide = ref.pack_wide(want["bounds"], want["children"], setup.pad)
    same = np.all(got["nodes"] == wide, axis=1)
    assert same.mean() >= 0.99 if n > 100 else same.all(), f"{int((~same).sum())} nodes ≠ numpy"
    if n > 1:  # every parent box contains its children's
        kids = got["bounds"][got["children"].reshape(-1)].reshape(n - 1, 2, 2, 3)
        parent = got["bounds"][:n - 1]
        assert np.all(parent[:, None, 0] <= kids[:, :, 0]) and np.all(parent[:, None, 1] >= kids[:, :, 1])
    return want, shape


@pytest.mark.parametrize("count", [1, 2, 3, 37, 2500, 6000])
def test_gpu_build_equals_numpy_reference(gpu, count):
    """Same Morton codes, same stable sorted order (more than one 2048-key radix block at 2500
    and 6000), same Karras children and parents, same boxes; every leaf reached once from the
    root and every parent box contains its children."""
    rng = np.random.default_rng(count)
    tris = random_scene(rng, count)
    bvh, _ = build(gpu, tris)
    want, shape = assert_matches_reference(bvh, tris)
    ties = len(want["sorted_codes"]) - len(np.unique(want["sorted_codes"]))
    print(f"{count} triangles: depth {shape['depth']}, {ties} equal-code neighbours, "
          f"longest leaf walk {bvh.read_state()['max_walk']}")
    if count >= 2500:
        assert ties > 0, "duplicates should give equal codes (tie-break not exercised)"


def test_two_dimensional_dispatch_builds_the_same(gpu):
    """Beyond the per-dimension workgroup limit the 1D stages spread over y: same BVH."""
    tris = random_scene(np.random.default_rng(7), 300)
    bvh, _ = build(gpu, tris, max_groups=4)
    assert -(-(2 * 300 - 1) // 64) > 4
    assert_matches_reference(bvh, tris)


def awkward_scene(rng, count):
    """Triangles the quantisation finds hard: millimetre triangles 3 km from the origin (their
    float32 spacing, 0.24 mm, near the box padding), negative coordinates, flat ones (a zero
    extent on an axis: a box of padding alone) and metre-sized ones beside them in one node."""
    tris = random_scene(rng, count).astype(np.float64)
    far = rng.random(count) < 0.4
    tris[far] = tris[far, :1] + (tris[far] - tris[far, :1]) * 0.002 + np.array([-3000.0, 2500.0, 1.0])
    flat = rng.random(count) < 0.3
    axis = rng.integers(0, 3)
    tris[flat, :, axis] = tris[flat, :1, axis]
    return tris.astype(np.float32)


@pytest.mark.parametrize("seed", [40, 41, 42])
def test_quantised_boxes_contain_their_exact_boxes(seed):
    """reference.pack_wide alone (no GPU), over random and awkward scenes: every slot's 8-bit box
    contains its exact and its padded box, by less than one quantisation step more, and
    dequantises exactly (assert_wide_nodes)."""
    rng = np.random.default_rng(seed)
    for tris in (random_scene(rng, 500), awkward_scene(rng, 500)):
        pts = tris.reshape(-1, 3)
        lo, hi = pts.min(0).astype(np.float64), pts.max(0).astype(np.float64)
        built = ref.build(tris, lo, hi)
        pad = 1e-5 * float(np.max(hi - lo))
        empty = assert_wide_nodes(ref.pack_wide(built["bounds"], built["children"], pad),
                                  built["bounds"], built["children"], pad)
        assert empty > 0  # every tree has leaf children: some nodes hold fewer than 4


def test_gpu_quantises_awkward_boxes_as_numpy(gpu):
    """The GPU's pack over the awkward scene: the same nodes as numpy's and conservative; and
    its traversal still equals brute force (the quantisation never culls a triangle)."""
    from wgpu_il.passes.blocked import trace_segments

    rng = np.random.default_rng(43)
    tris = awkward_scene(rng, 800)
    bvh, _ = build(gpu, tris)
    assert_matches_reference(bvh, tris)
    far = tris[:, 0, 0] < -1000
    for group in (far, ~far):  # segments among the far millimetre triangles and the others
        t = tris[group]
        lo, hi = t.reshape(-1, 3).min(0), t.reshape(-1, 3).max(0)
        p0, p1, _ = grazing_segments(rng, t, 2000, lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
        r = trace_segments(bvh, p0, p1)
        assert r["structure_complete"].all() and int(r["brute"].sum()) > 50
        np.testing.assert_array_equal(r["structure"], r["brute"])


def test_empty_slots_are_never_entered(gpu):
    """A node whose children open into fewer than 4 nodes (leaves reached on both sides): its
    empty slots' boxes are the whole node, so every walk through it enters their boxes and
    only the WIDE_EMPTY reference turns them away. Segments aimed through such nodes: the
    numpy walk meets empty boxes thousands of times (2,767 over 1,500 segments), and the GPU's
    steps and triangle tests equal it segment for segment (an empty slot taken for a leaf would
    add a test; for a node, steps)."""
    from wgpu_il.passes.blocked import trace_segments

    rng = np.random.default_rng(50)
    tris = random_scene(rng, 120)
    bvh, _ = build(gpu, tris)
    got = bvh.read_build()
    u = ref.unpack_wide(got["nodes"])
    with_empty = np.nonzero((u["refs"] == ref.WIDE_EMPTY).any(axis=1))[0]
    assert len(with_empty) > 10
    # through the node's box: from a random point outside to the box centre's mirror image
    boxes = u["boxes"][with_empty]
    centre = 0.5 * (boxes[:, :, 0].min(axis=1) + boxes[:, :, 1].max(axis=1))
    pick = centre[rng.integers(0, len(centre), 1500)]
    p0 = (pick + rng.normal(0, 1.0, pick.shape)).astype(np.float32)
    p1 = (2 * pick - p0).astype(np.float32)
    r = trace_segments(bvh, p0, p1)
    assert r["structure_complete"].all()
    np.testing.assert_array_equal(r["structure"], r["brute"])
    built = ref.build(tris, bvh.setup.lo, bvh.setup.hi)
    counts = {}
    walks = [ref.trace(built, tris, p0[i], p1[i], pad=bvh.setup.pad, nodes=got["nodes"],
                       counts=counts) for i in range(len(p0))]
    print(f"{len(with_empty)} of {len(got['nodes'])} nodes with empty slots; empty boxes entered "
          f"{counts.get('empty_boxes_entered', 0)} times over {len(p0)} segments")
    assert counts.get("empty_boxes_entered", 0) > 1000
    np.testing.assert_array_equal([w[1] for w in walks], r["steps"])
    np.testing.assert_array_equal([w[2] for w in walks], r["visits"])


@pytest.mark.parametrize("seed,count", [(20, 60), (21, 150), (22, 400), (23, 1), (24, 2), (25, 3)])
def test_traversal_matches_brute_force(gpu, seed, count):
    """≥ 10,000 segments over three scenes (and BVHs of 1, 2, 3 leaves): the BVH walk finds a hit exactly when the
    brute-force loop over every triangle does (the same Möller–Trumbore, so any difference would
    be a box that wrongly culled a triangle), both agree with float64 except for grazing
    segments, and nodes fetched / triangles tested equal the numpy reference traversal of the
    4-wide nodes, which fetches under 3/4 of the binary walk's nodes."""
    from wgpu_il.passes.blocked import trace_segments
    from wgpu_il.reference.visibility import segment_hits

    rng = np.random.default_rng(seed)
    tris = random_scene(rng, count)
    bvh, _ = build(gpu, tris)
    lo, hi = bvh.setup.lo - 0.5, bvh.setup.hi + 0.5
    p0, p1, on_purpose = grazing_segments(rng, tris, 3500, lo, hi)
    r = trace_segments(bvh, p0, p1)
    assert r["structure_complete"].all() and r["brute_complete"].all()
    bvh_vs_brute = int((r["structure"] != r["brute"]).sum())
    hit, graze = segment_hits(p0, p1, tris)
    disagree = r["structure"] != hit
    print(f"seed {seed}: {len(p0)} segments, {int(hit.sum())} blocked; BVH≠GPU brute: "
          f"{bvh_vs_brute}; GPU≠float64: {int((disagree & ~on_purpose).sum())} random, "
          f"{int((disagree & on_purpose).sum())} grazing on purpose; mean nodes "
          f"{r['steps'].mean():.2f}, triangle tests {r['visits'].mean():.2f} (brute "
          f"{count})")
    assert bvh_vs_brute == 0
    assert int((disagree & (graze >= 1)).sum()) == 0
    assert (disagree & ~on_purpose).sum() <= 0.001 * len(p0)
    # The walk itself: same nodes and tests as the reference, in the same order (not for the
    # grazing-on-purpose segments: float32 and float64 decide their triangles differently, and
    # a hit ends the walk)
    built = ref.build(tris, bvh.setup.lo, bvh.setup.hi)
    sample = rng.choice(np.nonzero(~on_purpose)[0], 300, replace=False)
    same = [ref.trace(built, tris, p0[i], p1[i], pad=bvh.setup.pad)
            == (r["structure"][i], r["steps"][i], r["visits"][i]) for i in sample]
    assert np.mean(same) >= 0.99, f"walk differs from the reference in {300 - sum(same)} of 300"
    if count > 3:  # the reference's own binary walk fetches about twice the nodes
        binary = np.mean([ref.trace_binary(built, tris, p0[i], p1[i], pad=bvh.setup.pad)[1]
                          for i in sample[:100]])
        print(f"reference walks: 4-wide {r['steps'][sample[:100]].mean():.2f} nodes, binary "
              f"{binary:.2f}")
        assert r["steps"][sample[:100]].mean() < 0.75 * binary


def test_refit_after_moving_equals_a_rebuild(gpu):
    """Move part of the geometry (rewrite positions in place, as GpuScene does): the refit keeps
    the old order and hierarchy with boxes of the moved triangles (= the reference's boxes for
    that hierarchy) and traces exactly as a fresh build and as brute force."""
    from wgpu_il.passes.blocked import trace_segments

    rng = np.random.default_rng(30)
    tris = random_scene(rng, 300)
    bvh, pos = build(gpu, tris, refit=True)
    before = bvh.read_build()
    moved = tris.copy()
    moved[:100] += np.float32([0.7, -0.3, 0.4])  # one "mesh" moves
    gpu.device.queue.write_buffer(pos, 0, moved.reshape(-1).astype(np.float32))
    record(gpu, bvh)
    assert bvh.last_record == "refit" and bvh.refits == 1 and bvh.builds == 1
    after = bvh.read_build()
    np.testing.assert_array_equal(after["order"], before["order"])
    np.testing.assert_array_equal(after["children"], before["children"])
    refit_bounds = ref.node_bounds(moved[before["order"]], before["children"])
    np.testing.assert_array_equal(after["bounds"], refit_bounds)
    # the pack ran after the refit: the kept hierarchy's 4-wide nodes over the moved boxes
    assert_wide_nodes(after["nodes"], after["bounds"], after["children"], bvh.setup.pad)
    np.testing.assert_array_equal(after["nodes"],
                                  ref.pack_wide(refit_bounds, before["children"], bvh.setup.pad))
    assert not np.array_equal(after["nodes"], before["nodes"])
    rebuilt, _ = build(gpu, moved)
    assert_matches_reference(rebuilt, moved)
    lo, hi = moved.reshape(-1, 3).min(0) - 0.3, moved.reshape(-1, 3).max(0) + 0.3
    p0, p1, _ = grazing_segments(rng, moved, 3000, lo, hi)
    a, b = trace_segments(bvh, p0, p1), trace_segments(rebuilt, p0, p1)
    print(f"refit: mean nodes {a['steps'].mean():.2f} vs rebuild {b['steps'].mean():.2f}; "
          f"{int(a['structure'].sum())} of {len(p0)} blocked")
    np.testing.assert_array_equal(a["structure"], b["structure"])
    np.testing.assert_array_equal(a["structure"], a["brute"])
    assert a["structure_complete"].all()


def test_structure_beyond_the_binding_limit_raises(gpu):
    """Buffers are sized from the triangle count: past the storage-binding limit, a one-line
    DeviceLimitError naming the fix, before anything is recorded."""
    from wgpu_il.errors import DeviceLimitError

    tris = random_scene(np.random.default_rng(8), 200)
    with pytest.raises(DeviceLimitError, match=r"200 blocker triangles need .*shadows='grid'"):
        build(gpu, tris, storage_limit=8192)


def test_cut_short_leaf_walk_is_never_silent(gpu):
    """The build's depth bit (a leaf with more ancestors than MAX_DEPTH) raises in check()."""
    from wgpu_il.errors import PoolOverflowError

    bvh, _ = build(gpu, random_scene(np.random.default_rng(9), 50))
    gpu.device.queue.write_buffer(bvh.state, 0, np.array([64, 1, 0, 0], np.uint32))
    with pytest.raises(PoolOverflowError, match="more than 64 ancestors"):
        bvh.check()


def test_automatic_structure_by_blocker_count():
    from wgpu_il.passes.structures.bvh import AUTO_BVH_MIN_TRIANGLES, AUTO_BVH_MIN_TRIANGLES_CPU, choose_structure

    assert choose_structure(34)[0] == "grid"
    assert choose_structure(AUTO_BVH_MIN_TRIANGLES - 1)[0] == "grid"
    assert choose_structure(AUTO_BVH_MIN_TRIANGLES)[0] == "bvh"
    assert choose_structure(AUTO_BVH_MIN_TRIANGLES_CPU - 1, cpu=True)[0] == "grid"
    mode, why = choose_structure(81_388, cpu=True)
    assert mode == "bvh" and "81388" in why and "AUTO_BVH_MIN_TRIANGLES_CPU" in why


# ----------------------------------------------------------------------------- in the frame


@pytest.mark.parametrize("il,rsm", [("kernel", 32), ("full", 16)])
def test_blocked_il_with_bvh_equals_brute(il, rsm):
    """shadow.blocked_lowres with shadows="bvh" equals shadows="brute" (the same triangle test,
    so only a wrongly culled box could differ; the grid tests allow grazing segments, none
    differ here), with far fewer triangle tests per segment."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    frames = {}
    for mode in ("brute", "bvh"):
        r = Renderer(48, 40, il=il, rsm_size=rsm, kernel=7, vpl_level=0, shadows=mode,
                     shadow_scale=0.5, d_min=0.01)
        frames[mode] = r.render(make_cornell())
    a, b = (frames[m].buffers["shadow.blocked_lowres"] for m in ("bvh", "brute"))
    s = frames["bvh"].stats
    rel = np.abs(a[..., :3] - b[..., :3]).sum() / b[..., :3].sum()
    print(f"{il}: {s['segments_traced']} segments, relative L1 bvh vs brute {rel:.3g}; tests per "
          f"segment {s['mean_triangle_tests']:.2f} (brute "
          f"{frames['brute'].stats['mean_triangle_tests']:.2f}), nodes {s['mean_dda_steps']:.2f}")
    assert b[..., :3].sum() > 0, "no blocked light: the test would prove nothing"
    np.testing.assert_array_equal(a[..., 3], b[..., 3])
    assert rel <= 1e-6
    assert s["bvh_leaves"] == 34 and s["bvh_update"] == "build"


def test_shadow_blockers_restrict_the_bvh():
    """Blockers from two separate triangle ranges (left wall, tall box): the BVH holds exactly
    those triangles (blocker order → triangle index) and traces as brute force over them."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    frames, renderers = {}, {}
    for mode in ("brute", "bvh"):
        r = renderers[mode] = Renderer(48, 40, rsm_size=32, kernel=7, vpl_level=0, shadows=mode,
                                       shadow_scale=0.5, shadow_blockers=("left_wall", "tall_box"))
        frames[mode] = r.render(make_cornell())
    bvh = renderers["bvh"].structure_for("bvh")
    assert len(bvh.setup.ranges) == 2 and bvh.leaves == 14
    wanted = np.concatenate([np.arange(f, f + c) for f, c in bvh.setup.ranges])
    np.testing.assert_array_equal(np.sort(bvh.read_build()["order"]), wanted)
    a, b = (frames[m].buffers["shadow.blocked_lowres"] for m in ("bvh", "brute"))
    assert b[..., :3].sum() > 0
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("refit", [False, True])
def test_moving_the_blocker_moves_the_bvh_shadow(refit):
    """Rebuilt (or refit) every frame: move the occluder's blocker 0.8 m along +x."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import OCCLUDER_SHADOW_REGION, make_occluder

    def region(frame, box):
        x = frame.buffers["gbuffer.position"]
        x0, x1, z0, z1 = box
        m = ((x[..., 3] > 0) & (np.abs(x[..., 1]) < 1e-3) & (x[..., 0] > x0) & (x[..., 0] < x1)
             & (x[..., 2] > z0) & (x[..., 2] < z1))
        assert m.sum() > 30
        return frame.color[m].mean(axis=0)[0]

    settings = dict(il="full", rsm_size=32)
    scene = make_occluder()
    off = Renderer(128, 104, shadows="off", **settings).render(scene)
    r = Renderer(128, 104, shadows="bvh", bvh_refit=refit, **settings)
    before = r.render(scene)
    move_blocker(scene)
    after = r.render(scene)
    behind_new = (0.6, 1.0, -0.1, 0.2)
    old = [region(f, OCCLUDER_SHADOW_REGION) / region(off, OCCLUDER_SHADOW_REGION) for f in (before, after)]
    new = [region(f, behind_new) / region(off, behind_new) for f in (before, after)]
    print(f"refit={refit}: old shadow {old[0]:.3f} → {old[1]:.3f}; new {new[0]:.3f} → {new[1]:.3f}; "
          f"{after.stats['bvh_update']}")
    assert old[0] < 0.5 and old[1] > 0.95
    assert new[0] > 0.95 and new[1] < 0.5
    assert after.stats["bvh_update"] == ("refit" if refit else "build")


def test_auto_shadows_choose_by_blocker_count(monkeypatch):
    """shadows="auto" resolves through choose_structure: the grid for the Cornell box's 34
    triangles; with the threshold lowered below 34, the BVH (same blocked IL as the grid
    within the grazing tolerance: both equal brute force here)."""
    from wgpu_il import Renderer
    from wgpu_il.passes.structures import bvh
    from wgpu_il.scenes.builtins import make_cornell

    settings = dict(rsm_size=16, kernel=3, vpl_level=0, shadows="auto", shadow_scale=0.5)
    grid = Renderer(32, 24, **settings).render(make_cornell())
    assert grid.stats["shadow_structure"] == "grid" and grid.stats["grid_nodes"] > 0
    assert "34 blocker triangles" in grid.stats["shadow_structure_why"]
    monkeypatch.setattr(bvh, "AUTO_BVH_MIN_TRIANGLES", 30)
    monkeypatch.setattr(bvh, "AUTO_BVH_MIN_TRIANGLES_CPU", 30)
    f = Renderer(32, 24, **settings).render(make_cornell())
    assert f.stats["shadow_structure"] == "bvh" and f.stats["bvh_leaves"] == 34
    np.testing.assert_array_equal(f.buffers["shadow.blocked_lowres"],
                                  grid.buffers["shadow.blocked_lowres"])


def test_driver_loop_limit_is_detected():
    """A segment gliding along a row of 200,000 coplanar tiny triangles, just above their plane:
    it enters every (padded) box and hits none, so the walk fetches every node it can reach
    (70,000 took 39,874 4-wide nodes and 140,000 took 60,453: within the limit). On lavapipe the
    loops are cut short after 65,535 iterations; the trace must say it is incomplete, not
    'clear'."""
    from wgpu_il.gpu.device import get_gpu
    from wgpu_il.passes.blocked import trace_segments

    gpu = get_gpu()
    count = 200_000
    base = np.array([[0.0, 0.0, 0.0], [0.0008, 0.0, 0.0], [0.0, 0.0008, 0.0]])
    tris = (base[None] + np.c_[np.arange(count) * 0.001, np.zeros(count),
                               np.zeros(count)][:, None, :]).astype(np.float32)
    bvh, _ = build(gpu, tris)
    lift = np.float32(0.5 * bvh.setup.pad)  # inside every box's padding, above every triangle
    p0 = np.array([[-0.01, 0.0001, lift]], np.float32)
    r = trace_segments(bvh, p0, np.array([[201.0, 0.0001, lift]], np.float32))
    print(f"nodes visited {r['steps'][0]}, triangles tested {r['visits'][0]}")
    assert not r["structure"][0]
    if gpu.info.get("adapter_type") == "CPU":
        assert not r["structure_complete"][0], "lavapipe's loop limit went unnoticed"
    else:
        assert r["structure_complete"][0]


def test_auto_shadows_report_each_frames_own_choice_with_frames_in_flight(monkeypatch):
    """With 3 frames in flight, a frame's shadow_structure and its why are that frame's, not
    the latest frame's: the blocker count falls under the threshold after frame 1 (the box's
    two blocks leave), so frames 0-1 trace the BVH and frames 2-3 the grid."""
    from wgpu_il import Renderer
    from wgpu_il.passes.structures import bvh
    from wgpu_il.scenes.builtins import make_cornell

    monkeypatch.setattr(bvh, "AUTO_BVH_MIN_TRIANGLES", 30)
    monkeypatch.setattr(bvh, "AUTO_BVH_MIN_TRIANGLES_CPU", 30)
    scene = make_cornell()
    full, walls = list(scene.meshes), [m for m in scene.meshes if len(m.indices) <= 2]
    assert sum(len(m.indices) for m in walls) < 30 <= sum(len(m.indices) for m in full)

    def requests():
        for i in range(4):
            scene.meshes = full if i < 2 else walls
            yield None

    r = Renderer(32, 24, rsm_size=16, kernel=3, vpl_level=0, shadows="auto", shadow_scale=0.5)
    frames = list(r.frames(scene, requests(), depth=3, buffers=()))
    counts = [sum(len(m.indices) for m in meshes) for meshes in (full, full, walls, walls)]
    for frame, count in zip(frames, counts):
        print(frame.stats["shadow_structure"], frame.stats["shadow_structure_why"])
        assert frame.stats["shadow_structure"] == ("bvh" if count >= 30 else "grid")
        assert f"{count} blocker triangles" in frame.stats["shadow_structure_why"]


def test_refit_first_frame_recorded_twice_is_built():
    """A frame recorded again because it timed more passes than the query set held
    (frame.encoder.encode drops the first recording) still holds the full build: with
    bvh_refit the dropped recording had marked the hierarchy built, so the submitted one only
    refit a never-built tree (before: DeviceLimitError, 65 invocations 'cut short' walking
    zeroed nodes; and bvh_builds 2 for one frame without refit)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    settings = dict(rsm_size=16, kernel=3, vpl_level=0, shadow_scale=0.5)
    brute = Renderer(32, 24, shadows="brute", **settings).render(make_cornell())
    for refit in (False, True):
        r = Renderer(32, 24, shadows="bvh", bvh_refit=refit, **settings)
        if not r.timer.enabled:
            pytest.skip("no timestamps on this adapter: frames are never recorded twice")
        r.timer.max_passes = 4  # every frame times more: the first is recorded again
        f = r.render(make_cornell())
        assert r.timer.max_passes > 4
        assert (f.stats["bvh_update"], f.stats["bvh_builds"], f.stats["bvh_refits"]) == ("build", 1, 0)
        np.testing.assert_array_equal(f.buffers["shadow.blocked_lowres"],
                                      brute.buffers["shadow.blocked_lowres"])


def test_refit_follows_blockers_that_moved_in_the_index_buffer():
    """shadow_blockers=("tall_box",) with bvh_refit, then the mesh list reordered (same
    triangle count: GpuScene reuses its buffers, the box's triangles now at 12-23 instead of
    10-21): the BVH must rebuild over the new range, not refit the old one (before: it kept
    triangles 10-21, half of them the short box's, and 143 of 4000 segments differed from brute
    force)."""
    from wgpu_il import Renderer
    from wgpu_il.passes.blocked import trace_segments
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    r = Renderer(16, 16, rsm_size=16, kernel=3, vpl_level=0, shadows="bvh", bvh_refit=True,
                 shadow_blockers=("tall_box",))
    r.render(scene, buffers=())
    bvh = r.structure_for("bvh")
    before = bvh.setup.ranges.tolist()
    scene.meshes = scene.meshes[::-1]
    f = r.render(scene, buffers=())
    assert bvh.setup.ranges.tolist() != before and f.stats["bvh_update"] == "build"
    first, count = bvh.setup.ranges[0]
    np.testing.assert_array_equal(np.sort(bvh.read_build()["order"]), np.arange(first, first + count))
    rng = np.random.default_rng(0)
    lo, hi = r.gpu_scene.bounds
    p0, p1 = (rng.uniform(lo, hi, (4000, 3)).astype(np.float32) for _ in range(2))
    t = trace_segments(bvh, p0, p1)
    assert t["brute"].sum() > 500
    np.testing.assert_array_equal(t["structure"], t["brute"])


def test_auto_shadows_pick_the_grid_where_the_bvh_exceeds_the_binding_limit(monkeypatch):
    """shadows="auto" (the default) never picks a BVH this GPU cannot bind: 1.5M blocker
    triangles need a 160 MiB packed node buffer, over the 128 MiB storage binding limit, so
    'auto' takes the grid (before: 'bvh', and the frame raised DeviceLimitError telling the user
    to choose shadows='grid' by hand); 1M triangles (107 MiB) still get the BVH. In the frame
    the renderer passes its own limit (a BVH made too big for it here: the grid, and why)."""
    from wgpu_il import Renderer
    from wgpu_il.passes.structures import bvh
    from wgpu_il.scenes.builtins import make_cornell

    limit = 128 << 20
    mode, why = bvh.choose_structure(1_500_000, storage_limit=limit)
    assert mode == "grid" and "160.2 MiB" in why and "128.0 MiB" in why
    assert bvh.choose_structure(1_000_000, storage_limit=limit)[0] == "bvh"
    monkeypatch.setattr(bvh, "AUTO_BVH_MIN_TRIANGLES", 30)
    monkeypatch.setattr(bvh, "AUTO_BVH_MIN_TRIANGLES_CPU", 30)
    monkeypatch.setattr(bvh, "buffer_sizes", lambda n: {"packed": 1 << 40})
    f = Renderer(16, 16, rsm_size=16, kernel=3, vpl_level=0, shadows="auto").render(
        make_cornell(), buffers=())
    assert f.stats["shadow_structure"] == "grid" and "storage binding" in f.stats["shadow_structure_why"]


def test_traced_direct_shadows_beyond_the_binding_limit_name_their_own_fix():
    """direct_shadows="traced" with a BVH too big to bind: the one-line error names the fix
    that applies, direct_shadows='map' (before: 'use shadows='grid'', already the setting)."""
    from wgpu_il import Renderer
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.scenes.builtins import make_cornell

    r = Renderer(16, 16, rsm_size=16, kernel=3, vpl_level=0, shadows="grid",
                 direct_shadows="traced")
    r.structure_for("bvh").storage_limit = 2048  # the Cornell box's 34 triangles need 3.7 KiB
    with pytest.raises(DeviceLimitError) as err:
        r.render(make_cornell(), buffers=())
    message = str(err.value)
    print(message)
    assert "direct_shadows='map'" in message and "shadows='grid'" not in message


def test_refit_rebuilds_once_the_tree_has_grown_loose(gpu):
    """bvh_refit on a tree whose geometry moved far: the build measures its tree (the internal
    boxes' surface area over the root's, the expected nodes a random line enters: numpy's
    reference.tree_area within 1%), and check() has the next frame rebuild once a refit's
    measure passes REFIT_MAX_GROWTH × the last build's. Half of a 2000-triangle soup moved 3 m
    (its box's width): before, the refit was kept for good at 2.3× the nodes per segment of a
    rebuild; a 0.1 m move keeps refitting."""
    from wgpu_il.passes.blocked import trace_segments
    from wgpu_il.passes.structures.bvh import REFIT_MAX_GROWTH

    rng = np.random.default_rng(3)
    tris = random_scene(rng, 2000)
    half = rng.permutation(len(tris))[:len(tris) // 2]
    for shift, rebuilds in ((0.1, False), (3.0, True)):
        bvh, pos = build(gpu, tris, refit=True)
        built = bvh.last_state["tree_area"]
        want = ref.tree_area(bvh.read_build()["bounds"], len(tris))
        assert built == pytest.approx(want, rel=0.01)
        moved = tris.copy()
        moved[half] += np.float32([shift, 0.0, 0.0])
        gpu.device.queue.write_buffer(pos, 0, moved.reshape(-1))
        record(gpu, bvh)  # a refit; its check sees the loose tree
        refit = bvh.last_state["tree_area"]
        assert bvh.last_record == "refit"
        assert refit == pytest.approx(ref.tree_area(bvh.read_build()["bounds"], len(tris)), rel=0.01)
        lo, hi = moved.reshape(-1, 3).min(0), moved.reshape(-1, 3).max(0)
        p0, p1, _ = grazing_segments(rng, moved, 2000, lo, hi)
        loose = trace_segments(bvh, p0, p1)["steps"].mean()
        record(gpu, bvh)
        tight = trace_segments(bvh, p0, p1)["steps"].mean()
        print(f"shift {shift}: tree area {built:.1f} built, {refit:.1f} refit "
              f"({refit / built:.2f}×); nodes per segment {loose:.1f} → {tight:.1f}, "
              f"{bvh.last_record}")
        assert (refit > REFIT_MAX_GROWTH * built) == rebuilds
        assert bvh.last_record == ("build" if rebuilds else "refit")
        if rebuilds:
            assert tight < 0.6 * loose


def test_frames_in_flight_report_their_own_bvh_update():
    """With 3 frames in flight and bvh_refit, each frame's bvh_update / bvh_builds / bvh_refits
    are its own (read from its own copy of the state block), as render() gives them one frame
    at a time (before: every frame reported the latest recorded: frame 0, the build, said
    'refit' with bvh_refits 2)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    settings = dict(rsm_size=16, kernel=3, vpl_level=0, shadows="bvh", bvh_refit=True,
                    shadow_scale=0.5, structure_builds="every-frame")  # a static scene: refits
    scene = make_cornell()
    one = Renderer(16, 16, **settings)
    want = [one.render(scene, buffers=()).stats for _ in range(4)]
    got = [f.stats for f in Renderer(16, 16, **settings).frames(scene, [None] * 4, depth=3,
                                                                 buffers=())]
    keys = ("bvh_update", "bvh_builds", "bvh_refits", "bvh_leaves", "bvh_tree_area")
    assert [want[i]["bvh_update"] for i in range(4)] == ["build", "refit", "refit", "refit"]
    assert [[s[k] for k in keys] for s in got] == [[s[k] for k in keys] for s in want]


def test_scene_beyond_the_binding_limit_names_how_many_triangles_fit(monkeypatch):
    """The scene's own buffers past the storage-binding limit: one DeviceLimitError line saying
    how far to decimate (the triangles that would fit), before anything is uploaded."""
    from wgpu_il import Renderer
    from wgpu_il.errors import DeviceLimitError
    from wgpu_il.scenes.builtins import make_cornell

    r = Renderer(16, 16, shadows="off")
    limits = dict(r.gpu.limits, **{"max-storage-buffer-binding-size": 256})
    monkeypatch.setattr(r.gpu, "limits", limits)
    with pytest.raises(DeviceLimitError, match=r"^scene 'cornell': 34 triangles need 0.0 MiB "
                       r"buffers, beyond this GPU's 0.0 MiB storage binding limit: decimate it "
                       r"to under \d+ triangles") as e:
        r.render(make_cornell())
    fits = int(str(e.value).split("under ")[1].split()[0])
    assert 0 < fits < 34 and "\n" not in str(e.value)
