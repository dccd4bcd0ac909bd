"""Indirect shadows, the data structure (issue 5): the GPU grid of triangle lists against a CPU
voxelisation, and the grid traversal against brute force, on random triangle soups."""

import numpy as np
import pytest
import wgpu

from conftest import build_once, triangle_soup

#: every test here runs shaders (lavapipe in CI): `pytest -m "not gpu"` skips them
pytestmark = pytest.mark.gpu


def soup(rng, n_small=120, n_big=8, n_face=24, size=8):
    """Triangles inside [0, size]³: small ones, big ones spanning many cells, and axis-aligned
    ones with integer coordinates lying on cell faces (and edges) of a unit-cell grid."""
    tris = []
    for _ in range(n_small):
        c = rng.uniform(0, size, 3)
        tris.append(np.clip(c + rng.uniform(-1.5, 1.5, (3, 3)), 0, size))
    for _ in range(n_big):
        tris.append(rng.uniform(0, size, (3, 3)))
    for _ in range(n_face):
        t = rng.integers(0, size + 1, (3, 3)).astype(float)
        t[:, rng.integers(0, 3)] = rng.integers(0, size + 1)  # on a cell face plane
        tris.append(t)
    return np.array(tris)


def upload(gpu, tris):
    points = tris.reshape(-1, 3).astype(np.float32)
    triangles = np.arange(len(points), dtype=np.uint32).reshape(-1, 3)
    d = gpu.device
    pos = d.create_buffer_with_data(data=points.ravel(), usage=wgpu.BufferUsage.STORAGE)
    idx = d.create_buffer_with_data(data=triangles.ravel(), usage=wgpu.BufferUsage.STORAGE)
    return points, triangles, pos, idx


def build(gpu, tris, n, origin, cell, capacity=None, **grid_kw):
    from wgpu_il.passes.structures.grid import GridPass, GridSetup, estimate_nodes

    points, triangles, pos, idx = upload(gpu, tris)
    max_groups = grid_kw.pop("max_groups", None)
    grid = GridPass(gpu, **grid_kw)
    if max_groups:
        grid.max_groups = max_groups
    est = estimate_nodes(points, triangles, origin, cell, n)
    grid.configure(pos, idx, GridSetup(n, np.asarray(origin, float), np.asarray(cell, float),
                                       np.array([[0, len(triangles)]], np.uint32), 0.0,
                                       len(triangles), est))
    grid.reserve(capacity)
    build_once(gpu, grid)
    return grid, points, triangles


def compare_with_voxelisation(grid, points, triangles, n, origin, cell):
    from wgpu_il.reference.visibility import voxelize

    cells, tris = grid.read_lists()
    assert len(cells) == grid.read_state()["nodes"], "nodes lost or listed twice"
    got = set(zip(cells.tolist(), tris.tolist()))
    assert len(got) == len(cells), "a (cell, triangle) pair was inserted twice"
    c, t, margin = voxelize(points, triangles, origin, cell, n)
    want = set(zip(c[margin <= 0].tolist(), t[margin <= 0].tolist()))
    margins = dict(zip(zip(c.tolist(), t.tolist()), margin.tolist()))
    # A pair may only differ where the float64 separation is within f32 rounding of touching.
    differ = got ^ want
    unexplained = [p for p in differ if abs(margins.get(p, np.inf)) > 1e-5]
    assert not unexplained, f"{len(unexplained)} pairs differ: {sorted(unexplained)[:5]}"
    return len(want), len(differ)


@pytest.mark.parametrize("seed,n,big_cells", [(0, 8, 4096), (1, 8, 27), (2, 16, 64)])
def test_grid_matches_cpu_voxelisation(gpu, seed, n, big_cells):
    """Same set of (cell, triangle) pairs as the CPU's exact SAT voxelisation, through the
    per-triangle path and (big_cells small) the one-row-per-invocation path for big triangles."""
    rng = np.random.default_rng(seed)
    tris = soup(rng)
    origin, cell = np.zeros(3), np.full(3, 8.0 / n)  # binary fractions: faces exactly representable
    grid, points, triangles = build(gpu, tris, n, origin, cell, big_cells=big_cells)
    state = grid.read_state()
    assert state["overflow"] == 0
    if big_cells < 100:
        assert state["big"] > 0, "row path not exercised"
    pairs, differ = compare_with_voxelisation(grid, points, triangles, n, origin, cell)
    print(f"seed {seed}: {pairs} pairs, {differ} within rounding of touching, {state['big']} big")
    assert differ == 0  # integer/binary data: the exact float32 test agrees with float64


