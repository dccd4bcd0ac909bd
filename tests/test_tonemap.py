"""The tonemap pass (passes/tonemap.py, tonemap.wgsl) against numpy: exposure, each display
operator and the sRGB encoding, on the frame's own HDR image, from dark to radiance far beyond
what float32 can square (where ACES once drew white as black)."""

import numpy as np
import pytest


def srgb_encode(c):
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def tonemap_reference(hdr, exposure_ev: float, operator: str) -> np.ndarray:
    """8-bit sRGB of `hdr` (H×W×3 linear), in float64: no overflow to imitate."""
    x = np.maximum(hdr.astype(np.float64) * 2.0 ** exposure_ev, 0.0)
    if operator == "aces":  # Narkowicz's fit, which tends to 2.51 / 2.43 > 1: clamped to 1
        with np.errstate(over="ignore", invalid="ignore"):
            mapped = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)
        mapped = np.where(x > 1e4, 1.0, mapped)
    elif operator == "reinhard":
        with np.errstate(over="ignore", invalid="ignore"):
            mapped = np.where(np.isinf(x), 1.0, x / (1.0 + x))
    else:
        mapped = x
    return np.round(srgb_encode(np.clip(mapped, 0.0, 1.0)) * 255.0)


@pytest.mark.gpu
@pytest.mark.parametrize("intensity, exposure", [(1.0, 0.0), (1.0, 3.0), (1e15, 20.0)])
def test_tonemap_matches_numpy(intensity, exposure):
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    scene.light.intensity = intensity
    r = Renderer(32, 24, rsm_size=32, kernel=3, shadows="off")
    for operator in ("aces", "reinhard", "clamp"):
        r.configure(exposure=exposure, tonemap=operator)
        frame = r.render(scene, buffers=())
        ours = frame.image[..., :3].astype(np.float64)
        ref = tonemap_reference(frame.color, exposure, operator)
        # float32 on the GPU against float64 here: one step of 255 at a rounding boundary
        assert np.abs(ours - ref).max() <= 1, (operator, np.abs(ours - ref).max())
        if intensity > 1e10:  # the lit floor is white, under every operator
            floor = frame.color[-4:, 12:20].sum(-1) > 0
            assert floor.any() and np.all(ours[-4:, 12:20][floor] >= 254), operator
