"""The batch job spec: parsing, validation and its expansion into jobs.

A spec (JSON, or YAML when PyYAML is installed) names scenes, cameras, lights, settings, sweeps
and outputs; the batch is their cartesian product

    jobs = scenes × cameras × lights × sweep combinations

in that order (the job index runs fastest over the sweep). Cameras and lights are explicit
entries or samplers (samplers.py) whose draws depend on (seed, scene index, entry, sample) only,
so the same spec gives the same jobs whatever the worker count or order, and every setting
value of a sweep sees the same camera and light. See docs/BATCH.md for the format.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import WgpuIlError
from ..frame.readback import EIGHT_BIT, VOLUME_BUFFERS, known_buffer_names
from ..output import files as io
from ..settings import FLOAT_SETTINGS, RenderSettings
from . import samplers
from .spec_text import SpecError, read_spec_text

TOP_KEYS = ("seed", "scenes", "cameras", "lights", "settings", "sweep", "outputs", "name")
#: output name → (what it is, the file formats it may be written as; the first is the default)
IMAGE_OUTPUTS = {"image": ("tonemapped sRGB image", ("png",)),
                 "color": ("linear radiance, float32", ("exr", "npy"))}
AOV_FORMATS = ("npy", "exr")
_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True)
class Output:
    name: str  # "image", "color" or a renderer buffer name (Renderer.buffer_names())
    format: str  # png, exr, npy

    @property
    def filename(self) -> str:
        return f"{self.name}.{self.format}"

    @property
    def is_buffer(self) -> bool:
        return self.name not in IMAGE_OUTPUTS


@dataclass
class Job:
    """One render: everything a worker needs, as plain JSON values (the manifest records them)."""

    index: int
    id: str
    scene: str
    seed: int
    camera: dict  # {"eye", "target", "yfov_deg"}, {"scene": true} or with "index"/"name"
    light: dict  # {"type": "spot", ...} / {"type": "directional", ...} / {"scene": true}
    settings: dict  # RenderSettings fields (width and height included)
    outputs: list[Output] = field(default_factory=list)
    #: scene_digest() of its scene file when the batch began (None: a built-in scene); kept
    #: out of the key, so that datasets made before it keep theirs, and recorded beside it
    scene_sha256: str | None = None

    def describe(self) -> dict:
        return {"job": self.id, "index": self.index, "scene": self.scene, "seed": self.seed,
                "camera": self.camera, "light": self.light, "settings": self.settings,
                "outputs": [o.filename for o in self.outputs]}

    @functools.cached_property  # asked by the resume check and each record: 40 µs a job
    def key(self) -> str:
        """Hash of what the job renders: a resumed batch redoes a job whose key changed."""
        text = json.dumps(self.describe(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class BatchSpec:
    seed: int
    scenes: list[str]
    cameras: list  # entries: explicit dicts, sampler dicts, "scene" or CameraPick
    lights: list
    settings: dict
    sweep: dict[str, list]
    outputs: list[Output]
    base_dir: Path  # relative scene paths are relative to the spec file
    #: the RenderSettings fields of each sweep combination, in sweep_combinations() order,
    #: checked once (parse_spec); every job of a combination shares its dict, read only
    resolved: list[dict] = field(default_factory=list)

    def sweep_combinations(self) -> list[dict]:
        keys = list(self.sweep)
        return [dict(zip(keys, values)) for values in itertools.product(*self.sweep.values())]


# -- parsing ---------------------------------------------------------------------------------


def load_spec(path) -> BatchSpec:
    """Read and validate a spec file (.json, or .yaml/.yml with PyYAML)."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"batch spec {path} " + ("is not a file" if path.exists()
                                                  else "does not exist"))
    try:
        # utf-8-sig: a byte-order mark (Windows editors write one) is no reason to refuse
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:  # was "internal error: UnicodeDecodeError"
        raise SpecError(f"{path}: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset "
                        f"{e.start}): save the spec as UTF-8 JSON or YAML") from None
    except OSError as e:
        raise SpecError(f"cannot read batch spec {path}: {io.os_error_text(e)}") from None
    data = read_spec_text(path, text)
    return parse_spec(data, base_dir=path.parent)