def test_faces_on_cell_boundaries_go_to_both_cells(gpu):
    """An axis-aligned triangle lying on the plane x = 3 of a unit grid touches the cells on both
    sides (insertion is conservative: touching counts as overlap)."""
    tri = np.array([[[3.0, 1.0, 1.0], [3.0, 2.0, 1.0], [3.0, 1.0, 2.0]]])
    grid, *_ = build(gpu, tri, 8, np.zeros(3), np.ones(3))
    cells, _ = grid.read_lists()
    xyz = {(c % 8, c // 8 % 8, c // 64) for c in cells.tolist()}
    assert {(2, 1, 1), (3, 1, 1)} <= xyz
    assert all(x in (2, 3) for x, _, _ in xyz)


def test_two_dimensional_dispatch(gpu):
    """Beyond the per-dimension workgroup limit the build spreads over y: same grid."""
    rng = np.random.default_rng(3)
    tris = soup(rng, n_small=300)
    origin, cell = np.zeros(3), np.ones(3)
    grid, points, triangles = build(gpu, tris, 8, origin, cell, max_groups=3)
    assert -(-len(tris) // 64) > 3
    compare_with_voxelisation(grid, points, triangles, 8, origin, cell)


def test_triangle_spanning_the_whole_64_grid(gpu):
    """A triangle across the whole 64³ grid (262,144 cells in its box) and one filling a face:
    every overlapped cell is listed, although lavapipe stops an invocation's loops after
    65,535 iterations in total (big triangles go one cell row per invocation)."""
    n = 64
    tris = np.array([[[0.0, 0.0, 0.0], [64.0, 64.0, 0.0], [0.0, 64.0, 64.0]],
                     [[0.0, 0.0, 32.0], [64.0, 0.0, 32.0], [64.0, 64.0, 32.0]]])
    origin, cell = np.zeros(3), np.ones(3)
    grid, points, triangles = build(gpu, tris, n, origin, cell)
    assert grid.read_state()["big"] == 2
    pairs, differ = compare_with_voxelisation(grid, points, triangles, n, origin, cell)
    assert pairs > 2 * 64 * 64 and differ == 0


def test_node_pool_overflow_is_reported(gpu):
    """A pool smaller than the lists: the counter still counts every node needed, the overflow
    bit is set, check() grows the pool to ≥ 1.25× and the rebuilt grid is complete."""
    rng = np.random.default_rng(4)
    tris = soup(rng)
    origin, cell = np.zeros(3), np.ones(3)
    grid, points, triangles = build(gpu, tris, 8, origin, cell, capacity=10)
    state = grid.read_state()
    assert state["overflow"] & 1 and state["nodes"] > 10
    assert grid.check() is False and grid.capacity >= 1.25 * state["nodes"]
    build_once(gpu, grid)
    assert grid.check() is True
    compare_with_voxelisation(grid, points, triangles, 8, origin, cell)


def test_node_pool_beyond_the_binding_limit_raises(gpu):
    from wgpu_il.errors import PoolOverflowError

    rng = np.random.default_rng(5)
    # 8 KiB: the head (2 KiB) and packed vertices (152 × 48 B) fit, ~1,900 nodes (15 KiB) do not
    grid, *_ = build(gpu, soup(rng), 8, np.zeros(3), np.ones(3), capacity=10, storage_limit=8192)
    with pytest.raises(PoolOverflowError, match=r"(?s)need \d+ list nodes.*8192 bytes.*lower `grid`"):
        grid.check()


@pytest.mark.parametrize("seed,count,n", [(10, 60, 8), (11, 150, 13), (12, 300, 16)])
def test_traversal_matches_brute_force(gpu, seed, count, n):
    """≥ 10,000 random segments over three scenes: the grid walk finds a hit exactly when the
    brute-force loop over every triangle does (same Möller–Trumbore), and both agree with a
    float64 numpy reference except for segments grazing a decision boundary (segment_hits:
    within 2e-5 m of an edge or 2e-5 of the t cut-offs)."""
    from wgpu_il.passes.blocked import trace_segments
    from wgpu_il.passes.structures.grid import grid_box
    from wgpu_il.reference.visibility import segment_hits

    rng = np.random.default_rng(seed)
    tris = triangle_soup(rng, count).astype(np.float32)
    origin, cell = grid_box(tris.reshape(-1, 3), n)
    grid, points, triangles = build(gpu, tris, n, origin, cell)
    segs = 3500
    lo, hi = origin - 0.5, origin + cell * n + 0.5  # segments start and end outside the box too
    p0 = rng.uniform(lo, hi, (segs, 3)).astype(np.float32)
    p1 = rng.uniform(lo, hi, (segs, 3)).astype(np.float32)
    # and some short ones, and some touching triangle vertices and edges
    p1[:500] = p0[:500] + rng.normal(0, 0.1, (500, 3)).astype(np.float32)
    pick = tris[rng.integers(0, len(tris), 300)]
    p1[500:800] = pick[:, 0] + 0.5 * (pick[:, 1] - pick[:, 0])  # ends on an edge
    # grazing on purpose: through an edge midpoint or a vertex at mid-span
    pick = tris[rng.integers(0, len(tris), 600)]
    through = np.concatenate([pick[:300, 1] + 0.5 * (pick[:300, 2] - pick[:300, 1]), pick[300:, 2]])
    p1[800:1400] = 2 * through - p0[800:1400]
    r = trace_segments(grid, p0, p1)
    assert r["structure_complete"].all() and r["brute_complete"].all()
    assert r["steps"].max() <= 3 * n - 2, "DDA took more steps than a segment can cross cells"
    grid_vs_brute = int((r["structure"] != r["brute"]).sum())
    hit, graze = segment_hits(p0, p1, tris)
    disagree = r["structure"] != hit
    on_purpose = np.zeros(segs, bool)
    on_purpose[800:1400] = True
    print(f"seed {seed}: {segs} segments, {int(hit.sum())} blocked; grid≠GPU brute: "
          f"{grid_vs_brute}; GPU≠float64: {int((disagree & ~on_purpose).sum())} of "
          f"{int((~on_purpose).sum())} random segments, {int((disagree & on_purpose).sum())} of "
          f"{int(on_purpose.sum())} through edges/vertices; all of them grazing: "
          f"{bool(np.all(graze[disagree] < 1))}; grazing segments in all: {int((graze < 1).sum())}")
    assert int((disagree & (graze >= 1)).sum()) == 0, \
        f"non-grazing disagreements: graze {graze[disagree & (graze >= 1)][:5]}"
    assert grid_vs_brute <= 2
    assert (disagree & ~on_purpose).sum() <= 0.001 * segs


def test_driver_loop_limit_is_detected(gpu):
    """A segment tested against 70,000 triangles: on lavapipe the loops are cut short after
    65,535 iterations; the trace must then say it is incomplete instead of answering 'clear'."""
    from wgpu_il.passes.blocked import trace_segments
    from wgpu_il.passes.structures.grid import grid_box

    count = 70_000
    base = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]])
    tris = (base[None] + np.c_[np.arange(count) % 100, np.arange(count) // 100 % 100,
                               np.zeros(count)][:, None, :] * 0.02).astype(np.float32)
    origin, cell = grid_box(tris.reshape(-1, 3), 4)
    grid, *_ = build(gpu, tris, 4, origin, cell)
    p0 = np.array([[5.0, 5.0, 1.0]], np.float32)  # far from every triangle
    r = trace_segments(grid, p0, p0 + np.float32(0.1))
    assert not r["brute"][0] and not r["structure"][0]
    if gpu.info.get("adapter_type") == "CPU":
        assert not r["brute_complete"][0], "lavapipe's loop limit went unnoticed"
    else:
        assert r["brute_complete"][0]
