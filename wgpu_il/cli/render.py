"""`wgpu-il render [SCENE] [-o OUT]`: one frame to an image, a linear radiance file or a buffer."""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..core.limits import check_render_memory, check_scene_for_gpu
from ..core.messages import check_gpu_errors, report
from ..core.numeric import check_image, check_render_options
from ..errors import SettingsError
from ..frame.readback import EIGHT_BIT, VOLUME_BUFFERS
from .common import load_scene_from_args
from .options import add_render_options, builtin_scene_names, output_path, settings_from_args


def add_parser(subparsers):
    p = subparsers.add_parser("render", help="render a scene to an image or buffer file")
    p.add_argument("scene", nargs="?", default="cornell",
                   help=f"a .gltf/.glb/.obj file or a built-in scene: {builtin_scene_names()} "
                        "(default %(default)s)")
    p.add_argument("-o", "--output", type=output_path, help="output file; .png (sRGB), .exr or .npy (linear float32). "
                   "Default: SCENE.png (with --buffer NAME: SCENE.NAME.png)")
    p.add_argument("--buffer", metavar="NAME",
                   help="write an intermediate buffer instead, e.g. gbuffer.normal, rsm.flux, il.lowres, direct")
    add_render_options(p)
    p.set_defaults(func=run)
    return p


def buffer_picture(name: str, data, exposure: float):
    """The PNG of a buffer: output.views.picture, except the light map's S×S list counts, shown as a
    log heat map (black: empty)."""
    import numpy as np

    from ..output.views import heat, picture, to_uint8

    if data.ndim == 2:
        top = float(data.max())
        return to_uint8(heat(np.log1p(data.astype(np.float64)) / np.log1p(top) if top > 0
                             else np.zeros(data.shape)))
    return picture(name, data, exposure)


def buffer_shape(data, volume: bool = False) -> str:
    """A buffer's own size for the "wrote ..." line (not the frame's: the RSM, the light map and
    the grid have theirs): "256×256, 4 channels", "128×128" or "8×8×8 volume" (`volume`: a
    VOLUME_BUFFERS one, whose shape is no test: a 4×4×4 grid read "4×4, 4 channels")."""
    shape = data.shape
    if data.ndim == 2:
        return f"{shape[1]}×{shape[0]}"
    if data.ndim == 3 and shape[2] <= 4 and not volume:
        return f"{shape[1]}×{shape[0]}, {shape[2]} channel{'' if shape[2] == 1 else 's'}"
    return "×".join(str(n) for n in shape[::-1]) + " volume"


def warn_if_one_view(renderer, name: str, views: int):
    """Warn (one line) when buffer `name` holds only the last of the frame's `views` light
    views: every per-light pass (RSM, shadow map, VPL maps) writes the same textures view after
    view; the direct light, the IL and blocked IL (low-res and upsampled) are summed over them
    (passes/light_sum.py); the G-buffer and the passes after the light loop run once."""
    from ..core.messages import warn
    from ..frame.pass_list import after_lights
    from ..lights.loop import ONCE_BEFORE_LIGHTS, UPSAMPLING_PASSES
    from ..passes.light_sum import LOWRES_SUMMED, SUMMED

    once = ONCE_BEFORE_LIGHTS + after_lights() + UPSAMPLING_PASSES
    per_view = {o.name for p in renderer.active_passes() if not isinstance(p, once)
                for o in p.outputs} - set(SUMMED) - set(LOWRES_SUMMED)
    if views > 1 and name in per_view:
        warn(f"buffer {name} holds the last of the frame's {views} light views only "
             "(a point light has six, one per cube face): render one light with one "
             "view (--light spot:... or directional:...) to see it whole, or see each "
             "light's own in `wgpu-il view`")


