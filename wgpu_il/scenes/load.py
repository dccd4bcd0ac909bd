"""Loading a scene: a glTF 2.0 (.gltf / .glb) or Wavefront OBJ (+MTL) file, or a built-in scene
by name; and `require_camera_and_light` for callers that render it."""

from __future__ import annotations

import os
from pathlib import Path

from ..core.numeric import check_scene
from ..errors import SceneError, SettingsError
from ..lights.kinds import light_kind, light_type_names
from ..scene import Camera, Scene, light_list
from .builtins import BUILTIN_SCENES, PARAMETRIC_SCENES, builtin_scene
from .gltf import load_gltf
from .obj import load_obj
from .specs import CAMERA_SPEC, light_spec_forms, parse_camera_spec, parse_light_spec

__all__ = ["SCENE_SUFFIXES", "choose_lights", "load_scene", "parse_camera_spec",
           "parse_light_spec", "require_camera_and_light"]

SCENE_SUFFIXES = (".gltf", ".glb", ".obj")


def load_scene(path_or_name, camera: Camera | None = None, light=None, lights=()) -> Scene:
    """Load a scene file (.gltf, .glb, .obj) or a built-in scene (see `builtins.BUILTIN_SCENES`).

    `camera` / `light` (one, or a list as render(light=...) takes; or several `lights`), when
    given, go first in `scene.cameras` / `scene.lights`, so they are the ones `scene.camera` /
    `scene.light` return; the file's own follow them. render(scene) renders every one of them
    (the command line's `choose_lights` picks among them: `--lights`).
    """
    # light= may be a list, as render(light=[...]) and FrameRequest(light=[...]) take it (here
    # it was one light named "list": "light must be a SpotLight, ... got list")
    one = list(light) if isinstance(light, (list, tuple)) else [light] if light is not None else []
    given = one + light_list(lights)
    if camera is not None and not isinstance(camera, Camera):
        # render(camera=1) and render(camera="Top") pick a camera of the scene; here camera= adds
        # one, so a name or an index is the render()'s (it said "camera must be a Camera, got
        # int", where render() of the same took it)
        pick = (f"; to render the scene's camera {camera!r}, pass it to render(scene, "
                f"camera={camera!r}) (or --camera on the command line)"
                if isinstance(camera, (str, int)) and not isinstance(camera, bool) else "")
        raise SettingsError(f"load_scene()'s camera= adds a camera and must be a Camera "
                            f"(Camera.look_at(eye, target)), got {type(camera).__name__}{pick}")
    for each in given:
        try:
            light_kind(each)  # a registered kind's light (lights.kinds.register_light_kind)
        except SceneError:
            *most, last = light_type_names()
            raise SettingsError(f"light must be a {', '.join(most)} or {last}, got "
                                f"{type(each).__name__}") from None

    scene = _load(path_or_name, light_given=bool(given))
    if camera is not None:
        scene.cameras.insert(0, camera)
    scene.lights[:0] = given
    check_scene(scene)  # finite, float32-safe numbers; NaN/zero normals regenerated
    return scene


def _load(path_or_name, light_given: bool) -> Scene:
    if not isinstance(path_or_name, (str, os.PathLike)) or path_or_name == "":
        # pathlib's "expected str, bytes or os.PathLike object, not NoneType", and "" was the
        # current folder ("scene file '.' is not a regular file")
        raise SceneError(f"load_scene() takes a scene file's path or a built-in scene's name "
                         f"({', '.join(sorted(BUILTIN_SCENES))}), got {path_or_name!r}")
    path = Path(path_or_name)
    try:
        exists, is_file = path.exists(), path.is_file()
    except OSError as e:  # a name past the file system's 255 bytes (ENAMETOOLONG): no file
        exists = is_file = False
        why = f"cannot be read: {e.strerror or e}"
    else:
        why = "does not exist"
    # A real file wins over a built-in of the same name: the user asked for that file.
    # Built-ins may take a parameter: "atrium:4" is the atrium at detail 4.
    if isinstance(path_or_name, str) and not exists:
        scene = builtin_scene(path_or_name)
        if scene is not None:
            return scene
    if not exists:
        hint = _did_you_mean(path) if why == "does not exist" else ""
        raise SceneError(f"scene file '{path}' {why}{hint} "
                         f"(built-in scenes: {', '.join(sorted(BUILTIN_SCENES))})")
    if not is_file:
        raise SceneError(f"scene file '{path}' is not a regular file")
    suffix = path.suffix.lower()
    if suffix in (".gltf", ".glb"):
        return load_gltf(path, light_given)
    if suffix == ".obj":
        return load_obj(path)
    if str(path_or_name).partition(":")[0] in BUILTIN_SCENES:
        # the file wins over the built-in (above): say so, or "unknown extension ''" is a riddle
        fix = (f"; this file hides the built-in scene {str(path_or_name)!r}: run from another "
               "folder to render the built-in")
    else:
        # .fbx, .blend, .dae, .usd, .stl, .ply ...: Blender reads them all and writes glTF
        fix = "; convert it to glTF 2.0 (e.g. in Blender: import it, then File > Export > glTF 2.0 (.glb))"
    raise SceneError(f"scene file '{path}' has an unknown extension '{path.suffix}': "
                     f"expected one of {', '.join(SCENE_SUFFIXES)}{fix}")