def parse_spec(data, base_dir=".") -> BatchSpec:
    if not isinstance(data, dict):
        raise SpecError("a batch spec is a mapping with keys 'scenes', 'cameras', 'lights', "
                        "'outputs' (and optionally 'seed', 'settings', 'sweep')")
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise SpecError(f"unknown spec key(s) {unknown}; known: {list(TOP_KEYS)}")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SpecError(f"'seed' must be a non-negative integer, got {seed!r}")
    scenes = data.get("scenes")
    if isinstance(scenes, str):
        scenes = [scenes]
    if not isinstance(scenes, list) or not scenes or not all(isinstance(s, str) and s for s in scenes):
        raise SpecError("'scenes' must be a non-empty list of built-in scene names or file paths, "
                        f"e.g. [\"cornell\"]; got {scenes!r}")
    _check_scenes_once(scenes, Path(base_dir))
    cameras = _entries(data.get("cameras", ["scene"]), "cameras", samplers.CAMERA_SAMPLERS,
                       samplers.check_camera, picks=True)
    lights = _entries(data.get("lights", ["scene"]), "lights", samplers.LIGHT_SAMPLERS,
                      samplers.check_light, groups=True)
    _check_entries_once(cameras, "cameras")
    _check_entries_once(lights, "lights")
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        raise SpecError(f"'settings' must be a mapping of RenderSettings fields, got {settings!r}")
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise SpecError(f"'sweep' must map setting names to lists of values, got {sweep!r}")
    for key, values in sweep.items():
        if not isinstance(values, list) or not values:
            raise SpecError(f"sweep {key!r} must be a non-empty list of values, got {values!r}")
        # 1 and 1.0 of a float setting are one value (RenderSettings makes the int a float)
        seen = [json.dumps(float(v) if key in FLOAT_SETTINGS and type(v) is int else v,
                           sort_keys=True) for v in values]
        twice = next((v for v, text in zip(values, seen) if seen.count(text) > 1), None)
        if twice is not None or len(set(seen)) != len(seen):
            # each copy is a job that renders the same files again under another id
            raise SpecError(f"sweep {key!r} lists {twice!r} more than once: keep one")
        if key in settings:
            raise SpecError(f"setting {key!r} is both in 'settings' and in 'sweep': keep one")
    spec = BatchSpec(seed=seed, scenes=scenes, cameras=cameras, lights=lights,
                     settings=dict(settings), sweep=dict(sweep),
                     outputs=_outputs(data.get("outputs")), base_dir=Path(base_dir))
    _check_job_count(spec)  # before the sweep's product is listed: it may not fit in memory
    # every combination must be valid settings; each is checked once here, not once per job
    # (30,000 jobs took 22 s in RenderSettings checks before the first one rendered)
    spec.resolved = [resolved_settings(spec.settings, combo)
                     for combo in spec.sweep_combinations()]
    return spec


def _check_scenes_once(scenes: list[str], base_dir: Path) -> None:
    """A scene listed twice (the same name, or the same file however written: `box.obj` and
    `./box.obj`) is refused, as a sweep value listed twice is: with explicit or the scene's
    own cameras and lights, every job of the second copy rendered the first's images again
    under other ids (sampler draws differ by scene index, which a sampler's `count` gives
    without a copy)."""
    import os

    seen: dict[str, int] = {}
    for i, scene in enumerate(scenes):
        path = job_scene_path(scene, base_dir)
        same = scene if path is None else os.path.normcase(os.path.abspath(path))
        if same in seen:
            raise SpecError(f"scenes[{i}] {scene!r} is scenes[{seen[same]}] "
                            f"{scenes[seen[same]]!r} again: each of its jobs would render the "
                            "same scene again under another id; keep one (a sampler's 'count' "
                            "draws more cameras or lights)")
        seen[same] = i


#: jobs one spec may expand to. Each job is held in memory from the start (~2 KB with its
#: settings) and is a manifest line of ~2.5 KB, so a million jobs are a 2.5 GB manifest that
#: every rerun reads; a spec multiplying to more (a sweep of 100 × 100 × 100 values, two
#: samplers of 3000 draws) is split into specs of their own folders
MAX_JOBS = 1_000_000


