"""The viewer's real frame rate through the window's present path, offscreen (issue 14).

    python benchmarks/viewer_present.py [--scene cornell] [--size 1280x1024] [--frames 300]
        [--shadows off,grid] [--hud off] [--targets texture,offscreen] [--out PATH.json]

Runs headless: no display, no window. For each `--shadows` mode it measures, in one process on
one device:

- `bench`: the pipelined frame loop alone (`bench.measure.pipelined_frames`, 3 in flight,
  nothing read back): the bench's wall-clock FPS, the ceiling the viewer is held to (issue 14's
  target: an uncapped viewer ≥ 0.8 × this).
- `texture`: `Viewer.draw`, the very function the window's canvas calls each frame, as the
  window runs it (2 frames in flight, present="gpu": the display texture blitted onto the
  canvas texture, nothing read back; the HUD), presenting into an offscreen texture through a
  stand-in canvas (`TextureCanvas`: the wgpu canvas context's calls the Presenter makes,
  `get_current_texture` giving one texture). What a window does, less the swap chain's own
  present, which vsync off leaves non-blocking.
- `texture-image`: the same with present="image" (the path before: the shown image read back
  into numpy, uploaded and blitted; what the text HUD and the debug views still take).
- `offscreen`: present="gpu" through rendercanvas's offscreen canvas (`canvas.draw()`), whose
  "bitmap" present reads the canvas texture back into numpy every frame (a window does not): a
  lower bound. (On an sRGB-only canvas the viewer falls back to the image path.)

Wall-clock FPS = frames / (wall seconds from the first timed draw's start to the last one's
end), after `--warmup` draws. The JSON holds the device, the revision, the settings and, per
measurement, FPS, ms per frame (median, p90) and the viewer's HUD FPS at the end.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

DEFAULT_OUT = ROOT / "benchmarks" / "results" / "viewer-present.json"
TARGETS = ("texture", "texture-image", "offscreen")


class TextureContext:
    """The part of wgpu's GPUCanvasContext the viewer's Presenter uses, over one texture."""

    def __init__(self, canvas):
        self.canvas = canvas
        self.device = None
        self.format = None
        self.texture = None

    def get_preferred_format(self, adapter) -> str:
        return "rgba8unorm"

    def configure(self, *, device, format, **_):
        self.device, self.format = device, format

    def get_current_texture(self):
        import wgpu

        w, h = self.canvas.get_physical_size()
        if self.texture is None or tuple(self.texture.size[:2]) != (w, h):
            self.texture = self.device.create_texture(
                label="viewer_present target", size=(w, h, 1), format=self.format,
                usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC)
        return self.texture

    def present(self):
        pass


class TextureCanvas:
    """A stand-in for a rendercanvas canvas whose frames go into a texture: what the Viewer
    calls on a canvas (sizes, event handlers, request_draw, the wgpu context, close)."""

    def __init__(self, size):
        self.size = (int(size[0]), int(size[1]))
        self.context = TextureContext(self)
        self.draw_function = None

    def get_wgpu_context(self):
        return self.context

    def get_physical_size(self):
        return self.size

    def get_logical_size(self):
        return tuple(float(v) for v in self.size)

    def get_pixel_ratio(self):
        return 1.0

    def add_event_handler(self, *args):
        pass

    def request_draw(self, draw_function=None):
        if draw_function is not None:
            self.draw_function = draw_function

    def draw(self):
        """One frame: the draw function the viewer registered, as the canvas would call it."""
        self.draw_function()

    def close(self):
        pass


def timed_draws(draw, frames: int, warmup: int) -> dict:
    """Wall-clock FPS of `frames` calls of `draw` after `warmup` ones, and ms per draw."""
    for _ in range(warmup):
        draw()
    ms = []
    start = time.perf_counter()
    for _ in range(frames):
        t0 = time.perf_counter()
        draw()
        ms.append((time.perf_counter() - t0) * 1e3)
    wall = time.perf_counter() - start
    ms.sort()
    return {"frames": frames, "warmup": warmup, "wall_s": wall, "wall_fps": frames / wall,
            "ms_per_frame": {"median": statistics.median(ms),
                             "p90": ms[min(len(ms) - 1, int(0.9 * len(ms)))],
                             "min": ms[0], "max": ms[-1]}}


def measure(scene, size, shadows: str, args, settings: dict) -> dict:
    from wgpu_il.bench.measure import pipelined_frames
    from wgpu_il.renderer import Renderer
    from wgpu_il.viewer import Viewer

    w, h = size
    renderer = Renderer(w, h, shadows=shadows, **settings)
    for _ in range(3):  # compile the pipelines before anything is timed
        renderer.render(scene, buffers=(), read_image=False)
    out = {"shadows": shadows}
    bench = pipelined_frames(renderer, scene, args.frames, depth=3).result()
    out["bench"] = {k: bench[k] for k in ("frames", "depth", "wall_s", "wall_fps", "gpu_fps",
                                          "wall_over_gpu_fps", "overflowed")}
    print(f"  shadows={shadows} bench: {bench['wall_fps']:.1f} FPS wall", flush=True)
    for target in args.targets:
        if target.startswith("texture"):
            canvas = TextureCanvas(size)
        else:
            from rendercanvas.offscreen import OffscreenRenderCanvas

            canvas = OffscreenRenderCanvas(size=size)
        present = "image" if target == "texture-image" else "gpu"
        viewer = Viewer(canvas, scene, renderer=renderer, hud=args.hud, render_scale=args.scale,
                        frames_in_flight=args.frames_in_flight, present=present)
        result = timed_draws(canvas.draw, args.frames, args.warmup)
        result["hud_fps"] = viewer.real_fps()  # what the HUD shows: presents per wall second
        result["frames_in_flight"] = viewer.frames_in_flight  # "auto" resolved
        result["over_bench_wall_fps"] = result["wall_fps"] / bench["wall_fps"]
        out[target] = result
        viewer.close()
        print(f"  shadows={shadows} {target}: {result['wall_fps']:.1f} FPS wall "
              f"({result['over_bench_wall_fps']:.2f} x bench), HUD {result['hud_fps']:.1f}",
              flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="cornell")
    ap.add_argument("--size", default="1280x1024", help="canvas size WxH (default %(default)s)")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--shadows", default="off,grid", help="comma-separated shadows modes")
    ap.add_argument("--hud", default="off", choices=("off", "text", "imgui"),
                    help="HUD drawn each frame (imgui needs a real canvas: offscreen target only)")
    ap.add_argument("--targets", default=",".join(TARGETS),
                    help="comma-separated, of: " + ", ".join(TARGETS) + " (default: all)")
    ap.add_argument("--scale", type=float, default=1.0, help="render scale (viewer --scale)")
    ap.add_argument("--frames-in-flight", type=lambda v: v if v == "auto" else int(v),
                    default="auto", help="the window's: auto (viewer/app.py "
                    "WINDOW_FRAMES_IN_FLIGHT: 3 on a GPU, 2 on a CPU adapter)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a render setting (repeatable), e.g. --set rsm_size=256")
    ap.add_argument("--out", default=str(DEFAULT_OUT))
    args = ap.parse_args(argv)
    args.targets = [t for t in args.targets.split(",") if t]
    if any(t not in TARGETS for t in args.targets):
        ap.error("--targets: " + ", ".join(TARGETS))
    if args.hud == "imgui" and any(t.startswith("texture") for t in args.targets):
        ap.error("--hud imgui needs a rendercanvas canvas: use --targets offscreen")

    import ast

    from wgpu_il.bench.provenance import device_info, git_revision, host_info, write_json
    from wgpu_il.gpu.device import get_gpu
    from wgpu_il.scenes.load import load_scene

    settings = {}
    for item in args.set:
        name, _, value = item.partition("=")
        try:
            settings[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            settings[name] = value
    w, h = (int(v) for v in args.size.lower().split("x"))
    scene = load_scene(args.scene)
    gpu = get_gpu()
    print(f"viewer_present: {args.scene} {w}x{h} on {gpu.name}", flush=True)
    doc = {"schema": "wgpu_il.viewer_present/1",
           "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
           "command": ["python", "benchmarks/viewer_present.py", *(argv or sys.argv[1:])],
           "git": git_revision(), "host": host_info(), "device": device_info(gpu),
           "settings": {"scene": args.scene, "size": [w, h], "frames": args.frames,
                        "warmup": args.warmup, "hud": args.hud, "render_scale": args.scale,
                        "frames_in_flight": args.frames_in_flight, "set": settings},
           "results": []}
    for shadows in args.shadows.split(","):
        doc["results"].append(measure(scene, (w, h), shadows, args, settings))
    doc["host"]["load_average_end"] = host_info().get("load_average")
    path = write_json(doc, args.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
