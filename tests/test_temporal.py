"""The optional temporal filter: an EMA of the net IL, reprojected through last frame's camera."""

import math

import numpy as np
import pytest

import wgpu_il
from wgpu_il import Renderer, SpotLight

# shadows off: these tests are about the filter of the IL (the default indirect shadows "auto"
# would subtract the blocked IL from it)
SMALL = dict(rsm_size=64, kernel=5, vpl_level=1, shadows="off")


def test_first_frame_and_static_scene_equal_the_unfiltered_il():
    """With nothing moving the EMA of a constant is that constant; the first frame has no history."""
    scene = wgpu_il.load_scene("cornell")
    plain = Renderer(48, 40, **SMALL).render(scene)
    filtered = Renderer(48, 40, temporal=0.8, **SMALL)
    first = filtered.render(scene)
    np.testing.assert_array_equal(first.buffers["il.temporal"][..., :3],
                                  np.maximum(plain.buffers["il.upsampled"][..., :3], 0))
    np.testing.assert_array_equal(first.color, plain.color)
    for _ in range(4):
        later = filtered.render(scene)
    np.testing.assert_allclose(later.color, plain.color, rtol=1e-5, atol=1e-7)
    assert "temporal.history" not in later.buffers


def _floor_flicker(temporal, frames=10):
    scene = wgpu_il.load_scene("cornell")
    base = scene.light
    renderer = Renderer(48, 40, temporal=temporal, **SMALL)
    series = []
    for i in range(frames):
        a = math.radians(0.5 * i)  # the light turns half a degree per frame
        d = np.array([math.sin(a), -math.cos(a), 0.0])
        light = SpotLight(base.position, d, base.color, base.intensity, base.inner_cone_angle,
                          base.outer_cone_angle)
        f = renderer.render(scene, light=light, buffers=["indirect", "gbuffer.position"])
        series.append(f.buffers["indirect"][..., 0])
    floor = np.abs(f.buffers["gbuffer.position"][..., 1]) < 1e-4
    s = np.stack(series)[:, floor]
    second = np.abs(s[2:] - 2 * s[1:-1] + s[:-2]).mean()  # what a smooth trend does not explain
    return second / s.mean()


def test_temporal_filter_reduces_flicker_while_the_light_moves():
    off, on = _floor_flicker(0.0), _floor_flicker(0.8)
    print(f"floor flicker (mean |2nd difference| / mean): off {off:.4f}, α = 0.8 {on:.4f}")
    assert on < 0.7 * off


def test_history_is_rejected_where_the_camera_sees_something_new():
    """After a jump of the camera, no pixel takes light from a surface it does not show."""
    from wgpu_il import Camera
    from wgpu_il.core.projection import camera_clip_from_world
    from wgpu_il.passes.temporal import POSITION_TOLERANCE

    scene = wgpu_il.load_scene("cornell")
    w, h = 48, 40
    renderer = Renderer(w, h, temporal=0.9, **SMALL)
    old_positions = renderer.render(scene).buffers["gbuffer.position"]
    moved = Camera.look_at((0.25, 0.4, 0.9), (-0.2, 0.1, -0.2), yfov_degrees=50)
    frame = renderer.render(scene, camera=moved)
    fresh = Renderer(w, h, **SMALL).render(scene, camera=moved)
    current = np.maximum(fresh.buffers["il.upsampled"][..., :3], 0)
    blended = frame.buffers["il.temporal"][..., :3]
    # Reproject every pixel into the old view in numpy: where the old view saw another surface
    # point there (or nothing), the filter must have used this frame's light alone.
    x = frame.buffers["gbuffer.position"]
    clip = np.c_[x[..., :3].reshape(-1, 3), np.ones(w * h)] @ camera_clip_from_world(scene.camera, w / h).T
    ndc = clip[:, :2] / clip[:, 3:]
    px = np.floor((ndc[:, 0] * 0.5 + 0.5) * w).astype(int)
    py = np.floor((0.5 - ndc[:, 1] * 0.5) * h).astype(int)
    inside = (clip[:, 3] > 0) & (px >= 0) & (px < w) & (py >= 0) & (py < h)
    seen = old_positions[np.clip(py, 0, h - 1), np.clip(px, 0, w - 1)]
    eye_distance = np.linalg.norm(x[..., :3].reshape(-1, 3) - moved.position, axis=-1)
    gap = np.linalg.norm(seen[:, :3] - x[..., :3].reshape(-1, 3), axis=-1)
    new = ~inside | (seen[:, 3] == 0) | (gap > 2 * POSITION_TOLERANCE * eye_distance)
    new &= x[..., 3].reshape(-1) == 1
    assert 0.05 < new.mean() < 0.95, new.mean()  # the jump shows both kinds of pixel
    np.testing.assert_array_equal(blended.reshape(-1, 3)[new], current.reshape(-1, 3)[new])
    renderer.reset_history()
    again = renderer.render(scene, camera=moved)
    np.testing.assert_array_equal(again.buffers["il.temporal"][..., :3], current)


def test_temporal_setting_is_validated():
    with pytest.raises(wgpu_il.SettingsError, match="temporal"):
        Renderer(8, 8, temporal=1.0)
