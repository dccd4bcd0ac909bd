"""structure_builds="on-change" (the default): a world-space shadow structure (grid, BVH) is
built only when the blocker geometry changed since the last build recorded; a static frame
traces the last one. Pinned against "every-frame": the same frames bit for bit, static or
moved, one at a time and in flight, and the build recorded exactly when something moved."""

import numpy as np
import pytest

from wgpu_il.frame.loop import FrameRequest
from wgpu_il.scenes.builtins import make_cornell

SETTINGS = dict(rsm_size=16, kernel=3, vpl_level=0, shadow_scale=0.5)
PARTS = ["shadow.blocked_lowres", "hdr"]


def _poses(scene):
    """The tall box where it stands, then moved 5 cm along x (two frames each)."""
    home = scene.mesh("tall_box").transform.copy()
    moved = home.copy()
    moved[0, 3] += 0.05
    return [home, home, moved, moved]


def _builds(renderer, mode):
    s = renderer.structure_for(mode)
    return (s.builds + s.refits) if mode == "bvh" else s.kept


@pytest.mark.gpu
@pytest.mark.parametrize("mode", ["grid", "bvh"])
def test_static_frames_keep_the_structure_and_match_every_frame_builds(mode):
    from wgpu_il import Renderer

    scene = make_cornell()
    poses = _poses(scene)
    every = Renderer(24, 20, shadows=mode, structure_builds="every-frame", **SETTINGS)
    kept = Renderer(24, 20, shadows=mode, **SETTINGS)
    want, got, updates = [], [], []
    for pose in poses:
        scene.set_transform("tall_box", pose)
        want.append(every.render(scene, buffers=PARTS).buffers)
        frame = kept.render(scene, buffers=PARTS)
        got.append(frame.buffers)
        updates.append(frame.stats.get("bvh_update"))
    for a, b in zip(want, got):
        for name in PARTS:
            np.testing.assert_array_equal(a[name], b[name])
    assert got[0]["shadow.blocked_lowres"][..., :3].max() > 0  # something was blocked
    assert not np.array_equal(got[1]["shadow.blocked_lowres"], got[2]["shadow.blocked_lowres"])
    structure = kept.structure_for(mode)
    # built for the first pose and for the moved one; the two repeats kept what they had
    assert structure.kept == 2
    if mode == "bvh":
        assert updates == ["build", "kept", "build", "kept"]
        assert structure.builds == 2 and every.structure_for(mode).builds == 4


@pytest.mark.gpu
def test_frames_in_flight_keep_and_rebuild_as_render_does():
    """Three frames in flight over the same poses: each equals render()'s, and the BVH's update
    each reports is its own (build, kept, build, kept)."""
    from wgpu_il import Renderer

    scene = make_cornell()
    poses = _poses(scene)
    one = Renderer(24, 20, shadows="bvh", **SETTINGS)
    want = []
    for pose in poses:
        scene.set_transform("tall_box", pose)
        want.append(one.render(scene, buffers=["hdr"]))
    scene.set_transform("tall_box", poses[0])

    def requests():
        for pose in poses:
            scene.set_transform("tall_box", pose)
            yield FrameRequest()

    got = list(Renderer(24, 20, shadows="bvh", **SETTINGS).frames(
        scene, requests(), depth=3, buffers=["hdr"]))
    assert [f.stats["bvh_update"] for f in got] == ["build", "kept", "build", "kept"]
    for a, b in zip(want, got):
        np.testing.assert_array_equal(a.buffers["hdr"], b.buffers["hdr"])


def test_structure_builds_setting_is_checked():
    from wgpu_il.errors import SettingsError
    from wgpu_il.settings import RenderSettings

    with pytest.raises(SettingsError, match="structure_builds"):
        RenderSettings(structure_builds="sometimes").validate()
