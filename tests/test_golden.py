"""Golden images of the built-in scenes on lavapipe, compared with a tolerance.

On a mismatch the rendered image and an amplified difference are written to tests/_failures/.
Regenerate with `pytest tests/test_golden.py --regenerate-goldens` after an intended change,
and look at the new PNGs before committing them. Only lavapipe renders are compared: other
drivers round differently.
"""

from pathlib import Path

import numpy as np
import pytest

GOLDENS = Path(__file__).parent / "goldens"
FAILURES = Path(__file__).parent / "_failures"

CASES = {
    "cornell_direct": ("cornell", dict(il="off")),
    # the kernel cases pin shadows="off" (the default became "auto"): they show the gather alone
    "cornell_kernel": ("cornell", dict(il="kernel", kernel=7, rsm_size=64, vpl_level=1,
                                       shadows="off")),
    # il="hybrid", 256² RSM, 1024² shadow map, indirect shadows "auto" (the grid here)
    "cornell_default": ("cornell", dict()),
    "occluder_kernel": ("occluder", dict(il="kernel", kernel=7, rsm_size=64, vpl_level=1,
                                         shadows="off")),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_image(case, gpu, request):
    import imageio.v3 as iio

    import wgpu_il
    from wgpu_il import Renderer

    if "llvmpipe" not in gpu.info.get("device", ""):
        pytest.skip("golden images are defined on lavapipe only")
    name, settings = CASES[case]
    image = Renderer(96, 72, **settings).render(wgpu_il.load_scene(name), buffers=()).image
    path = GOLDENS / f"{case}.png"
    if request.config.getoption("--regenerate-goldens") or not path.exists():
        if not request.config.getoption("--regenerate-goldens"):
            pytest.fail(f"no golden image {path}; run with --regenerate-goldens")
        GOLDENS.mkdir(exist_ok=True)
        iio.imwrite(path, image)
        pytest.skip(f"regenerated {path}")
    golden = iio.imread(path)
    diff = np.abs(image.astype(int) - golden.astype(int))
    # Tolerance: 2 levels per channel everywhere but 0.5% of the pixels (silhouette and shadow
    # edges may flip between lavapipe versions).
    bad = (diff > 2).any(-1)
    if bad.mean() > 0.005 or diff.max() > 64:
        FAILURES.mkdir(exist_ok=True)
        iio.imwrite(FAILURES / f"{case}.png", image)
        iio.imwrite(FAILURES / f"{case}_diff.png", np.clip(diff * 8, 0, 255).astype(np.uint8))
        pytest.fail(f"{case}: {bad.mean():.2%} of pixels differ by > 2 (max {diff.max()}); "
                    f"see {FAILURES}")