def _job_factors(spec: BatchSpec) -> list[tuple[str, int]]:
    def draws(entries) -> int:
        return sum(e.count if isinstance(e, samplers.Sampler) else 1 for e in entries)

    return [("scene(s)", len(spec.scenes)), ("camera(s)", draws(spec.cameras)),
            ("light(s)", draws(spec.lights)),
            ("sweep combination(s)", math.prod(len(v) for v in spec.sweep.values()))]


def _job_count(spec: BatchSpec) -> int:
    return math.prod(n for _, n in _job_factors(spec))


def _check_job_count(spec: BatchSpec) -> None:
    factors = _job_factors(spec)
    total = math.prod(n for _, n in factors)
    if total > MAX_JOBS:
        raise SpecError(f"the spec multiplies to {total:,} jobs ("
                        + " × ".join(f"{n:,} {what}" for what, n in factors)
                        + f"); a batch holds at most {MAX_JOBS:,}: split it into several specs, "
                        "each with its own --out")


@dataclass(frozen=True)
class LightGroup:
    """A lights entry {"group": [entries]}: one job lit by all of them together, each member an
    explicit light, a sampler (its `count` draws all in the group) or "scene" (the scene's own
    lights)."""

    members: list


@dataclass(frozen=True)
class CameraPick:
    """A cameras entry naming the scene's own: `choice` a camera's name or index, or every
    camera of the scene (`every`: the entry "all"), resolved per scene by expand_jobs."""

    choice: str | int | None = None
    every: bool = False
    #: given as {"scene": NAME}: a camera's name on purpose, never a slip of "scene" or "all"
    keyed: bool = False


def _camera_pick(entry, where: str):
    """A CameraPick for "all", "NAME", an INDEX or {"scene": NAME|INDEX} (the form for a
    camera named "scene" or "all"); None for any other entry."""
    if entry == "all":
        return CameraPick(every=True)
    if isinstance(entry, dict) and set(entry) == {"scene"} and entry["scene"] is not True:
        entry = entry["scene"]
        if not (isinstance(entry, str) and entry) and not (
                isinstance(entry, int) and not isinstance(entry, bool) and entry >= 0):
            raise SpecError(f"{where}: {{\"scene\": ...}} takes true, a camera's name or its "
                            f"index ≥ 0, got {entry!r}")
        return CameraPick(entry, keyed=True)
    if isinstance(entry, str) and entry and entry != "scene":
        return CameraPick(entry)
    if isinstance(entry, int) and not isinstance(entry, bool):
        if entry < 0:
            raise SpecError(f"{where}: a scene camera's index is ≥ 0 (0: the first), got {entry}")
        return CameraPick(entry)
    return None


#: the cameras entries beside those of the lights, for the messages that list the entries
PICKS = ", \"all\", or a scene camera's name or index"


def _entries(value, what, sampler_kinds, check_explicit, groups: bool = False,
             picks: bool = False) -> list:
    if isinstance(value, (dict, str)) or (picks and isinstance(value, int)):
        value = [value]
    if not isinstance(value, list) or not value:
        kinds = (f"explicit, sampler, \"scene\"{PICKS}" if picks else
                 f"explicit, sampler or \"scene\"{', or a group' if groups else ''}")
        raise SpecError(f"'{what}' must be a non-empty list of entries ({kinds}), got {value!r}")
    entries = []
    for i, entry in enumerate(value):
        where = f"{what}[{i}]"
        if entry == "scene":
            entries.append("scene")
        elif picks and (pick := _camera_pick(entry, where)) is not None:
            entries.append(pick)
        elif groups and isinstance(entry, dict) and "group" in entry:
            if set(entry) != {"group"}:
                raise SpecError(f"{where}: a group is {{\"group\": [lights]}} alone, got the "
                                f"key(s) {sorted(set(entry) - {'group'})} beside it")
            members = entry["group"]
            # one member may stand alone, as _entries reads it: {"group": {"group": [...]}} is
            # a nested group too (it was refused as a light without a "type")
            listed = members if isinstance(members, list) else [members]
            if any(isinstance(m, dict) and "group" in m for m in listed):
                raise SpecError(f"{where}.group: a group cannot hold another group; list "
                                "their lights in one")
            entries.append(LightGroup(_entries(members, f"{where}.group", sampler_kinds,
                                               check_explicit)))
        elif isinstance(entry, dict) and "sampler" in entry:
            kind = entry["sampler"]
            # (a list or mapping there is no sampler's name: `in` of it raised TypeError)
            if not isinstance(kind, str) or kind not in sampler_kinds:
                raise SpecError(f"{where}: unknown sampler {kind!r}; {what} samplers: "
                                f"{sorted(sampler_kinds)}")
            try:
                entries.append(sampler_kinds[kind].from_spec(entry))
            except samplers.SamplerError as e:
                raise SpecError(f"{where}: {e}") from None
        elif isinstance(entry, dict):
            try:
                entries.append(check_explicit(entry))
            except samplers.SamplerError as e:
                raise SpecError(f"{where}: {e}") from None
        else:
            kinds = f"a mapping, \"scene\"{PICKS}" if picks else "a mapping or \"scene\""
            raise SpecError(f"{where} must be {kinds}, got {entry!r}")
    return entries