def _did_you_mean(path: Path) -> str:
    """For a name with no scene extension that slips from a built-in scene's name:
    " and no built-in scene has that name: did you mean 'cornell'?"; else ""."""
    if path.suffix.lower() in SCENE_SUFFIXES or len(path.parts) > 1:
        return ""  # a file name or a path: the file is what is missing
    hint = builtin_hint(path.name)
    return f" and {hint}" if hint else ""


def builtin_hint(spec: str) -> str:
    """What is wrong with `spec` as a built-in scene's name ("cornel", "Cornell", "cornell-lamp",
    "cornell:4"), naming the fix ("no built-in scene has that name: did you mean 'cornell'?");
    "" when it is no near miss of one."""
    import difflib

    name, sep, arg = spec.partition(":")
    folded = {n.lower().replace("-", "_"): n for n in BUILTIN_SCENES}
    close = folded.get(name.lower().replace("-", "_")) or next(
        iter(difflib.get_close_matches(name.lower(), list(BUILTIN_SCENES), n=1, cutoff=0.75)), None)
    if close is None:
        return ""
    if close == name:  # "cornell:4": the name is right, the parameter is not its
        return (f"the built-in scene '{name}' takes no ':' parameter (only "
                f"{', '.join(f'{n}:N' for n in sorted(PARAMETRIC_SCENES))} do)")
    return f"no built-in scene has that name: did you mean '{close}{sep}{arg}'?"


def choose_lights(scene: Scene, choice: str | None = None, given: int = 0) -> Scene:
    """Keep the lights a frame renders (the renderer renders every one of `scene.lights`):
    `choice` "all", "first" or a count N (the first N) of the `given` lights (--light
    options, which come first) followed by the file's; None: the `given` lights if any, else
    all. The lights a `choice` leaves out are named in a warning: never dropped silently.
    (Without --lights, --light replaces the scene's lights: the user named the lights to
    render, and nothing is dropped behind their back; `--light X --lights all` adds X to them.)"""
    if choice is None:
        keep = given if given else len(scene.lights)
    elif choice == "all":
        keep = len(scene.lights)
    else:
        try:
            keep = 1 if choice == "first" else int(choice)  # first: a count, checked as 1 is
        except ValueError:
            keep = 0
        if keep < 1:
            raise SettingsError(f"--lights must be all, first or a count ≥ 1, got {choice!r}")
        if keep > len(scene.lights):  # rendered the lights there were, saying nothing
            have = len(scene.lights)
            if given:
                what = f"{have} lights to choose from{_given_first(given, have)}"
            elif have:
                what = f"scene '{scene.name}' has {have} light{'' if have == 1 else 's'}"
            else:
                raise SettingsError(f"--lights {choice}: scene '{scene.name}' has no light (its "
                                    "emitters light it); leave --lights out or add --light")
            raise SettingsError(f"--lights {choice}: {what}; ask for at most {have} (or all)")
    dropped = scene.lights[keep:]
    if dropped and choice is not None:
        from ..core.messages import warn
        from ..lights.budget import light_names

        why = f"--lights {choice}"
        # the first six and how many more (light_names): every name of a file of 1,000 lights
        # made a line the CLI cut at 600 characters, the fix at its end with it
        names = light_names(dropped)
        of = (f"{len(scene.lights)} lights{_given_first(given, len(scene.lights))}" if given
              else f"the scene's {len(scene.lights)} lights")
        warn(f"rendering {keep} of {of} ({why}); "
             f"not rendered: {names} (--lights all renders every one)")
    del scene.lights[keep:]
    return scene


def _given_first(given: int, total: int) -> str:
    """" (the 2 --light ones, then the scene's 1)": what a --lights count counts, with --light."""
    if not given:
        return ""
    ones = "the --light one" if given == 1 else f"the {given} --light ones"
    return f" ({ones}, then the scene's {total - given})"


def require_camera_and_light(scene: Scene):
    """Return (camera, light), or raise SceneError saying what to pass for whichever is missing.
    A scene with an emissive material needs no light (light None): its emitters light it."""
    problems = []
    if scene.camera is None:
        problems.append(
            f"scene '{scene.name}' has no camera: add a perspective camera to the file, or pass "
            f"camera=Camera.look_at(...) (CLI: --camera {CAMERA_SPEC})")
    if scene.light is None and not any(m.emits for m in scene.materials):
        # the fix a file of its type can carry: OBJ has no lights, only MTL emission
        in_file = ("an emissive material (MTL Ke) to the file" if scene.name.lower().endswith(".obj")
                   else "a KHR_lights_punctual spot, point or directional light to the file")
        problems.append(
            f"scene '{scene.name}' has no light: add {in_file}, or pass light=SpotLight.look_at(...), "
            f"PointLight(...) or DirectionalLight(...) (CLI: --light "
            f"{light_spec_forms(' or --light ', ' or --light ')})")
    if problems:
        raise SceneError("; ".join(problems))
    return scene.camera, scene.light
