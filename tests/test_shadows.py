"""Indirect shadows in the frame (issue 5): the blocked IL against a numpy Σ with brute-force
visibility, the occluder scene's shadow, dynamic blockers, pool growth, blockers, stats."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wgpu_il
from wgpu_il.errors import SceneError
from wgpu_il.passes.structures import STRUCTURES, structure_names
from wgpu_il.scenes.builtins import OCCLUDER_CLEAR_REGION, OCCLUDER_SHADOW_REGION, make_cornell, make_occluder

from conftest import move_blocker

#: every test here runs shaders (lavapipe in CI): `pytest -m "not gpu"` skips them
pytestmark = pytest.mark.gpu


def receivers(frame, settings):
    """G-buffer position/normal at the full-res pixel each blocked-IL pixel samples
    (receiver_pixel in rsm_kernel.wgsl), flattened, with the foreground mask."""
    low, full = settings.shadow_size, (settings.width, settings.height)
    step = round(1 / settings.shadow_scale)
    qy, qx = np.mgrid[0:low[1], 0:low[0]]
    px = np.minimum(np.floor((qx + 0.5) * step).astype(int), full[0] - 1)
    py = np.minimum(np.floor((qy + 0.5) * step).astype(int), full[1] - 1)
    pos = frame.buffers["gbuffer.position"][py, px]
    nor = frame.buffers["gbuffer.normal"][py, px]
    fg = pos[..., 3] > 0
    return pos[fg][:, :3], nor[fg][:, :3], fg


#: the registered structures whose answer is exact (all but approximate ones such as occupancy)
EXACT = [m for m in structure_names() if STRUCTURES[m].exact]


@pytest.mark.parametrize("il,rsm,shadows", [("kernel", 32, m) for m in EXACT]
                         + [("full", 16, "grid")])
def test_unblurred_blocked_il_matches_numpy(il, rsm, shadows):
    """shadow.blocked_lowres = Σ_j w_j·E_j·[segment j blocked], with the IL pass's kernel weights
    and numpy brute-force visibility: exact up to float32, except segments that graze an edge
    (either answer is right: bounded by their contribution)."""
    from wgpu_il import Renderer
    from wgpu_il.lights.kinds import light_projection
    from wgpu_il.passes.blocked import EPS_T
    from wgpu_il.reference.visibility import blocked_il

    scene = make_cornell()
    r = Renderer(48, 40, il=il, rsm_size=rsm, kernel=7, vpl_level=0, shadows=shadows, grid=8,
                 shadow_scale=0.5, d_min=0.01)
    f = r.render(scene)
    s = r.settings
    x, n, fg = receivers(f, s)
    gpu_scene = r.upload(scene)
    clip = light_projection(scene.light, gpu_scene.bounds, s.rsm_size).clip_from_world
    prefix, _ = r.vpl_source()
    ref = blocked_il(x, n, f.buffers[f"{prefix}.position"], f.buffers[f"{prefix}.normal"],
                     f.buffers[f"{prefix}.flux"], gpu_scene.world_positions,
                     gpu_scene.world_triangles, mode=il, light_clip=clip, kernel=s.kernel,
                     d_min=s.d_min, offset=f.stats["shadow_offset"], eps_t=EPS_T)
    gpu = f.buffers["shadow.blocked_lowres"][fg]
    ok = ~ref["near_texel_edge"]  # anchors within 1e-3 texels of an edge may round differently
    assert ok.mean() > 0.95
    np.testing.assert_array_equal(gpu[ok, 3], ref["segments"][ok])  # segments traced per pixel
    assert f.stats["segments_traced"] == gpu[:, 3].sum()
    err = np.abs(gpu[ok, :3] - ref["blocked"][ok])
    allowed = ref["ambiguous"][ok] + 1e-4 * (ref["blocked"][ok] + ref["ambiguous"][ok]) + 1e-7
    assert np.all(err <= allowed), f"max excess {np.max(err - allowed):.3g}"
    blocked_px = (ref["blocked"][ok] > 0).any(-1).sum()
    print(f"{il}/{shadows}: {ref['segment_count']} segments, {ref['grazing_segments']} grazing, "
          f"{blocked_px} pixels with blocked VPLs, Σ blocked GPU {gpu[:, :3].sum():.5f} / "
          f"numpy {ref['blocked'].sum():.5f} (+{ref['ambiguous'].sum():.5f} grazing)")
    assert blocked_px > 20  # the test sees real shadows
    exact = ~(ref["ambiguous"][ok] > 0).any(-1)
    assert exact.mean() > 0.9, "too few pixels free of grazing segments for a meaningful test"
    assert ref["grazing_segments"] <= 0.05 * ref["segment_count"]


def region_mask(frame, region):
    x = frame.buffers["gbuffer.position"]
    x0, x1, z0, z1 = region
    return ((x[..., 3] > 0) & (np.abs(x[..., 1]) < 1e-3) & (x[..., 0] > x0) & (x[..., 0] < x1)
            & (x[..., 2] > z0) & (x[..., 2] < z1))


OCCLUDER = dict(il="full", rsm_size=32, grid=16)  # full: the floor is behind the spot's RSM
SIZE = (128, 104)


def region_radiance(frame, region):
    m = region_mask(frame, region)
    assert m.sum() > 30, f"region {region} covers only {m.sum()} pixels"
    return frame.color[m].mean(axis=0)


@pytest.fixture(scope="module")
def occluder_off():
    from wgpu_il import Renderer

    return Renderer(*SIZE, shadows="off", **OCCLUDER).render(make_occluder())


def test_occluder_shows_the_indirect_shadow(occluder_off):
    from wgpu_il import Renderer

    on = Renderer(*SIZE, shadows="grid", **OCCLUDER).render(make_occluder())
    shadow = region_radiance(on, OCCLUDER_SHADOW_REGION) / region_radiance(occluder_off, OCCLUDER_SHADOW_REGION)
    clear = region_radiance(on, OCCLUDER_CLEAR_REGION) / region_radiance(occluder_off, OCCLUDER_CLEAR_REGION)
    print(f"occluder: shadow region keeps {shadow[0]:.4f} of its radiance, clear region {clear[0]:.6f}")
    assert np.all(shadow < 0.5), "no clear indirect shadow behind the blocker"
    assert np.all(np.abs(clear - 1) < 0.01), "the clear region changed"
    assert on.stats["grid_nodes"] > 0 and on.stats["segments_traced"] > 0


def test_moving_the_blocker_moves_the_shadow(occluder_off):
    """The grid is rebuilt every frame: move the blocker 0.8 m along +x between two renders."""
    from wgpu_il import Renderer

    scene = make_occluder()
    r = Renderer(*SIZE, shadows="grid", **OCCLUDER)
    before = r.render(scene)
    move_blocker(scene)
    after = r.render(scene)
    behind_new = (0.6, 1.0, -0.1, 0.2)  # behind the blocker's new place, seen from the wall
    old = [region_radiance(f, OCCLUDER_SHADOW_REGION)[0] / region_radiance(occluder_off, OCCLUDER_SHADOW_REGION)[0]
           for f in (before, after)]
    new = [region_radiance(f, behind_new)[0] / region_radiance(occluder_off, behind_new)[0]
           for f in (before, after)]
    print(f"old shadow region: {old[0]:.3f} → {old[1]:.3f}; new: {new[0]:.3f} → {new[1]:.3f}")
    assert old[0] < 0.5 and old[1] > 0.95
    assert new[0] > 0.95 and new[1] < 0.5


def test_tiny_node_pool_grows_to_the_same_result():
    """A 16-node pool overflows; the pool grows (×1.25 of the count) and the frame is rebuilt:
    bit-identical to the frame with an estimated pool."""
    from wgpu_il import Renderer

    scene = make_occluder()
    normal = Renderer(48, 40, shadows="grid", **OCCLUDER).render(scene)
    tiny = Renderer(48, 40, shadows="grid", node_capacity=16, **OCCLUDER).render(scene)
    assert tiny.stats["grid_rebuilds"] >= 1 and normal.stats["grid_rebuilds"] == 0
    assert tiny.stats["grid_capacity"] >= 1.25 * tiny.stats["grid_nodes"] > 16
    assert tiny.stats["grid_nodes"] == normal.stats["grid_nodes"]
    for name in ("shadow.blocked_lowres", "shadow.blocked", "hdr"):
        np.testing.assert_array_equal(tiny.buffers[name], normal.buffers[name], err_msg=name)


def test_pool_beyond_the_device_limit_raises():
    from wgpu_il import Renderer
    from wgpu_il.errors import PoolOverflowError

    r = Renderer(48, 40, shadows="grid", node_capacity=16, **OCCLUDER)
    from wgpu_il.errors import DeviceLimitError

    r.grid_pass.storage_limit = 64 * 1024
    r.configure(grid=64)  # 64³ × 4 = 1 MiB head buffer: beyond the limit
    with pytest.raises(DeviceLimitError, match="lower `grid`"):
        r.render(make_occluder(), buffers=())
    r.configure(grid=8)
    r.grid_pass.storage_limit = 4 * 8 ** 3  # the 8³ head buffer fits exactly, 256 nodes do not
    with pytest.raises(PoolOverflowError, match=r"(?s)26 blocker triangles in a 8³ grid need \d+ "
                                                r"list nodes.*2048 bytes.*lower `grid`"):
        r.render(make_occluder(), buffers=())


def test_shadow_blockers_restrict_the_grid(occluder_off):
    from wgpu_il import Renderer
    from wgpu_il.errors import SceneError

    scene = make_occluder()
    only = Renderer(*SIZE, shadows="grid", shadow_blockers=["blocker"], **OCCLUDER)
    f = only.render(scene, buffers=["gbuffer.position", "shadow.blocked_lowres"])
    box_lo = only.grid_pass.setup.origin
    box_hi = box_lo + only.grid_pass.setup.cell * only.grid_pass.setup.n
    np.testing.assert_allclose(box_lo, [-0.3, 0.0, -0.225], atol=2e-3)  # the blocker's box
    np.testing.assert_allclose(box_hi, [0.3, 0.8, -0.175], atol=2e-3)
    assert f.stats["grid_nodes"] > 0
    keep = region_radiance(f, OCCLUDER_SHADOW_REGION) / region_radiance(occluder_off, OCCLUDER_SHADOW_REGION)
    assert np.all(keep < 0.5)
    wall = Renderer(*SIZE, shadows="grid", shadow_blockers=["wall", "floor"], **OCCLUDER)
    f = wall.render(scene, buffers=["gbuffer.position"])
    keep = region_radiance(f, OCCLUDER_SHADOW_REGION) / region_radiance(occluder_off, OCCLUDER_SHADOW_REGION)
    assert np.all(keep > 0.99), "only the blocker shadows that region"
    with pytest.raises(SceneError, match="not meshes"):
        Renderer(48, 40, shadows="grid", shadow_blockers=["nope"], **OCCLUDER).render(scene)


def test_frame_buffers_timings_and_stats():
    from wgpu_il import Renderer

    r = Renderer(48, 40, shadows="grid", poison=True, **OCCLUDER)
    f = r.render(make_occluder())
    for name in ("shadow.blocked_lowres", "shadow.blocked"):
        assert not np.isnan(f.buffers[name]).any(), f"{name} has unwritten texels"
    assert f.buffers["shadow.blocked_lowres"].shape == (10, 12, 4)  # ¼ of 48×40
    occupancy = f.buffers["grid.occupancy"]
    assert occupancy.shape == (16, 16, 16) and occupancy.dtype == np.uint32
    assert occupancy.sum() == f.stats["grid_nodes"]
    assert f.stats["segments_traced"] == f.buffers["shadow.blocked_lowres"][..., 3].sum() > 0
    assert f.stats["max_dda_steps"] <= 3 * 16 - 2
    if r.gpu.has_timestamps:
        assert {"grid_build", "blocked", "blocked_blur"} <= set(f.timings)
    g = r.render(make_occluder(), buffers=["grid.occupancy"])
    assert set(g.buffers) == {"grid.occupancy"}
    np.testing.assert_array_equal(g.buffers["grid.occupancy"], occupancy)
    off = Renderer(48, 40, shadows="off", **OCCLUDER).render(make_occluder())
    assert not any(k.startswith(("shadow.", "grid.")) for k in off.buffers)


def test_brute_mode_splits_vpls_when_the_driver_cuts_loops():
    """brute force with 2,034 triangles: 64 segments × 2,034 tests exceed lavapipe's 65,535 loop
    iterations per invocation; the pass notices, gives each invocation fewer VPLs and retraces.
    The result equals the grid's."""
    from wgpu_il import Mesh, Renderer

    scene = make_cornell()
    k = np.arange(2000)
    corner = np.c_[(k % 50) * 0.01 - 0.25, np.full(2000, -0.05), (k // 50) * 0.01 - 0.2]
    tris = corner[:, None, :] + np.array([[0, 0, 0], [0.004, 0, 0], [0, 0, 0.004]])[None]
    scene.meshes.append(Mesh("under_floor", tris.reshape(-1, 3), np.arange(6000).reshape(-1, 3)))
    settings = dict(il="kernel", rsm_size=32, kernel=7, vpl_level=0, grid=8, shadow_scale=0.5)
    brute = Renderer(48, 40, shadows="brute", **settings).render(scene)
    grid = Renderer(48, 40, shadows="grid", **settings).render(scene)
    np.testing.assert_array_equal(brute.buffers["shadow.blocked_lowres"],
                                  grid.buffers["shadow.blocked_lowres"])
    print(f"brute: VPLs per invocation {brute.stats['vpl_chunk']} after "
          f"{brute.stats['blocked_retraces']} retraces")
    if Renderer(8, 8).gpu.info.get("adapter_type") == "CPU":
        assert brute.stats["blocked_retraces"] >= 1 and brute.stats["vpl_chunk"] < 64


def test_cli_shadow_options(tmp_path):
    from wgpu_il.cli import main

    out = tmp_path / "occ.png"
    assert main(["render", "occluder", "--width", "32", "--height", "24", "--rsm-size", "16",
                 "--il", "full", "--shadows", "grid", "--grid", "8", "--shadow-scale", "0.5",
                 "-o", str(out)]) == 0
    assert out.stat().st_size > 0


#: renders FRAMES frames of the Cornell box with each shadow structure named after a warm-up and
#: prints the growth of the process's resident memory (VmRSS) over them, in bytes; the renderers
#: stay alive, so that memory they free cannot hide a later structure's leak
_RSS_CHILD = """
import gc, sys
from wgpu_il import Renderer
from wgpu_il.scenes.builtins import make_cornell

def rss():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmRSS:"))

frames, scene, renderers = int(sys.argv[1]), make_cornell(), []
for shadows in sys.argv[2:]:
    # "il-full": no shadows but the chunked full IL gather, which leaked the same way
    il = dict(il="full", il_scale=1.0) if shadows == "il-full" else dict(shadows=shadows)
    r = Renderer(32, 24, rsm_size=32, kernel=3, vpl_level=0, grid=8, **il)
    renderers.append(r)
    for _ in range(10):  # pipelines, pools and allocators settle
        r.render(scene, buffers=())
    gc.collect()
    before = rss()
    for _ in range(frames):
        r.render(scene, buffers=())
    gc.collect()
    print(shadows, rss() - before)
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="reads VmRSS from /proc")
def test_shadow_structures_do_not_leak_host_memory():
    """Repeated frames keep host memory flat. Lavapipe (Mesa 22.3) inlines uniform values into a
    fresh copy of a pipeline at every dispatch, never freeing the old one, when a loop exit or
    branch depends on uniforms alone and inlining them changes the shader enough (see the
    comments in structures/grid.wgsl, structures/occupancy.wgsl, lightmap_build.wgsl): that leaked
    ~370-450 KB per frame with each of these structures, ~30 MB over these frames. Measured in a
    fresh process: one that freed memory before (other tests) hides part of a leak in its heap."""
    frames = 80
    # two children at once, three structures each: most of a child's time is compiling its
    # structures' pipelines on one core (~41 s for all six in one child), and CI has two cores;
    # each child measures only its own VmRSS, so the other's memory cannot hide a leak
    children = [subprocess.Popen([sys.executable, "-c", _RSS_CHILD, str(frames), *structures],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 cwd=Path(__file__).resolve().parents[1])
                for structures in (("grid", "occupancy", "lightmap"), ("bvh", "proxies", "il-full"))]
    grown = {}
    for child in children:
        try:
            stdout, stderr = child.communicate(timeout=150)
        except subprocess.TimeoutExpired:
            for other in children:
                other.kill()
            raise
        assert child.returncode == 0, stderr[-3000:]
        grown.update((name, int(b)) for name, b in (line.split() for line in stdout.splitlines()))
    print({name: f"+{b >> 10} KiB" for name, b in grown.items()}, f"over {frames} frames")
    assert len(grown) == 6
    leaking = {name: f"{b / 2**20:.1f} MiB" for name, b in grown.items() if b >= 8 << 20}
    assert not leaking, f"host memory grew over {frames} frames: {leaking}"


def test_automatic_grid_size_follows_the_blocker_triangle_count():
    """N ≈ 1.5·∛T within 8…128 (8…32 on a CPU adapter); the renderer uses it when grid=None, the
    setting otherwise, and 64/32 for the occupancy grid (its accuracy, not its speed)."""
    from wgpu_il import Renderer
    from wgpu_il.passes.structures.base import auto_grid_size

    assert auto_grid_size(0) == auto_grid_size(34) == 8
    assert auto_grid_size(81_388) == 65 and auto_grid_size(1_025_260) == 128
    assert auto_grid_size(81_388, cpu=True) == 32
    sizes = [auto_grid_size(t) for t in (10, 1e3, 1e4, 1e5, 1e6, 1e7)]
    assert sizes == sorted(sizes)
    scene = make_occluder()
    settings = {k: v for k, v in OCCLUDER.items() if k != "grid"}
    auto = Renderer(48, 40, shadows="grid", **settings)
    auto.render(scene, buffers=())
    assert auto.grid_size() == auto_grid_size(scene.triangle_count, cpu=True) == 8
    assert auto.grid_pass.setup.n == 8
    blockers = Renderer(48, 40, shadows="grid", shadow_blockers=["blocker"], **settings)
    blockers.render(scene, buffers=())
    assert blockers.grid_size() == 8
    fixed = Renderer(48, 40, shadows="grid", grid=12, **settings)
    fixed.render(scene, buffers=())
    assert fixed.grid_pass.setup.n == 12
    assert Renderer(48, 40, shadows="occupancy", **settings).grid_size() == 32
    # more blocker triangles, a finer grid (capped at 32 on a CPU adapter); the count is the
    # blockers', not the scene's: the columns hold 5,376 of atrium:1's 9,580 triangles
    atrium = wgpu_il.load_scene("atrium:1")
    for blockers, triangles, n in ((None, 9580, 32), (["columns_0", "columns_1"], 5376, 26)):
        r = Renderer(48, 40, shadows="grid", shadow_blockers=blockers)
        r.render(atrium, buffers=(), read_image=False)
        assert r.grid_pass.setup.triangles == triangles
        assert r.grid_pass.setup.n == n == auto_grid_size(triangles, cpu=True) == r.grid_size()


def test_render_without_image_readback_keeps_timings_and_stats():
    """read_image=False (the benchmarks' frames): no image, the same stats, timings still read."""
    from wgpu_il import Renderer

    r = Renderer(48, 40, shadows="grid", **OCCLUDER)
    full = r.render(make_occluder(), buffers=())
    bare = r.render(make_occluder(), buffers=(), read_image=False)
    assert bare.color is None and bare.image is None and bare.buffers == {}
    # the grid's lists come in atomic-insertion order, so where a walk stops (and how many
    # triangles it tested) may differ from frame to frame; the rest is the same
    vary = ("mean_triangle_tests", "max_triangle_tests")
    assert ({k: v for k, v in bare.stats.items() if k not in vary}
            == {k: v for k, v in full.stats.items() if k not in vary})
    st = bare.stats
    assert st["segments_traced"] > 0
    assert 1 <= st["mean_dda_steps"] <= st["max_dda_steps"]
    assert 0 < st["mean_triangle_tests"] <= st["max_triangle_tests"]
    every = r.render(make_occluder(), buffers="all", read_image=False)
    assert every.color is None and "hdr" not in every.buffers and "gbuffer.normal" in every.buffers
    with pytest.raises(SceneError, match="read_image=False"):
        r.render(make_occluder(), buffers=["display"], read_image=False)
    assert set(bare.timings) == set(full.timings)


# ----------------------------------------------------------------------------- every structure


@pytest.mark.parametrize("mode", structure_names())
def test_every_structure_in_the_frame(mode):
    """Every registered structure through the ShadowStructure protocol in a real frame: every
    blocked-IL texel written (poison), its build timed under its own name, its stats and debug
    view present, its memory counted, and an exact structure's blocked IL equal to brute
    force's (same segments, float rounding only)."""
    from wgpu_il import Renderer

    kw = dict(il="kernel", rsm_size=32, kernel=7, vpl_level=0, shadow_scale=0.5, grid=8,
              lightmap_size=32)
    r = Renderer(48, 40, shadows=mode, poison=True, **kw)
    f = r.render(make_cornell())
    structure = r.structure
    assert type(structure) is STRUCTURES[mode] and r.passes["blocked"].structure == mode
    for name in ("shadow.blocked_lowres", "shadow.blocked"):
        assert not np.isnan(f.buffers[name]).any(), f"{mode}: {name} has unwritten texels"
    assert f.stats["segments_traced"] == f.buffers["shadow.blocked_lowres"][..., 3].sum() > 0
    assert set(structure.stats()) <= set(f.stats)
    assert structure.memory_bytes() > 0
    if structure.debug_buffer is not None:
        assert f.buffers[structure.debug_buffer].sum() > 0
        assert structure.debug_buffer in r.buffer_names()
    if r.gpu.has_timestamps and structure.name is not None:
        assert structure.name in f.timings
    if structure.exact:
        brute = Renderer(48, 40, shadows="brute", **kw).render(
            make_cornell(), buffers=["shadow.blocked_lowres"]).buffers["shadow.blocked_lowres"]
        a = f.buffers["shadow.blocked_lowres"]
        np.testing.assert_array_equal(a[..., 3], brute[..., 3])
        np.testing.assert_allclose(a[..., :3], brute[..., :3], rtol=1e-5, atol=1e-7)
        assert brute[..., :3].sum() > 0
    print(f"{mode}: {f.stats['segments_traced']} segments, {structure.memory_bytes()} bytes, "
          f"blocked Σ {f.buffers['shadow.blocked_lowres'][..., :3].sum():.5f}")


@pytest.mark.parametrize("mode", structure_names())
def test_every_structure_traces_like_brute_force(mode):
    """blocked.trace_segments works for every registered structure as built by the renderer:
    4,000 random segments through the Cornell box; an exact structure agrees with brute force
    on all but grazing segments (at most 0.1 %), an approximate one (occupancy) blocks every
    segment brute force blocks away from its ignored end cells at least as often."""
    from wgpu_il import Renderer
    from wgpu_il.passes.blocked import trace_segments

    r = Renderer(32, 24, il="kernel", rsm_size=16, kernel=3, shadows=mode, grid=8,
                 lightmap_size=32)
    r.render(make_cornell(), buffers=())
    lo, hi = (np.asarray(b) for b in r.gpu_scene.bounds)
    rng = np.random.default_rng(7)
    p0, p1 = rng.uniform(lo, hi, (4000, 3)), rng.uniform(lo, hi, (4000, 3))
    t = trace_segments(r.trace_structure(), p0, p1)
    assert t["structure_complete"].all() and t["brute_complete"].all()
    assert 0.05 < t["brute"].mean() < 0.95, "the test needs both blocked and clear segments"
    differ = int((t["structure"] != t["brute"]).sum())
    if STRUCTURES[mode].exact:
        assert differ <= 4, f"{mode}: {differ} of 4000 segments differ from brute force"
    else:
        # an approximate structure keeps at least its declared share of brute force's blocking
        assert t["structure"].sum() >= STRUCTURES[mode].min_blocked_share * t["brute"].sum()
    print(f"{mode}: {int(t['brute'].sum())}/4000 blocked, {differ} differ from brute force")
