"""Choosing one of a scene's cameras by name or index: `--camera NAME|INDEX` (render, view,
animate, compare-reference), a batch job's camera, `Renderer.render(scene, camera="Top")` and
`Viewer(camera=1)`.

The command line's rule, so that an explicit camera and a camera's name are never confused:
a `--camera` text that starts with ``name:`` is a camera's name (whatever follows, colons and
digits included: ``name:2``, ``name:1,2,3:0,0,0``); else one with a ``:`` is the explicit form
EX,EY,EZ:TX,TY,TZ[:YFOV_DEG]; else whole digits are an index into the scene's cameras (0 is
the first); else it is a name. In Python a str is always a name and an int an index."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

from ..errors import SceneError, SettingsError
from ..scene import Camera, Scene
from .specs import CAMERA_SPEC, parse_camera_spec

NAME_PREFIX = "name:"


@dataclass(frozen=True)
class SceneCamera:
    """A camera of the scene, by `name` (str) or `index` (int), resolved once it is loaded."""

    choice: str | int
    flag: str = "--camera"

    def __str__(self) -> str:
        return str(self.choice)


def parse_camera_option(text: str) -> Camera | SceneCamera:
    """A `--camera` text (module docstring's rule): an explicit Camera or a SceneCamera."""
    text = str(text)
    if text.startswith(NAME_PREFIX):
        return SceneCamera(text[len(NAME_PREFIX):])
    if ":" in text:
        try:
            return parse_camera_spec(text)
        except SettingsError as e:
            raise SettingsError(f"{e} (a scene camera whose name has a ':' is picked with "
                                f"--camera {NAME_PREFIX}NAME)") from None
    if text.isdigit() and text.isascii():
        return SceneCamera(int(text))
    if not text.strip():
        raise SettingsError(f"camera {text!r} is not of the form {CAMERA_SPEC} (e.g. "
                            "0,1,3:0,0.5,0:40) nor a scene camera's NAME or INDEX")
    return SceneCamera(text)


def unique_camera_names(cameras) -> list[str]:
    """The names of `cameras`, (given name or "", fallback index) pairs in the scene's order,
    as the loader names a glTF file's cameras and export-scene writes them: a camera's own
    name, a repeated one made unique with _2, _3, ... (files.unique_name); a camera without
    one is camera{index} (its glTF cameras[] index), made unique against every name given.
    Given names go first: a camera named "camera1" keeps that name wherever an unnamed camera
    1 stands, whose "camera1" made `--camera camera1` pick the unnamed one after a round trip
    through export-scene (and named the file's own "camera1" camera1_2)."""
    from .files import NameSet, unique_name

    cameras = list(cameras)
    used = NameSet()
    names = [unique_name(name, used) if name else "" for name, _ in cameras]
    return [name or unique_name(f"camera{index}", used)
            for name, (_, index) in zip(names, cameras)]


def named_cameras(cameras: list[Camera], given: list[tuple[str, int]]) -> list[Camera]:
    """`cameras` (the glTF loader's, in the scene's order) named by unique_camera_names of
    their (given name or "", glTF cameras[] index) pairs `given`."""
    for camera, name in zip(cameras, unique_camera_names(given)):
        camera.name = name
    return cameras


def label(camera: Camera, index: int) -> str:
    """"'Front' (0)", or "(0)" for a camera without a name."""
    return f"{camera.name!r} ({index})" if camera.name else f"({index})"


def camera_list(scene: Scene) -> str:
    """The scene's cameras with their indices: "0 'Front', 1 'Top', 2 (no name)"."""
    return ", ".join(f"{i} {c.name!r}" if c.name else f"{i} (no name)"
                     for i, c in enumerate(scene.cameras))


def find_camera(scene: Scene, choice, flag: str = "camera=") -> int:
    """The index in `scene.cameras` of `choice` (a name, or an index), or SettingsError naming
    the scene's cameras (and the near name meant, for a slip)."""
    if isinstance(choice, SceneCamera):
        choice, flag = choice.choice, choice.flag
    asked = f"{flag}{choice!r}" if flag.endswith("=") else f"{flag} {choice}"
    cameras = scene.cameras
    if not cameras:
        given = ({"camera=": "pass camera=Camera.look_at(eye, target)",
                  "--camera": f"give --camera {CAMERA_SPEC}"}.get(flag)
                 or 'give an explicit {"eye", "target"} camera or the orbit sampler')
        raise SettingsError(f"{asked}: scene {scene.name!r} has no camera of its own to pick by "
                            f"name or index: {given}, or add a camera to the file")
    have = f"scene {scene.name!r} has {len(cameras)} camera{'' if len(cameras) == 1 else 's'}"
    if isinstance(choice, numbers.Integral) and not isinstance(choice, bool):
        if 0 <= choice < len(cameras):
            return int(choice)
        named = [i for i, c in enumerate(cameras) if c.name == str(choice)]
        hint = (f"; the camera named '{choice}' is {flag} {NAME_PREFIX}{choice}"
                if named and flag == "--camera" else "")
        raise SettingsError(f"{asked}: {have} (indices 0 to {len(cameras) - 1}): "
                            f"{camera_list(scene)}{hint}")
    if not isinstance(choice, str):
        # (reached from the Viewer: render() and render_sequence() take a Camera before this)
        own = (" (a Camera of your own: put it in scene.cameras and pick it by index)"
               if isinstance(choice, Camera) else "")
        raise SettingsError(f"{flag} picks one of the scene's cameras by name (str) or index "
                            f"(int), got {type(choice).__name__}{own}")
    if not choice:  # every camera without a name has name "": it picked the first of those
        asked = f"{flag} {NAME_PREFIX}" if flag == "--camera" else asked
        raise SettingsError(f"{asked}: a camera's name is not empty: give one of "
                            f"{camera_list(scene)}, or its index")
    found = [i for i, c in enumerate(cameras) if c.name == choice]
    if len(found) > 1:  # only in a scene built in code: the loader makes names unique
        raise SettingsError(f"{asked}: {have}, {len(found)} of them named {choice!r}: pick one "
                            f"by index ({', '.join(map(str, found))})")
    if found:
        return found[0]
    import difflib

    names = [c.name for c in cameras if c.name]
    folded = {n.lower(): n for n in names}
    near = folded.get(choice.lower()) or next(
        iter(difflib.get_close_matches(choice, names, n=1, cutoff=0.6)), None)
    hint = f"; did you mean {near!r}?" if near else ""
    if flag.endswith("=") and choice.isdigit() and int(choice) < len(cameras):
        hint += f"; camera={choice} (an int) picks by index"
    elif choice[1:].isdigit() and choice[:1] == "-" and not near:  # Python's "the last": no
        hint += f"; an index is 0 to {len(cameras) - 1} (0: the first)"
    elif not near:  # perhaps no name was meant: the explicit form
        hint += ("; or pass a Camera (Camera.look_at(eye, target))" if flag.endswith("=")
                 else f"; or give a camera as {CAMERA_SPEC}" if flag == "--camera" else "")
    raise SettingsError(f"{asked}: {have} and none is named {choice!r}: "
                        f"{camera_list(scene)}{hint}")


def resolve_camera(scene: Scene, camera, flag: str = "camera="):
    """`camera` as a Camera: a name or index (or SceneCamera) picks one of `scene.cameras`;
    None and a Camera are returned as they are."""
    if camera is None or isinstance(camera, Camera):
        return camera
    return scene.cameras[find_camera(scene, camera, flag)]


def camera_argument(scene: Scene, camera, flag: str = "camera="):
    """A Python call's `camera=` (Renderer.render through core.arguments.frame_camera, the frames
    it records, render_sequence): a name or index picks one of `scene.cameras` (find_camera's
    SettingsError for an unknown one), None (the scene's own) and a Camera are as given,
    anything else is one SceneError line. One function, so that render() and
    render_sequence() say the same of the same mistake (render_sequence had its own copy,
    whose words for a wrong type were not render()'s)."""
    if isinstance(camera, (str, numbers.Integral)) and not isinstance(camera, bool):
        camera = resolve_camera(scene, camera, flag)
    if camera is not None and not isinstance(camera, Camera):
        raise SceneError(f"{flag} must be a wgpu_il.Camera (Camera.look_at(eye, target)) or a "
                         f"scene camera's name or index, got {type(camera).__name__}")
    return camera


def use_camera(scene: Scene, camera) -> Scene:
    """Make the chosen scene camera `scene.camera` (moved first in `scene.cameras`: the same
    object, so an animated camera node still poses it) for the commands that render
    `scene.camera`; None leaves the scene as it is and, with several cameras, says which one
    is used (once, here)."""
    if camera is None:
        if len(scene.cameras) > 1:
            from ..core.messages import note

            note(default_camera_note(scene))
        return scene
    index = find_camera(scene, camera)
    scene.cameras.insert(0, scene.cameras.pop(index))
    return scene


def default_camera_note(scene: Scene) -> str:
    """"scene has 3 cameras; using 'Front' (0): --camera NAME|INDEX picks another"."""
    return (f"scene has {len(scene.cameras)} cameras; using {label(scene.cameras[0], 0)}: "
            "--camera NAME|INDEX picks another")
