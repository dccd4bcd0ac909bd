"""`wgpu-il reference` and `wgpu-il compare-reference`:

    wgpu-il reference SCENE [-o DIR] [--spp N] [--size WxH] [--seed S] [--variant V] [--direct-only]
    wgpu-il compare-reference SCENE [--reference PATH.npz] [--json] [render options...]

`reference` path-traces SCENE's direct and one-bounce indirect light (of every light of the
scene, or those --lights keeps; of a scene lit by its emitters alone, the emission seen and the
emitters' light one bounce) with Mitsuba 3 (the `[reference]` extra) into DIR/NAME.npz +
NAME.json; --direct-only skips the indirect light. `compare-reference` renders SCENE at the
reference's size with the given options and prints the relative RMSE of the direct and
indirect light and the indirect energy share per region (compare.py says what they mean).
Built-in scenes find their committed reference without --reference (and without Mitsuba).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import SettingsError
from ..fidelity.reference import (
    DEFAULT_SEED,
    DEFAULT_SIZE,
    DEFAULT_SPP,
    MIN_REFERENCE_SIDE,
    SEED_STRIDE,
)
from .common import load_scene_from_args
from .options import (
    CAMERA_HELP,
    SIZE_SETTINGS,
    add_light_options,
    add_render_options,
    builtin_scene_names,
    output_path,
    settings_from_args,
)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SettingsError(f"--size {text!r}: expected WxH, e.g. 256x256") from None
    if not (MIN_REFERENCE_SIDE <= w <= 8192 and MIN_REFERENCE_SIDE <= h <= 8192):
        # before Mitsuba is imported: a smaller one has no pixel to compare (reference.py)
        raise SettingsError(f"--size {text!r}: width and height must be in "
                            f"{MIN_REFERENCE_SIDE}..8192 (below {MIN_REFERENCE_SIDE}, few or no "
                            "pixels lie off a geometric edge, where a reference is compared)")
    return w, h


#: the largest --seed: fidelity/reference.py seeds the sampler of wavefront k with
#: seed·SEED_STRIDE + 1 + k, a Dr.Jit UInt32, so the seed times SEED_STRIDE must leave room below
#: 2^32 (--seed 5000, or -1, was an internal error: a TypeError from Sampler.seed)
MAX_SEED = (2**32 - 1) // SEED_STRIDE - 1


def _scene_name(spec: str) -> str:
    path = Path(spec)
    return path.stem if path.suffix else spec.replace(":", "_")


def cmd_reference(args):
    from ..fidelity.reference import render_reference, save_reference

    width, height = _size(args.size)
    if args.spp < 2:
        raise SettingsError(f"--spp must be at least 2, got {args.spp}")
    if not 0 <= args.seed <= MAX_SEED:
        raise SettingsError(f"--seed must be in 0..{MAX_SEED} (the path tracer's seeds are "
                            f"32-bit), got {args.seed}")
    folder = Path(args.output)
    if folder.is_file() or folder.suffix.lower() in (".npz", ".json"):
        # `-o cornell.npz`, as `render -o` takes a file: say what -o is here
        raise SettingsError(f"-o {folder}: -o takes a folder, not a file (the reference is "
                            f"written there as SCENE.npz and SCENE.json): give one, e.g. -o {folder.parent}")
    if not folder.is_dir():
        raise SettingsError(f"-o {folder}: no such folder; create it (mkdir -p {folder}) or give "
                            "an existing one")
    scene = load_scene_from_args(args)
    name = _scene_name(args.scene)
    from ..output.files import check_writable

    check_writable(folder / f"{name}.npz")  # a read-only folder lost the traced minutes

    def progress(done, spp, seconds):
        eta = seconds / done * (spp - done)
        print(f"\r{name}: {done}/{spp} spp, {seconds:.0f} s (~{eta:.0f} s left)", end="",
              file=sys.stderr, flush=True)

    ref = render_reference(scene, width, height, args.spp, args.seed, args.variant,
                           progress=None if args.quiet or args.direct_only else progress,
                           indirect=not args.direct_only)
    if not args.quiet:
        print(file=sys.stderr)
    npz, meta = save_reference(ref, folder, name)
    info = ref.info
    noise = info["indirect_noise_rel_rmse"]
    lit = ("lit by its emitters alone" if info.get("emitters")
           else f"{len(scene.lights)} light(s)")
    print(f"wrote {npz} and {meta}: {width}×{height}, {lit}, "
          f"{info['spp']} spp ({info['variant']}, Mitsuba {info['mitsuba']}) in "
          f"{info['seconds']:.0f} s; "
          + ("direct light only" if noise is None else f"indirect noise (rel. RMSE) {noise:.4f}"))


def cmd_compare_reference(args):
    from ..fidelity.compare import compare, compare_lights, format_result
    from ..fidelity.reference import load_reference

    scene = load_scene_from_args(args)
    ref = load_reference(args.reference or _scene_name(args.scene))
    width, height = ref.size
    if (args.width, args.height) not in ((None, None), (width, height)):
        raise SettingsError(f"--width/--height {args.width}×{args.height}: the reference is "
                            f"{width}×{height}; leave them out or make a reference of that size")
    several = ref.direct_lights is not None  # each light alone too
    result = (compare_lights if several else compare)(scene, ref, **settings_from_args(args))
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        traced = f"{ref.info.get('spp')} spp" if ref.has_indirect else "direct light only"
        print(f"{scene.name} at {width}×{height} against the reference "
              f"({traced}, {ref.info.get('variant')}):")
        print(format_result(result))


def add_parser(sub):
    """Add `reference` and `compare-reference` to the CLI's subparsers."""
    p = sub.add_parser("reference", help="path-trace the direct and one-bounce indirect ground "
                       "truth of a scene with Mitsuba 3 (needs the [reference] extra)")
    p.add_argument("scene", help=f"a .gltf/.glb/.obj file or a built-in scene: "
                                 f"{builtin_scene_names()}")
    p.add_argument("-o", "--output", default=".", metavar="DIR", type=output_path,
                   help="folder for NAME.npz and NAME.json (default: the current folder)")
    p.add_argument("--spp", type=int, default=DEFAULT_SPP,
                   help="indirect samples per pixel, rounded up to whole wavefronts (default %(default)s)")
    p.add_argument("--size", default=f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}", metavar="WxH",
                   help="image size (default %(default)s)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"random seed, 0..{MAX_SEED} (default %(default)s)")
    p.add_argument("--variant", help="Mitsuba variant (default: llvm_ad_rgb, else cuda_ad_rgb)")
    p.add_argument("--camera", metavar="EX,EY,EZ:TX,TY,TZ[:YFOV_DEG]|NAME|INDEX",
                   help=CAMERA_HELP)
    # --light repeatable and --lights as for `render` (a second --light replaced the first,
    # silently: a one-light reference of a two-light command line)
    add_light_options(p)
    p.add_argument("--direct-only", action="store_true",
                   help="trace only the direct light (exact with one sample per light)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_reference)

    p = sub.add_parser("compare-reference", help="measure a render against a scene's "
                       "path-traced reference: rel. RMSE and indirect energy share per region")
    p.add_argument("scene", help=f"a scene file or a built-in scene: {builtin_scene_names()}")
    p.add_argument("--reference", metavar="PATH.npz",
                   help="the reference (default: the committed one of a built-in scene)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    add_render_options(p, exclude=SIZE_SETTINGS)
    # the image size is the reference's: --width/--height only to say the same (render's
    # options, whose help showed "(default None)" here)
    for side in SIZE_SETTINGS:
        p.add_argument(f"--{side}", type=int, help=f"image {side} in pixels: the reference's, "
                       "which is the default (a different one is refused)")
    p.set_defaults(func=cmd_compare_reference)
