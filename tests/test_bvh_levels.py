"""The BVH's level box pass (bvh_build.wgsl heights_up … refit_level): the internal nodes listed
by height exactly once each, boxes computed one height per dispatch equal to the numpy
reference and to the atomic pass's (WGPU_IL_ATOMIC_REFIT=1) bit for bit, packed trace nodes
included, on random and degenerate trees; a refit of unchanged geometry equals the build."""

import numpy as np
import pytest
import wgpu
from test_bvh import assert_matches_reference, random_scene, record

from wgpu_il.reference import bvh as ref
from wgpu_il.reference import bvh_levels


def build(gpu, tris, atomic, lo=None, hi=None, refit=False, max_groups=None):
    from wgpu_il.passes.structures.bvh import BvhSetup, BvhStructure

    points = tris.reshape(-1, 3).astype(np.float32)
    usage = wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_DST
    d = gpu.device
    pos = d.create_buffer_with_data(data=points.ravel(), usage=usage)
    idx = d.create_buffer_with_data(data=np.arange(points.shape[0], dtype=np.uint32), usage=usage)
    bvh = BvhStructure(gpu, refit=refit, atomic_refit=atomic)
    if max_groups:
        bvh.max_groups = max_groups
    lo = points.min(0).astype(np.float64) if lo is None else np.asarray(lo, np.float64)
    hi = points.max(0).astype(np.float64) if hi is None else np.asarray(hi, np.float64)
    bvh.configure(pos, idx, BvhSetup(lo, hi, np.array([[0, len(tris)]], np.uint32), 0.0, len(tris)))
    record(gpu, bvh)
    return bvh, pos


def packed_words(gpu, bvh):
    from wgpu_il.gpu import resources as g

    return g.read_buffer(gpu.device, bvh.packed)


def tiny_triangles(centres, size=0.1):
    c = np.asarray(centres, np.float32)[:, None, :]
    return (c + np.float32([[-size, -size, 0.0], [size, 0.0, size], [0.0, size, -size]])).astype(np.float32)


def skewed_scene():
    """Codes 0 and 2^m, m = 0 … 29, each three times, over a 1024-unit box: a chain of single-bit
    splits (height 30) with index tie-break subtrees at its leaves."""
    q = np.zeros((31, 3))
    for m in range(30):
        q[m + 1, 2 - m % 3] = 2 ** (m // 3)
    return tiny_triangles(np.repeat(q, 3, axis=0) + 0.5), (0.0, 0.0, 0.0), (1024.0, 1024.0, 1024.0)


def scenes():
    rng = np.random.default_rng(5)
    one = tiny_triangles([[0.5, 0.5, 0.5]])
    return {
        "random-2500": (random_scene(rng, 2500), None, None),
        "one": (one, None, None),
        "two": (tiny_triangles([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5]]), None, None),
        "duplicates-500": (np.repeat(random_scene(rng, 1), 500, axis=0), None, None),
        "skewed-93": skewed_scene(),
    }


def assert_levels_cover_the_tree(bvh, want):
    """Every internal node listed once, at its own height; nothing past the root's height."""
    n = bvh.leaves
    got = bvh.read_levels()
    wanted = bvh_levels.level_lists(want["children"], n)
    height = len(wanted)
    assert got["height"] == height and got["overflow"] & 0xFF == 0
    counts = [len(x) for x in wanted] + [0]
    tail = min(t for t in range(height + 1) if max(counts[t:]) <= 256)
    assert got["overflow"] >> 8 == tail  # refit_tail's first level
    assert bvh.last_state["max_walk"] == height
    for level, nodes in enumerate(wanted):
        np.testing.assert_array_equal(np.sort(got["levels"][level]), nodes, err_msg=f"height {level + 1}")
    assert all(len(x) == 0 for x in got["levels"][height:])
    listed = np.concatenate(got["levels"]) if n > 1 else np.zeros(0, np.uint32)
    np.testing.assert_array_equal(np.sort(listed), np.arange(n - 1))
    for nodes, (x, y, z) in zip(got["levels"], got["args"]):  # each dispatch covers its level
        assert x * y * 64 >= len(nodes) and x <= bvh.max_groups and (x == 0 or z == 1)
    return got


