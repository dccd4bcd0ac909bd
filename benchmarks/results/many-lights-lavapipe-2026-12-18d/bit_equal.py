"""The bit-equality check of many-lights-lavapipe-2026-12-18d.md: ten frames each of 1, 100
and 1,000 lights (benchmarks/many_lights.py make_lights) in cornell 32×24 (still; a light moved
in place twice; its position rebound to a new array; another light dimmed; the camera moved in
place three times), every frame's `hdr` and `direct` buffers and image saved:

    PYTHONPATH=TREE python bit_equal.py TREE OUT.npz    (each tree; then compare as bytes)
"""

import os
import sys
import warnings


def main(tree, out):
    sys.path.insert(0, tree)
    sys.path.insert(1, os.path.join(os.path.dirname(os.path.abspath(__file__)), *[".."] * 3))
    import numpy as np

    import benchmarks.many_lights as ml
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.scenes.load import load_scene

    assert wgpu_il.__file__.startswith(os.path.abspath(tree)), wgpu_il.__file__
    res = {}
    for n in (1, 100, 1000):
        scene = ml.scene_with(load_scene("cornell"), ml.make_lights(n))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = Renderer(32, 24, max_il_lights=4, max_shadowed_lights=4, shadows="grid",
                         rsm_size=64)
            for f in range(10):
                light = scene.lights[-2] if n > 1 else scene.lights[0]
                if f in (2, 3):
                    light.position[0] += 0.01
                if f == 4:
                    light.position = light.position + 0.01
                if f == 5:
                    scene.lights[n // 2].intensity *= 0.5
                if f >= 7:  # the camera moving (in place: the scene's own camera)
                    scene.camera.world_from_camera[0, 3] += 0.02
                frame = r.render(scene, buffers=["hdr", "direct"])
                res[f"{n}_{f}_hdr"] = frame.buffers["hdr"]
                res[f"{n}_{f}_direct"] = frame.buffers["direct"]
                res[f"{n}_{f}_image"] = np.asarray(frame.image)
    np.savez(out, **res)
    print("saved", out, "from", wgpu_il.__file__)


if __name__ == "__main__":
    main(*sys.argv[1:3])
