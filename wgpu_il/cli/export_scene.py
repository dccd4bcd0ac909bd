"""`wgpu-il export-scene NAME OUT`: a built-in scene as standard glTF."""

from __future__ import annotations

from ..core.messages import report
from ..errors import WgpuIlError
from .options import builtin_scene_names, output_path


def add_parser(subparsers):
    p = subparsers.add_parser("export-scene", help="write a built-in scene as standard glTF")
    p.add_argument("name", help=f"built-in scene: {builtin_scene_names()}")
    p.add_argument("output", type=output_path, help="output .gltf or .glb file")
    p.set_defaults(func=run)
    return p


def run(args):
    from ..scenes.builtins import BUILTIN_SCENES, builtin_scene
    from ..scenes.export import export_gltf
    from ..scenes.load import builtin_hint

    scene = builtin_scene(args.name)
    if scene is None:  # "cornel", or "cornell:3": a parameter for a scene that takes none
        hint = builtin_hint(args.name).removeprefix("no built-in scene has that name: ")
        raise WgpuIlError(f"unknown built-in scene {args.name!r}{': ' + hint if hint else ''} "
                          f"(built-in scenes: {', '.join(sorted(BUILTIN_SCENES))})")
    export_gltf(scene, args.output)
    report(f"wrote {args.output} ({scene.triangle_count} triangles, {len(scene.lights)} light(s), "
           f"{len(scene.cameras)} camera(s))")