def run(args):
    from ..output import files as io
    from ..renderer import Renderer

    if args.buffer is not None and not args.buffer.strip():
        # `--buffer ""` (an unset shell variable) wrote the final image where a buffer was asked for
        raise SettingsError("--buffer needs a buffer's name, e.g. gbuffer.normal, rsm.flux, "
                            "il.lowres or direct; leave it out for the final image")
    name = Path(args.scene).stem if Path(args.scene).suffix else args.scene
    # a buffer's default name is its own: SCENE.png is the final image's, which a buffer
    # written there would replace
    default = f"{name}.{args.buffer}.png" if args.buffer else f"{name}.png"
    if args.output and (os.path.isdir(args.output) or args.output.endswith(("/", os.sep))):
        # `-o out/` meaning "into out/": it was "unknown extension ''"
        raise SettingsError(f"-o {args.output} {'is' if os.path.isdir(args.output) else 'names'} a "
                            f"directory; -o takes a file name: e.g. -o {Path(args.output) / default}")
    out = io.check_output_path(args.output or default)
    folder = out.parent
    if not folder.is_dir():  # else found only when the finished frame is written
        raise SettingsError(f"-o {out}: folder {folder} does not exist; create it "
                            f"(mkdir -p {folder}) or write elsewhere")
    io.check_writable(out)  # a read-only folder: found after the frame, which was lost
    if args.buffer in EIGHT_BIT and out.suffix.lower() == ".exr":  # before the render: io.save refuses it
        raise SettingsError(f"--buffer {args.buffer} is the 8-bit sRGB display image, which an "
                            f"EXR would hold as linear radiance 0–255: write -o "
                            f"{out.with_suffix('.png')} or .npy (its 8-bit values), or --buffer "
                            "hdr (or no --buffer) as .exr for the linear radiance")
    if args.buffer in VOLUME_BUFFERS and out.suffix.lower() == ".exr":
        # before the render, by name: io.save's shape check passed a grid of N ≤ 4 (N×N×N is
        # also an N×N image of N channels), and refused a larger one only after the frame
        raise SettingsError(f"--buffer {args.buffer} is a 3D volume (N×N×N cells), which a 2D "
                            f"EXR image cannot hold: write -o {out.with_suffix('.npy')} (all "
                            "of it) or .png (a mosaic of its slices)")
    check_render_options(args)
    check_render_memory(args.width, args.height, args.rsm_size, args.shadow_map_size)  # before anything is allocated
    scene = load_scene_from_args(args)
    t0 = time.perf_counter()
    renderer = Renderer(args.width, args.height, **settings_from_args(args))
    check_scene_for_gpu(scene, renderer.gpu)
    t1 = time.perf_counter()
    frame = renderer.render(scene, buffers=[args.buffer] if args.buffer else ())
    t2 = time.perf_counter()
    size = f"{args.width}×{args.height}"
    if args.buffer:
        warn_if_one_view(renderer, args.buffer, frame.stats.get("light_views", 1))
        data = frame.buffers[args.buffer]
        png = out.suffix.lower() == ".png"
        io.save(out, buffer_picture(args.buffer, data, args.exposure) if png else data)
        # a .png of a buffer of numbers is a picture of it (normals as colours, depths and
        # counts as heat maps, radiance scaled to its 99th percentile, a 4th channel left
        # out), not its values: said, where the line read as if the buffer had been written
        volume = args.buffer in VOLUME_BUFFERS
        keep = ".npy keeps" if volume else ".exr or .npy keep"  # no EXR holds a volume
        shown = (f", as a picture ({keep} its values)"
                 if png and data.dtype != "uint8" else "")
        what = f"buffer {args.buffer}, {buffer_shape(data, volume)}{shown}; frame {size}"
    else:
        check_image(frame.color)  # NaN/Inf pixels are an error to report, not a file to write
        check_gpu_errors()
        io.save(out, frame.image if out.suffix.lower() == ".png" else frame.color)
        what = (f"sRGB image, {size}" if out.suffix.lower() == ".png"
                else f"linear radiance (float32), {size}")
    gpu_ms = frame.timings.get("frame")
    gpu = f"{gpu_ms:.2f} ms GPU, " if gpu_ms is not None else ""
    report(f"wrote {out} ({what}, {scene.triangle_count} triangles) — "
           f"frame {gpu}{(t2 - t1) * 1e3:.0f} ms wall (+{(t1 - t0) * 1e3:.0f} ms setup) "
           f"on {renderer.gpu.name}")
