"""Offscreen rendering: the Cornell box straight into numpy (no window), saved as a PNG.

    python examples/offscreen.py [OUT.png [WIDTH HEIGHT]]

How it is tested: tests/test_viewer.py imports `main()` and checks the returned frame and the
PNG it writes (test_example_offscreen).
"""

from wgpu_il import load_scene
from wgpu_il.output import files as io
from wgpu_il.renderer import Renderer


def main(out_path="cornell.png", width=640, height=512):
    scene = load_scene("cornell")
    renderer = Renderer(width, height)           # every setting at its default: the talk's 15×15 kernel
    frame = renderer.render(scene, buffers=())   # () reads back only the final image: the fast path
    # frame.color: H×W×3 float32 linear radiance; frame.image: H×W×3 uint8 sRGB
    io.save(out_path, frame.image)
    gpu_ms = frame.timings.get("frame")
    print(f"wrote {out_path}: {width}×{height}, {scene.triangle_count} triangles"
          + (f", {gpu_ms:.2f} ms GPU" if gpu_ms is not None else "") + f" on {renderer.gpu.name}")
    return frame


if __name__ == "__main__":
    from wgpu_il.cli.options import output_path
    from wgpu_il.cli.script import run_with_arguments, whole

    run_with_arguments(main, output_path, whole(1), whole(1))  # bad input: one line, exit status 1
