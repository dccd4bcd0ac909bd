"""What the subcommands share: the error wrapper, scene loading from --camera/--light, and a
standalone `main` for `python -m` entry points."""

from __future__ import annotations

import sys
import warnings

from ..core.messages import OneLineParser
from .safety import run_safely


def load_plugins_safely() -> int:
    """load_light_kind_plugins() under run_safely (a plugin that fails is one error line, exit
    1): its status, 0 at once where they were loaded already. A second main() in one process
    (the tests', the hostile-case drivers') skipped the run_safely that did nothing but its
    final full gc.collect(): ~50-180 ms a command in a long-lived process."""
    from ..lights.kinds import light_kind_plugins_loaded, load_light_kind_plugins

    return 0 if light_kind_plugins_loaded() else run_safely(load_light_kind_plugins)


def run_parsed(args) -> int:
    """Run a parsed subcommand: our errors print one line and exit 1; Ctrl-C exits 130,
    SIGTERM/SIGHUP 128 + the signal's number, leaving no temporary file (cli/safety.py)."""
    return run_safely(lambda: args.func(args))


def run_alone(add_parser, command: str, argv=None) -> int:
    """`wgpu-il COMMAND ARGV` with only this subcommand registered (for `python -m ...`)."""
    if code := load_plugins_safely():  # before the help that lists their forms
        return code
    parser = OneLineParser(prog="wgpu-il")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return run_parsed(parser.parse_args([command, *(sys.argv[1:] if argv is None else argv)]))


def load_scene_from_args(args):
    """args.scene with --camera/--light applied; SceneError unless it has a camera and a light."""
    from ..scenes.load import (
        choose_lights,
        parse_light_spec,
        require_camera_and_light,
    )

    lights = light_specs(args)
    scene = load_scene_with_camera(args, [parse_light_spec(spec) for spec in lights])
    require_camera_and_light(scene)
    warn_of_camera_aspect(scene.camera, getattr(args, "width", None), getattr(args, "height", None))
    return choose_lights(scene, getattr(args, "lights", None), len(lights))


def load_scene_with_camera(args, lights: list, reorder: bool = True):
    """args.scene loaded with `lights` and --camera: an explicit camera goes first; a scene
    camera's NAME or INDEX is looked up once the scene is loaded (scenes/cameras.py) and made
    `scene.camera`; none given, of several cameras, says which is used. `reorder` False (the
    viewer's): (scene, the chosen camera's index or None), the cameras left in their order."""
    from ..scene import Camera
    from ..scenes.cameras import label, parse_camera_option, use_camera
    from ..scenes.load import load_scene

    # '' is an error, not left out
    camera = parse_camera_option(args.camera) if args.camera is not None else None
    explicit = camera if isinstance(camera, Camera) else None
    scene = load_scene(args.scene, camera=explicit, lights=lights)
    if explicit is None:
        from ..scenes.cameras import find_camera

        index = None if camera is None else find_camera(scene, camera)
        if index is not None and isinstance(camera.choice, int) and any(
                c.name == args.camera for i, c in enumerate(scene.cameras) if i != index):
            from ..core.messages import warning

            # the rule reads whole digits as an index: said, as the E:T form is below, so
            # that a camera named "2" is not silently another camera's index
            warning(f"--camera {args.camera} is read as the index of camera "
                    f"{label(scene.cameras[index], index)}; the scene's camera named "
                    f"'{args.camera}' is --camera name:{args.camera}")
        return use_camera(scene, index) if reorder else (scene, index)
    if any(c.name == args.camera for c in scene.cameras[1:]):
        from ..core.messages import warning

        # the rule reads a text with ':' as E:T: said, so a camera so named is not missed
        warning(f"--camera {args.camera} is read as a camera at E looking at T; the scene's "
                f"camera of that name is --camera name:{args.camera}")
    return scene if reorder else (scene, None)


def warn_of_camera_aspect(camera, width, height) -> None:
    """The image has the size asked for and the camera's vertical field of view, as glTF
    viewers draw a camera into their viewport; a file camera's own aspectRatio then frames
    otherwise, which is said in one line with the size that frames it as the file does."""
    aspect = getattr(camera, "aspect", None)
    if aspect is None or not width or not height:
        return
    from ..frame.view_uniforms import CameraAspectWarning, aspect_mismatch

    # said here, with the options that frame it: not again by the renderer (the session's
    # warning filters are restored when the command ends: core.messages.cli_session)
    warnings.filterwarnings("ignore", category=CameraAspectWarning)
    mismatch = aspect_mismatch(aspect, width, height)
    if mismatch is not None:
        from ..core.messages import warning

        side, framing_width = mismatch
        warning(f"the camera's aspect ratio {aspect:.4g} (the file's aspectRatio) is not the "
                f"image's {width}×{height} ({width / height:.4g}): the image keeps the camera's "
                f"vertical field of view and shows {side} at the sides than the file frames; "
                f"--width {framing_width} --height {height} frames it as the file does")


def light_specs(args) -> list[str]:
    """The --light options given (repeatable; one string where a command takes only one)."""
    specs = getattr(args, "light", None)
    if specs is None:
        return []
    return [specs] if isinstance(specs, str) else list(specs)
