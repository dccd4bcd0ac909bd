"""The Python API's call arguments, checked where the call is made (Renderer.render, frames,
buffer_names; FrameRequest items): a wrong type gets one line naming the fix, not an error
from deep inside (render("cornell") ended in "'str' object has no attribute 'camera'",
camera="front" in vars() of frame/view_uniforms.py, buffers="rsm.flux" was read as the names
'r', 's', 'm', ...). What the scene holds is core/numeric.py's (check_scene, check_placement)."""

from __future__ import annotations

import numbers
import os
from itertools import repeat

from ..errors import SceneError, SettingsError
from ..scene import Camera, Material, Mesh, Scene, trimesh_hint


def check_scene_argument(scene, call: str = "render()") -> None:
    """`scene` is a Scene whose mesh and material lists hold Mesh and Material objects (the
    light plan reads the materials before the upload checks them: a str appended to
    scene.materials ended in "'str' object has no attribute 'emits'"). Every frame: 2 µs for
    the atrium's 14 meshes (lavapipe machine)."""
    if not isinstance(scene, Scene):
        hint = (f": load it first, scene = wgpu_il.load_scene({os.fspath(scene)!r})"
                if isinstance(scene, (str, os.PathLike)) else "")
        raise SceneError(f"{call} takes a wgpu_il.Scene, got {type(scene).__name__}{hint}")
    for what in ("meshes", "materials", "cameras", "lights"):
        # assigned after the Scene was made (scene.lights = light, scene.meshes = None), each
        # was a raw TypeError: "'SpotLight' object is not iterable"
        items = getattr(scene, what)
        if not isinstance(items, (list, tuple)):
            one = what[:-1] if what != "meshes" else "mesh"
            raise SceneError(f"scene {scene.name!r}: scene.{what} must be a list (scene.{what} "
                             f"= [{one}, ...]), got {type(items).__name__}")
    for what, items, cls in (("meshes", scene.meshes, Mesh), ("materials", scene.materials,
                                                              Material)):
        if all(map(isinstance, items, repeat(cls))):  # a C loop: 10k meshes in ~0.3 ms
            continue
        i, item = next((i, x) for i, x in enumerate(items) if not isinstance(x, cls))
        hint = trimesh_hint([item], "; ")
        raise SceneError(f"scene {scene.name!r}: {what}[{i}] must be a wgpu_il."
                         f"{cls.__name__}, got {type(item).__name__}{hint}")


def frame_camera(scene: Scene, camera) -> Camera | None:
    """The frame's camera: `camera` (a Camera, or one of the scene's by name (str) or index
    (int): scenes/cameras.py), else the scene's first (None when it has none: the caller's
    error names the fix); either must be a Camera."""
    from ..scenes.cameras import camera_argument  # render_sequence's camera= too

    camera = camera_argument(scene, camera)
    chosen = scene.camera if camera is None else camera
    if chosen is not None and not isinstance(chosen, Camera):  # the scene's own
        raise SceneError(f"the camera of scene {scene.name!r} must be a wgpu_il.Camera "
                         f"(Camera.look_at(eye, target)), got {type(chosen).__name__}")
    return chosen


def buffer_request(buffers):
    """`buffers` of render()/frames(): "all", one buffer name, or an iterable of names (() for
    none) as a tuple of str. A str is tested first: a numpy array of names met `== "all"`
    elementwise ("The truth value of an array ... is ambiguous")."""
    if isinstance(buffers, str):  # "all", or one name, as the CLI's --buffer NAME
        return buffers if buffers == "all" else (buffers,)
    try:
        names = tuple(buffers)
    except TypeError:
        names = None
    if names is None or not all(isinstance(n, str) for n in names):
        raise SettingsError(f"buffers must be 'all', a buffer name or a list of names (() for "
                            f"none; Renderer.buffer_names(scene) lists them), got {buffers!r}")
    return tuple(str(n) for n in names)  # (np.str_ names as plain keys of Frame.buffers)


def read_image_flag(read_image) -> bool:
    """render()/frames()' `read_image`: True or False (read_image="no" read the image back)."""
    if not isinstance(read_image, bool):
        raise SettingsError(f"read_image must be True or False, got {read_image!r}")
    return read_image


#: the most frames in flight (frames()' depth, the bench's --depth, the viewer's): each holds
#: its read-backs, and the loop fills its ring before it yields a frame, so depth=10**6 of an
#: endless request stream grew by ~180 MB/s (64×48, every buffer) and never yielded one
MAX_FRAMES_IN_FLIGHT = 8


def frames_in_flight(depth) -> int:
    """frames()'s `depth` as an int in 1..MAX_FRAMES_IN_FLIGHT."""
    if (not isinstance(depth, numbers.Integral) or isinstance(depth, bool)
            or not 1 <= depth <= MAX_FRAMES_IN_FLIGHT):
        raise SettingsError(f"frames in flight (depth) must be an integer in "
                            f"1..{MAX_FRAMES_IN_FLIGHT} (2 or 3 keep a GPU fed), got {depth!r}")
    return int(depth)


def request_iterator(requests):
    """frames()'s `requests` as an iterator (one request per frame)."""
    try:
        return iter(requests)
    except TypeError:
        raise SettingsError("frames() takes an iterable of requests (FrameRequest, (camera, "
                            f"light) pairs or None), got {type(requests).__name__}") from None


def _not_a_pair(item) -> str:
    """What a request that is not a (camera, light) pair was, on one line: a Camera's or a
    light's repr spans lines (its numpy matrix: "got Camera(world_from_camera=array([[ 1., ...")
    and named no fix for the likeliest slip, one camera or one light given for the pair."""
    if isinstance(item, Camera):
        return "one Camera: give it as (camera, None), or FrameRequest(camera=camera)"
    if hasattr(item, "intensity"):  # a light of any kind (one registered from outside too)
        return (f"one {type(item).__name__}: give it as (None, light), or "
                "FrameRequest(light=light)")
    return " ".join(f"{item!r:.80}".split())


def request_pair(item) -> tuple:
    """A frames() request given as a pair: (camera, light or list of lights)."""
    if not (isinstance(item, (tuple, list)) and len(item) == 2):
        raise SettingsError("each frames() request must be a FrameRequest, a (camera, light) "
                            f"pair or None (the scene's camera and lights), got {_not_a_pair(item)}")
    return tuple(item)


def prepared_pair(chosen) -> tuple:
    """What a FrameRequest's prepare(scene) returned, when not None: (camera, light(s))."""
    if not (isinstance(chosen, (tuple, list)) and len(chosen) == 2):
        raise SettingsError("a FrameRequest's prepare(scene) must return None or a (camera, "
                            f"light) pair, got {_not_a_pair(chosen)}")
    return tuple(chosen)
