"""cProfile of the viewer's draws through the present="gpu" path (benchmarks/viewer_present.py's
TextureCanvas), cornell, shadows off, 2 and 3 frames in flight: where a draw's wall time goes.
On the H100 the viewer reached 0.56 of the bench's wall-clock FPS (issue 14 asks 0.8).

    python3 benchmarks/viewer_profile.py [WxH] [FRAMES]     (default 1280x1024 300)
"""
import cProfile
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "benchmarks")]
from viewer_present import TextureCanvas, timed_draws  # noqa: E402

from wgpu_il.renderer import Renderer  # noqa: E402
from wgpu_il.scenes.load import load_scene  # noqa: E402
from wgpu_il.viewer import Viewer  # noqa: E402

scene = load_scene("cornell")
size = tuple(int(v) for v in (sys.argv[1] if len(sys.argv) > 1 else "1280x1024").split("x"))
FRAMES = int(sys.argv[2]) if len(sys.argv) > 2 else 300
r = Renderer(*size, shadows="off")
for _ in range(3):
    r.render(scene, buffers=(), read_image=False)
for fif in (2, 3):
    canvas = TextureCanvas(size)
    v = Viewer(canvas, scene, renderer=r, hud="off", frames_in_flight=fif, present="gpu")
    timed_draws(canvas.draw, 30, 10)
    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    res = timed_draws(canvas.draw, FRAMES, 0)
    pr.disable()
    print(f"frames_in_flight={fif}: {res['wall_fps']:.1f} FPS wall (profiled), "
          f"{(time.perf_counter() - t0) / FRAMES * 1e3:.2f} ms per draw")
    st = pstats.Stats(pr)
    st.sort_stats("tottime").print_stats(18)
    st.sort_stats("cumulative").print_stats(22)
    v.close()
