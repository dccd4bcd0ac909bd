"""glTF animations as the spec plays them (no GPU): key times as the file stores them
(float32), CUBICSPLINE's Hermite spline, and what is not played, said in one line. Each case is a
hand-built file (test_loader's GltfBuilder) checked against the spec, computed here in numpy."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_loader import GltfBuilder

from wgpu_il.scenes.load import load_scene
from wgpu_il.scenes.transforms import quat_matrix


def _animated(b: GltfBuilder, times, samplers: list[tuple[str, np.ndarray, str]]):
    """One node (a triangle) per (interpolation, output values, path), animated from `times`."""
    t = b.accessor(np.float32(times))
    docs, channels = [], []
    for k, (interpolation, values, path) in enumerate(samplers):
        node = b.add("nodes", {"mesh": b.mesh()})
        docs.append({"input": t, "output": b.accessor(np.float32(values)),
                     "interpolation": interpolation})
        channels.append({"sampler": k, "target": {"node": node, "path": path}})
    b.add("animations", {"samplers": docs, "channels": channels})


@pytest.mark.parametrize("key", [1, 2, 3, 4])
def test_step_at_a_key_time_holds_that_keys_value(tmp_path, key):
    """glTF STEP: "the animated values remain constant to the output of the first keyframe, until
    the next keyframe": at a key's time, its value. The file stores key times as float32 (0.1 is
    0.100000001490116), so t = 0.1 s came 1.5e-9 s before its key and showed the previous key's
    value on the very frame of the key (0.1, 0.2 and 0.3 here; 0.7 rounds down and was right)."""
    times = [0.0, 0.1, 0.2, 0.3, 0.7]
    values = [[k, 0, 0] for k in range(len(times))]
    b = GltfBuilder()
    _animated(b, times, [("STEP", values, "translation")])
    scene = load_scene(b.write(tmp_path))
    scene.evaluate(times[key])
    assert scene.meshes[0].transform[0, 3] == key
    scene.evaluate(times[key] - 1e-4)  # just before the key: the one before
    assert scene.meshes[0].transform[0, 3] == key - 1


def test_cubicspline_follows_the_spec_hermite_and_starts_at_its_first_key(tmp_path):
    """glTF Appendix C: p(t) = (2u³ − 3u² + 1)·v_k + t_d(u³ − 2u² + u)·b_k + (−2u³ + 3u²)·v_k+1
    + t_d(u³ − u²)·a_k+1 over (in-tangent a, value v, out-tangent b) triplets, the first a and
    the last b unused; rotations normalised after; before the first key (here at 0.5 s), the
    first value."""
    rng = np.random.default_rng(3)
    times = np.float32([0.5, 1.25, 2.0])
    translation = rng.normal(size=(3, 3, 3))
    rotation = rng.normal(size=(3, 3, 4))
    b = GltfBuilder()
    _animated(b, times, [("CUBICSPLINE", translation.reshape(-1, 3), "translation"),
                         ("CUBICSPLINE", rotation.reshape(-1, 4), "rotation")])
    scene = load_scene(b.write(tmp_path))

    def hermite(out, t):
        ts, out = times.astype(np.float64), np.float32(out).astype(np.float64)
        if t <= ts[0] or t >= ts[-1]:
            return out[0 if t <= ts[0] else -1, 1]
        k = int(np.searchsorted(ts, t, side="right")) - 1
        td = ts[k + 1] - ts[k]
        u = (t - ts[k]) / td
        return ((2 * u**3 - 3 * u**2 + 1) * out[k, 1] + td * (u**3 - 2 * u**2 + u) * out[k, 2]
                + (-2 * u**3 + 3 * u**2) * out[k + 1, 1] + td * (u**3 - u**2) * out[k + 1, 0])

    for t in (0.0, 0.3, 0.7, 1.25, 1.6, 1.99, 2.5):
        scene.evaluate(t)
        np.testing.assert_allclose(scene.meshes[0].transform[:3, 3], hermite(translation, t),
                                   atol=1e-6)
        q = hermite(rotation, t)
        np.testing.assert_allclose(scene.meshes[1].transform[:3, :3],
                                   quat_matrix(q / np.linalg.norm(q)), atol=1e-6)


def test_skipped_animation_channels_are_one_line_per_kind(tmp_path):
    """Animated morph weights (and channels whose target is not a node, KHR_animation_pointer's)
    are skipped, said out loud: one line for the file, like every other thing not drawn. Each
    channel was a line of its own: a face rig's dozens of weights channels filled the terminal."""
    b = GltfBuilder()
    times, values = b.accessor(np.float32([0, 1])), b.accessor(np.float32([0, 1]))
    for k in range(8):
        b.add("nodes", {"mesh": b.mesh(), "weights": [0.0]})
        b.add("animations", {"samplers": [{"input": times, "output": values}],
                             "channels": [{"sampler": 0, "target": {"node": k, "path": "weights"}},
                                          {"sampler": 0, "target": {"path": "pointer"}}]})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(b.write(tmp_path))
    lines = [str(w.message) for w in caught]
    assert len(lines) == 2, lines
    weights, = (line for line in lines if "morph-target weights" in line)
    assert "animations[0].channels[0]" in weights and weights.endswith("and 2 more")
    pointer, = (line for line in lines if "without a target node" in line)
    assert "animations[0].channels[1]" in pointer and pointer.endswith("and 2 more")
    assert all(not a.channels for a in scene.animations)