def _check_entries_once(entries: list, what: str) -> None:
    """Two entries that render the same (an explicit camera or light, "scene", a camera pick or
    a group of such, given twice): each copy is a job that renders the same files again under
    another id, as a scene or a sweep value listed twice would (both refused). A sampler draws
    anew for each entry, and so does a group holding one; a group's own members may repeat
    (the same light listed twice in a frame is twice as bright)."""
    seen: dict[str, int] = {}
    for i, entry in enumerate(entries):
        fixed = entry.members if isinstance(entry, LightGroup) else [entry]
        if not all(isinstance(e, (str, dict, CameraPick)) for e in fixed):
            continue
        key = json.dumps(fixed, sort_keys=True, default=repr)
        if key in seen:
            raise SpecError(f"{what}[{i}] is {what}[{seen[key]}] again: each of its jobs would "
                            "render the same files as that entry's under another id; keep one")
        seen[key] = i


def _outputs(value) -> list[Output]:
    if not isinstance(value, list) or not value:
        raise SpecError("'outputs' must be a non-empty list, e.g. [\"image\", \"color:exr\", "
                        f"\"gbuffer.normal\"]; got {value!r}")
    outputs = []
    for entry in value:
        if not isinstance(entry, str) or not entry:
            raise SpecError(f"output {entry!r} must be a string NAME or NAME:FORMAT")
        name, _, fmt = entry.partition(":")
        if not _NAME.match(name):
            raise SpecError(f"output {entry!r}: names are letters, digits, '.', '_' and '-'")
        formats = IMAGE_OUTPUTS[name][1] if name in IMAGE_OUTPUTS else AOV_FORMATS
        fmt = fmt or formats[0]
        if fmt not in formats:
            raise SpecError(f"output {entry!r}: {name} can be written as {', '.join(formats)}")
        # a volume as NAME:exr is refused here, before anything renders (it failed every job
        # after rendering it, with io.check_exr_shape's error; and a grid of N ≤ 4 was written)
        if fmt == "exr" and name in VOLUME_BUFFERS:
            raise SpecError(f"output {entry!r}: {name} is a 3D volume (N×N×N cells), which a 2D "
                            f"EXR image cannot hold; write {name}:npy")
        if fmt == "exr" and name in EIGHT_BIT:  # held 0–255 floats, read as radiance
            raise SpecError(f"output {entry!r}: {name} is the 8-bit sRGB display image (image's "
                            "pixels, with alpha), and an EXR is read as linear radiance: write "
                            f"{name}:npy (its 8-bit values) or image, or hdr:exr / color:exr "
                            "for the linear radiance")
        outputs.append(Output(name, fmt))
    names = [o.filename for o in outputs]
    if len(set(names)) != len(names):
        raise SpecError(f"outputs list a file twice: {names}")
    known = known_buffer_names()
    for o in outputs:
        if o.is_buffer and o.name not in known:
            # a typo ("gbuffer.normals") rendered and failed every job, each with the list of
            # that frame's buffers; no frame of any settings has it, so the spec is wrong
            near = difflib.get_close_matches(o.name, sorted(known), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise SpecError(f"output {o.name!r} is no buffer of any frame{hint}: outputs are "
                            f"'image', 'color' or one of {sorted(known)}")
    return outputs


_SETTING_NAMES = tuple(f.name for f in dataclasses.fields(RenderSettings))


def resolved_settings(base: dict, combo: dict) -> dict:
    """The RenderSettings fields of one sweep combination, validated (one-line errors)."""
    merged = {**base, **combo}
    known = set(_SETTING_NAMES)
    unknown = sorted(set(merged) - known)
    if unknown:
        raise SpecError(f"unknown setting(s) {unknown}; RenderSettings has {sorted(known)}")
    if isinstance(merged.get("shadow_blockers"), list):
        merged["shadow_blockers"] = tuple(merged["shadow_blockers"])
    try:
        settings = RenderSettings(**merged)
    except WgpuIlError as e:
        raise SpecError(f"settings {combo or base}: {e}") from None
    # the fields as they are (flat values): dataclasses.asdict's deep copy took half the time
    fields = {name: getattr(settings, name) for name in _SETTING_NAMES}
    if fields["shadow_blockers"] is not None:
        fields["shadow_blockers"] = list(fields["shadow_blockers"])
    return fields


# -- expansion -------------------------------------------------------------------------------


def scene_label(scene: str) -> str:
    """A file-name-safe label of a scene reference: the built-in's name or the file's stem."""
    label = Path(scene).stem if Path(scene).suffix else scene
    return re.sub(r"[^A-Za-z0-9_\-]+", "-", label).strip("-") or "scene"


def job_scene_path(scene: str, base_dir: Path) -> Path | None:
    """The file of a scene reference (relative paths: from the spec's folder); None for a
    built-in scene's name."""
    path = Path(scene)
    if not path.suffix:
        return None
    return path if path.is_absolute() else Path(base_dir) / path


def check_scene_file(index: int, scene: str, base_dir: Path) -> None:
    """A relative scene path that names no file from the spec's folder, where relative paths
    are read from, is one line saying so, and naming the path to write where the file is
    there from the current folder: `wgpu-il batch specs/s.json` with `models/box.obj` (beside
    `specs/`, as a shell path from the current folder) was "scene file 'specs/models/box.obj'
    does not exist", the path it had looked in but not why there."""
    import os

    path = job_scene_path(scene, base_dir)
    if path is None or Path(scene).is_absolute() or os.path.lexists(path):
        return
    folder = str(base_dir) if str(base_dir) not in ("", ".") else "the current folder"
    here = Path(scene)
    hint = ""
    if scene.startswith("~") and Path(scene).expanduser().is_file():
        # a shell expands ~ on the command line; nothing does in a spec's text
        hint = (f"; a spec's paths are not expanded as a shell's (~ is no home folder here): "
                f"write {str(Path(scene).expanduser())!r}")
    elif here.is_file():
        rel = Path(os.path.relpath(here.resolve(), Path(base_dir).resolve())).as_posix()
        hint = (f"; {scene} from the current folder exists: write it as {rel!r} (from the "
                "spec's folder) or as an absolute path")
    raise SpecError(f"scenes[{index}] {scene!r}: no such file in {folder}, the spec's folder, "
                    f"which relative scene paths are read from{hint}")


def load_job_scene(scene: str, base_dir: Path):
    """Load a scene by name or path (relative paths: from the spec's folder)."""
    from ..scenes.load import load_scene

    path = job_scene_path(scene, base_dir)
    return load_scene(scene if path is None else str(path))


def scene_digest(scene: str, base_dir: Path) -> str | None:
    """sha256 of a scene file's bytes and, for a .gltf or .glb, of the buffer and image files
    its URIs name, for a .obj, of its .mtl files and their texture maps (each side file's name and
    bytes); None for a built-in scene. The key names the scene by its path only: a scene file
    edited in place gave a rerun nothing to render, its jobs "done" with the old content, and
    so did an .obj's .mtl or texture edited in place until they were followed here."""
    path = job_scene_path(scene, base_dir)
    if path is None:
        return None
    sha = hashlib.sha256()
    try:
        data = path.read_bytes()
    except OSError:
        return None  # the loader says why, in one line
    sha.update(data)
    if path.suffix.lower() in (".gltf", ".glb"):
        # the document as the loader reads it (its reader, from the bytes read here): a .glb's
        # buffers past the first and its images may be files its URIs name too (glTF 4.4),
        # and were left out; a file naming none keeps the digest of its bytes alone, as
        # datasets recorded it
        from ..errors import SceneError
        from ..scenes.gltf import GltfReader

        try:
            doc = GltfReader(path, raw=data).doc
        except SceneError:
            doc = {}  # the loader says why
        uris = [item.get("uri") for key in ("buffers", "images")
                for item in (doc.get(key) or []) if isinstance(doc, dict) and isinstance(item, dict)]
        for uri in uris:
            if isinstance(uri, str) and not uri.startswith("data:"):
                from urllib.parse import unquote

                sha.update(uri.encode())
                try:
                    sha.update((path.parent / unquote(uri)).read_bytes())
                except OSError:
                    pass  # the loader said so, or its glTF does not need the file
    elif path.suffix.lower() == ".obj":
        from ..scenes.obj import side_files

        # resolved as the loader resolves them (one resolution, scenes/obj.py), each named by
        # its path from the .obj's folder: a texture renamed is another scene too. An .obj
        # naming none keeps the digest of its bytes alone, as recorded before.
        root = path.parent.resolve()
        for side in side_files(path):
            try:
                data = side.read_bytes()
            except OSError:
                continue  # the loader says why
            sha.update(f"{side.relative_to(root).as_posix()}\0{len(data)}\0".encode())
            sha.update(data)
    return sha.hexdigest()


def expand_jobs(spec: BatchSpec) -> list[Job]:
    """Every job of the batch, in index order. Loads each scene once (CPU only) for its bounds,
    which the samplers need."""
    combos = spec.sweep_combinations()
    settings = spec.resolved or [resolved_settings(spec.settings, c) for c in combos]
    # ids keep job order when listed by name: 5 digits, more for a batch of more jobs
    # ("100000_..." sorted before "10001_...")
    digits = max(5, len(str(_job_count(spec) - 1)))
    jobs = []
    for scene_index, scene_ref in enumerate(spec.scenes):
        check_scene_file(scene_index, scene_ref, spec.base_dir)
        scene = load_job_scene(scene_ref, spec.base_dir)
        lo, hi = scene.bounds()
        bounds = (np.asarray(lo, np.float64), np.asarray(hi, np.float64))
        cameras = _realise(spec.cameras, spec.seed, scene_index, samplers.CAMERA_STREAM, bounds)
        lights = _realise(spec.lights, spec.seed, scene_index, samplers.LIGHT_STREAM, bounds)
        if any(c == {"scene": True} for c in cameras) and scene.camera is None:
            raise SpecError(f"scene {scene_ref!r} has no camera of its own: give 'cameras' "
                            "explicitly or through the orbit sampler")
        cameras = _scene_cameras(cameras, scene, scene_ref)
        if len(jobs) + len(cameras) * len(lights) * len(combos) > MAX_JOBS:
            # "all" counted as one camera in _check_job_count, before the scenes were loaded
            raise SpecError(f"with {scene_ref!r}'s {len(cameras)} camera(s) the spec expands "
                            f"past {MAX_JOBS:,} jobs; a batch holds at most that: split it "
                            "into several specs, each with its own --out")
        if {"scene": True} in cameras and len(scene.cameras) > 1:
            from ..core.messages import command_note
            from ..scenes.cameras import label

            # once per scene of the spec: the batch renders the first, the others are there
            # (the command says it; expand_jobs called from Python does not, as render())
            command_note(f"{scene_ref}: scene has {len(scene.cameras)} cameras; \"scene\" uses "
                 f"{label(scene.cameras[0], 0)}: a cameras entry NAME, INDEX or \"all\" "
                 "picks others")
        wants_own = [light for light in lights if light == {"scene": True}] + [
            m for light in lights for m in light.get("group", ()) if m == {"scene": True}]
        if wants_own and scene.light is None:
            raise SpecError(f"scene {scene_ref!r} has no light of its own: give 'lights' "
                            "explicitly or through the spot/point/sun samplers")
        # the id is a folder's name: a label as long as a file name left no room for the
        # rest (255 bytes; "internal error: OSError: [Errno 36] File name too long"), so a
        # long one is cut to what the longest id of this scene leaves (labels are ASCII)
        widest = len(f"{_job_count(spec):0{digits}d}__c{len(cameras)}_l{len(lights)}"
                     f"_s{len(combos)}")
        label = scene_label(scene_ref)[:io.MAX_NAME_BYTES - widest]
        digest = scene_digest(scene_ref, spec.base_dir)
        for (ci, camera), (li, light), si in itertools.product(
                enumerate(cameras), enumerate(lights), range(len(combos))):
            index = len(jobs)
            jobs.append(Job(index=index, id=f"{index:0{digits}d}_{label}_c{ci}_l{li}_s{si}",
                            scene=scene_ref, seed=spec.seed, camera=camera, light=light,
                            settings=settings[si],
                            outputs=list(spec.outputs), scene_sha256=digest))
    return jobs


def _scene_cameras(cameras: list, scene, scene_ref: str) -> list:
    """The CameraPick entries of `cameras` as job camera dicts {"scene": true, "index": I,
    "name": N} of this scene's cameras ("all": one per camera), the others as they are; an
    unknown name or index is a SpecError listing the scene's cameras."""
    from ..errors import SettingsError
    from ..scenes.cameras import find_camera

    out = []
    for camera in cameras:
        if not isinstance(camera, CameraPick):
            out.append(camera)
            continue
        if camera.every:
            if not scene.cameras:
                raise SpecError(f"cameras: \"all\": scene {scene_ref!r} has no camera of its "
                                "own: give 'cameras' explicitly or through the orbit sampler")
            indices = range(len(scene.cameras))
        else:
            try:
                indices = [find_camera(scene, camera.choice, "camera")]
            except SettingsError as e:
                raise SpecError(f"cameras: {e}{'' if camera.keyed else _keyword_hint(camera.choice, str(e))}") from None
        out += [{"scene": True, "index": k, "name": scene.cameras[k].name} for k in indices]
    return out


def _keyword_hint(choice, message: str) -> str:
    """"; did you mean "scene" ..." for a name that is a slip of "scene" or "all" (before
    camera14 a text entry other than "scene" was refused as one; now it is a camera's name, and
    "Scene" was only "none is named 'Scene'"), unless the message names a near camera."""
    import difflib

    if not isinstance(choice, str) or "did you mean" in message:
        return ""
    meant = {"scene": "the scene's first camera", "all": "every camera of the scene"}
    near = next(iter(difflib.get_close_matches(choice.lower(), list(meant), n=1, cutoff=0.6)),
                None)
    return f"; did you mean \"{near}\" ({meant[near]})?" if near else ""


def _realise(entries, seed, scene_index, stream, bounds) -> list[dict]:
    """Explicit entries as they are; each sampler entry expanded into its `count` draws, draw j
    of entry e from the generator of (seed, scene index, stream, e, j) alone."""
    out = []
    for e, entry in enumerate(entries):
        if entry == "scene":
            out.append({"scene": True})
        elif isinstance(entry, CameraPick):  # this scene's cameras: _scene_cameras
            out.append(entry)
        elif isinstance(entry, samplers.Sampler):
            for j in range(entry.count):
                rng = np.random.default_rng([seed, scene_index, stream, e, j])
                out.append(entry.draw(rng, bounds))
        elif isinstance(entry, LightGroup):
            # member m's draw j from (…, e, m, j): a group's draws differ from those of a
            # sampler entry beside it, and do not move when another member changes
            group = []
            for m, member in enumerate(entry.members):
                if isinstance(member, samplers.Sampler):
                    group += [member.draw(np.random.default_rng([seed, scene_index, stream, e,
                                                                 m, j]), bounds)
                              for j in range(member.count)]
                else:
                    group.append({"scene": True} if member == "scene" else member)
            out.append({"group": group})
        else:
            out.append(entry)
    return out
