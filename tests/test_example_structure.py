"""examples/add_shadow_structure.py: a shadow structure added outside the package (one module,
one WGSL file, one registry line) is a valid setting, runs in the frame and answers exactly as
brute force does, in the frame and segment by segment."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.scenes.builtins import make_cornell, make_occluder

pytestmark = pytest.mark.gpu

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "add_shadow_structure.py"


@pytest.fixture(scope="module")
def example():
    from wgpu_il import settings
    from wgpu_il.passes.structures import STRUCTURES, unregister

    spec = importlib.util.spec_from_file_location("add_shadow_structure", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # registers "boxed-brute"
    try:
        assert STRUCTURES["boxed-brute"] is module.BoxedBrutePass
        assert "boxed-brute" in settings.shadow_modes()
        yield module
    finally:
        unregister("boxed-brute")
    assert "boxed-brute" not in settings.shadow_modes()


@pytest.mark.parametrize("make,kw", [
    (make_cornell, dict(il="kernel", rsm_size=32, kernel=7, vpl_level=0)),
    (make_occluder, dict(il="full", rsm_size=16))])
def test_example_structure_equals_brute_force_in_the_frame(example, make, kw):
    """Same segments per pixel and the same blocked irradiance as shadows="brute" (float
    rounding of the partial sums only), on a scene with real indirect shadows."""
    from wgpu_il import Renderer

    kw = dict(shadow_scale=0.5, poison=True, **kw)
    f = Renderer(48, 40, shadows="boxed-brute", **kw).render(make())
    b = Renderer(48, 40, shadows="brute", **kw).render(make(), buffers=["shadow.blocked_lowres"])
    got, want = f.buffers["shadow.blocked_lowres"], b.buffers["shadow.blocked_lowres"]
    assert not np.isnan(got).any()
    np.testing.assert_array_equal(got[..., 3], want[..., 3])
    np.testing.assert_allclose(got[..., :3], want[..., :3], rtol=1e-5, atol=1e-7)
    assert want[..., :3].sum() > 0 and f.stats["boxed_meshes"] >= 2
    # the boxes skip meshes: fewer triangle tests per segment than brute force
    assert f.stats["mean_triangle_tests"] < b.stats["mean_triangle_tests"]
    print(f"{make.__name__}: {f.stats['segments_traced']} segments, triangle tests per segment "
          f"{f.stats['mean_triangle_tests']:.1f} (brute {b.stats['mean_triangle_tests']:.1f})")


def test_example_structure_traces_like_brute_force(example):
    """blocked.trace_segments on 5,000 random segments through the Cornell box: the example's
    trace_segment agrees with brute force on every segment, every loop complete."""
    from wgpu_il import Renderer
    from wgpu_il.passes.blocked import trace_segments

    r = Renderer(32, 24, il="kernel", rsm_size=16, kernel=3, shadows="boxed-brute")
    r.render(make_cornell(), buffers=())
    lo, hi = (np.asarray(v) for v in r.gpu_scene.bounds)
    rng = np.random.default_rng(3)
    p0, p1 = rng.uniform(lo, hi, (5000, 3)), rng.uniform(lo, hi, (5000, 3))
    t = trace_segments(r.trace_structure(), p0, p1)
    assert t["structure_complete"].all() and t["brute_complete"].all()
    np.testing.assert_array_equal(t["structure"], t["brute"])
    assert 0.05 < t["brute"].mean() < 0.95
    assert t["visits"].mean() < 0.8 * t["visits"].max()  # boxes really skip meshes


def test_example_runs(example, capsys):
    out = example.main(32, 24)
    a = out["boxed-brute"].buffers["shadow.blocked_lowres"]
    b = out["brute"].buffers["shadow.blocked_lowres"]
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    assert "max |boxed-brute − brute|" in capsys.readouterr().out
