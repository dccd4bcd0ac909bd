"""The second bounce against the path tracer (docs/FIDELITY.md "Two bounces"): the committed
two-bounce references are consistent with the one-bounce ones, and bounces=2 keeps the figures
recorded there (examples/bounce2_fidelity_table.py), as test_fidelity.py does for one bounce."""

from __future__ import annotations

import math

import pytest

from wgpu_il.fidelity.bounce2 import load_two_bounce, measure_two_bounce
from wgpu_il.fidelity.compare import energy_share, relative_rmse
from wgpu_il.fidelity.reference import load_reference

#: bounces=2, every other setting the default (hybrid, shadows auto, bounce2_grid 32), 256²:
#: rel. RMSE and energy share of the whole image and its thirds of the indirect light
#: (first + second bounce, against the references' one + two bounces) and of the second bounce
#: alone (bounces=2 minus bounces=1, against the two-bounce reference)
RECORDED = {
    "cornell": {"indirect": (0.1305, {"whole": 0.941, "top": 0.998, "middle": 0.874, "bottom": 0.912}),
                "image": (0.0628, {"whole": 0.970, "top": 0.998, "middle": 0.955, "bottom": 0.971}),
                "bounce2": (0.3484, {"whole": 0.808, "top": 0.867, "middle": 0.718, "bottom": 0.879})},
    # most of the occluder's second bounce comes from the blocker's back face, lit by the wall
    # and hidden from the camera: the screen-space second bounce cannot have it (FIDELITY.md)
    "occluder": {"indirect": (0.2894, {"whole": 0.813, "top": 0.376, "middle": 0.733, "bottom": 1.001}),
                 "image": (0.0227, {"whole": 0.975, "top": 0.980, "middle": 0.971, "bottom": 1.001}),
                 "bounce2": (0.6719, {"whole": 0.363, "top": 0.308, "middle": 0.364, "bottom": 0.817})},
}
MARGIN = 0.01


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_two_bounce_reference_agrees_with_the_one_bounce_reference(name):
    """Its own one-bounce estimate (max_depth 3 minus direct, other seeds) matches the committed
    one-bounce reference to their combined noise, and in energy to 0.5 %."""
    ref = load_reference(name)
    two = load_two_bounce(name)
    noise = math.hypot(ref.info["indirect_noise_rel_rmse"], two["info"]["indirect1_noise_rel_rmse"])
    got = relative_rmse(two["indirect1"], ref.indirect, ref.valid)
    assert got < 1.2 * noise, f"{got:.4f} against the noise {noise:.4f}"
    assert abs(energy_share(two["indirect1"], ref.indirect, ref.valid) - 1) < 0.005
    assert two["info"]["most_negative_wavefront_sum"] >= 0


@pytest.fixture(scope="module")
def renderer():
    from wgpu_il import Renderer

    return Renderer(256, 256)


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_second_bounce_does_not_slip_back(renderer, name):
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene(name)
    result = measure_two_bounce(scene, name, renderer, bounces=2)
    worse = []
    for what, (rmse, shares) in RECORDED[name].items():
        got = result[what]
        print(f"{name} {what}: rel. RMSE {got['rel_rmse']:.4f}, shares "
              + ", ".join(f"{k} {v:.3f}" for k, v in got["share"].items()))
        if got["rel_rmse"] > rmse + MARGIN:
            worse.append(f"{what} rel. RMSE {got['rel_rmse']:.4f} > recorded {rmse}")
        for region, share in shares.items():
            if abs(1 - got["share"][region]) > abs(1 - share) + MARGIN:
                worse.append(f"{what} share ({region}) {got['share'][region]:.3f}, recorded {share}")
    assert not worse, f"{name}: " + "; ".join(worse)


def test_a_noisier_run_does_not_replace_a_reference_without_force(tmp_path, capsys):
    """`python -m wgpu_il.fidelity.bounce2 cornell --spp 4` replaced the committed 1452-spp
    reference (its default folder) without a word (audit 11): refused before any tracing."""
    import json

    from wgpu_il.fidelity.bounce2 import main

    meta = tmp_path / "cornell_bounce2.json"
    meta.write_text(json.dumps({"spp": 1452}))
    with pytest.raises(SystemExit) as exit_:
        main(["cornell", "--spp", "4", "-o", str(tmp_path)])
    assert exit_.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wgpu-il: error: ") and "made with 1452 spp" in err[0]
    assert "--force" in err[0] and json.loads(meta.read_text()) == {"spp": 1452}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cornell_bounce2.json"]


def test_a_two_bounce_reference_too_small_for_an_edge_free_pixel_is_refused(tmp_path, capsys,
                                                                            monkeypatch):
    """`python -m wgpu_il.fidelity.bounce2 cornell --size 3` traced and wrote a reference of no
    edge-free pixel (as `wgpu-il reference --size 3x3` did): refused, one line naming the
    minimum, before Mitsuba is imported and nothing written."""
    import sys

    from wgpu_il.fidelity.bounce2 import main
    from wgpu_il.fidelity.reference import MIN_REFERENCE_SIDE

    monkeypatch.setitem(sys.modules, "mitsuba", None)  # an import of it would raise
    with pytest.raises(SystemExit) as exit_:
        main(["cornell", "--spp", "4", "--size", str(MIN_REFERENCE_SIDE - 1), "-o", str(tmp_path)])
    assert exit_.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wgpu-il: error: ")
    assert f"at least {MIN_REFERENCE_SIDE}×{MIN_REFERENCE_SIDE}" in err[0]
    assert list(tmp_path.iterdir()) == []