@pytest.mark.parametrize("name", list(scenes()))
def test_level_pass_equals_reference_and_atomic_pass(gpu, name):
    """The level pass's boxes equal reference.node_bounds (and bvh_levels.level_bounds) and the
    atomic pass's, and the packed trace nodes are the same words: min and max are exact."""
    tris, lo, hi = scenes()[name]
    level, _ = build(gpu, tris, atomic=False, lo=lo, hi=hi)
    atomic, _ = build(gpu, tris, atomic=True, lo=lo, hi=hi)
    want, shape = assert_matches_reference(level, tris)
    assert_matches_reference(atomic, tris)
    np.testing.assert_array_equal(
        bvh_levels.level_bounds(tris[want["order"]], want["children"]), want["bounds"])
    got = assert_levels_cover_the_tree(level, want)
    assert got["height"] == shape["depth"]  # the root's height: the deepest leaf's ancestors
    words = packed_words(gpu, atomic)
    np.testing.assert_array_equal(packed_words(gpu, level), words)
    # built again, the boxes zeroed first: the top levels from the last build's tail on in one
    # workgroup (refit_tail), then all of them there (levels wider than its 256 invocations)
    for tail in (None, 0):
        if tail is not None:
            level._height = (*level._height[:2], tail, level._height[3])
        bounds = level.buffers["bounds"]  # (the same tree: stale boxes would pass for new)
        gpu.device.queue.write_buffer(bounds, 0, np.zeros(bounds.size // 4, np.uint32))
        record(gpu, level)
        assert level.last_record == "build"
        assert_matches_reference(level, tris)
        np.testing.assert_array_equal(packed_words(gpu, level), words)
    print(f"{name}: {len(tris)} triangles, height {got['height']}, widest level "
          f"{max((len(x) for x in got['levels']), default=0)}")
    if name == "skewed-93":
        assert got["height"] >= 30


def test_level_dispatch_spreads_over_y(gpu):
    """A level wider than the per-dimension limit (here 9 workgroups of 64) dispatches over y."""
    tris = random_scene(np.random.default_rng(11), 2500)
    bvh, _ = build(gpu, tris, atomic=False, max_groups=9)
    want, _ = assert_matches_reference(bvh, tris)
    got = assert_levels_cover_the_tree(bvh, want)
    assert got["args"][0, 0] == 9 and got["args"][0, 1] > 1


def test_refit_of_the_same_geometry_equals_the_build(gpu):
    """Refit after moving part of the soup: the reference's boxes of the kept hierarchy, from
    the tree's height in level dispatches (read back by the build's check); moved back, the
    refit's boxes and packed nodes are the build's, word for word (a stale box of the moved
    geometry, or a level left out, would differ)."""
    rng = np.random.default_rng(31)
    tris = random_scene(rng, 1500)
    bvh, pos = build(gpu, tris, atomic=False, refit=True)
    built, words = bvh.read_build(), packed_words(gpu, bvh)
    height = bvh.read_levels()["height"]
    apart, levels = bvh._levels_to_record(full=False)
    assert levels == height and 0 < apart < height  # the narrow top in refit_tail
    moved = tris.copy()
    moved[:500] += np.float32([0.5, 0.2, -0.3])
    gpu.device.queue.write_buffer(pos, 0, moved.reshape(-1))
    record(gpu, bvh)
    assert bvh.last_record == "refit" and bvh.last_state["max_walk"] == height
    np.testing.assert_array_equal(bvh.read_build()["bounds"],
                                  ref.node_bounds(moved[built["order"]], built["children"]))
    gpu.device.queue.write_buffer(pos, 0, tris.reshape(-1))
    record(gpu, bvh)
    assert bvh.last_record == "refit" and bvh.refits == 2
    np.testing.assert_array_equal(bvh.read_build()["bounds"], built["bounds"])
    np.testing.assert_array_equal(packed_words(gpu, bvh), words)


def test_a_tree_higher_than_the_levels_is_reported(gpu):
    """A node left half done (what heights_up leaves above a height past MAX_DEPTH, which a
    Karras tree of 30-bit codes cannot reach) leaves the root without a height: level_scan sets
    the depth bit, the leaf pass copies it into the state block and check() raises."""
    from wgpu_il.errors import PoolOverflowError
    from wgpu_il.passes.structures.base import WORKGROUP, dispatch_2d

    bvh, _ = build(gpu, random_scene(np.random.default_rng(12), 300), atomic=False)
    assert bvh.read_levels()["overflow"] & 1 == 0
    heights = bvh.buffers["heights"]
    gpu.device.queue.write_buffer(heights, 0, np.zeros(1, np.uint32))  # the root: no height
    encoder = gpu.device.create_command_encoder()
    cp = encoder.begin_compute_pass()
    cp.set_bind_group(0, bvh._bind_group)
    for entry, size in (("level_scan", (1, 1)), ("refit", dispatch_2d(gpu, bvh.leaves, WORKGROUP))):
        cp.set_pipeline(bvh.pipelines[entry])
        cp.dispatch_workgroups(*size, 1)
    cp.end()
    gpu.device.queue.submit([encoder.finish()])
    assert bvh.read_levels()["overflow"] & 1
    with pytest.raises(PoolOverflowError, match="more than 64 ancestors"):
        bvh.check()
