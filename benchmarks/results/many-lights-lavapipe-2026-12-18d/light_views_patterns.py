"""ViewUniforms.light_views alone (no renderer), 1,000 lights of benchmarks/many_lights.py,
thread time a frame (median of 38 after 2) for four ways a frame's lights change: none; every
light's colour rebound to an equal copy; one light moved in place; a third of them rebound to
equal copies (many-lights-lavapipe-2026-12-18d.md):

    PYTHONPATH=TREE python light_views_patterns.py TREE
"""

import os
import statistics
import sys
import time


def main(tree):
    sys.path.insert(0, tree)
    sys.path.insert(1, os.path.join(os.path.dirname(os.path.abspath(__file__)), *[".."] * 3))
    import numpy as np

    import benchmarks.many_lights as ml
    from wgpu_il.frame.view_uniforms import ViewUniforms
    from wgpu_il.lights.kinds import light_kind

    lights = ml.make_lights(1000)
    kinds = tuple(map(light_kind, lights))
    bounds = np.array([[-1, 0, -1], [1, 1, 1]], np.float32)
    out = {}
    for pattern in ("still", "all rebound equal", "one moving", "a third rebound equal"):
        views = ViewUniforms()
        for _ in range(2):
            views.light_views(lights, kinds, bounds, 64, 256)
        times = []
        for _ in range(40):
            if pattern == "all rebound equal":
                for light in lights:
                    light.color = light.color.copy()
            elif pattern == "a third rebound equal":
                for light in lights[::3]:
                    light.color = light.color.copy()
            elif pattern == "one moving":
                lights[-2].position[0] += 1e-5
            t0 = time.thread_time()
            views.light_views(lights, kinds, bounds, 64, 256)
            times.append(time.thread_time() - t0)
        out[pattern] = statistics.median(times[2:]) * 1e3
    print(tree, "  ".join(f"{k}: {v:.2f} ms" for k, v in out.items()))


if __name__ == "__main__":
    main(sys.argv[1])
