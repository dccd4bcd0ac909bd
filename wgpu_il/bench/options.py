"""`wgpu-il bench` options: size, list and count parsing, `--set` values typed by the
RenderSettings field, scene specs (`atrium@100k`), and BenchOptions (the swept configurations)."""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import re

from .. import settings as settings_module
from ..core.arguments import MAX_FRAMES_IN_FLIGHT
from ..errors import SettingsError
from ..settings import RenderSettings

DEFAULT_SIZES = "640x512,1280x1024,1920x1080"
DEFAULT_FRAMES = 20
#: pipelined frames per configuration (`--pipelined`): the wall-clock ("real") FPS is measured
#: over at least this many frames in flight, first submit to last frame done
DEFAULT_PIPELINED = 300
#: frames in flight of the pipelined measurement (`--depth`): 3 keeps a GPU fed even when the
#: device's poll thread resolves a frame's read-back one submission late
DEFAULT_DEPTH = 3
DEFAULT_WARMUP = 3
DEFAULTS = RenderSettings()

def parse_sizes(text: str, option: str = "--sizes") -> list[tuple[int, int]]:
    """WIDTHxHEIGHT items of `option` (compare-shadows' is --size: the message named --sizes)."""
    sizes = []
    for item in split_items(text, option):
        m = re.fullmatch(r"(\d+)[x×X](\d+)", item)
        if not m:
            raise SettingsError(f"{option}: {item!r} is not WIDTHxHEIGHT (e.g. 1280x1024)")
        if int(m[1]) < 1 or int(m[2]) < 1:  # a size, of no pixels
            raise SettingsError(f"{option}: {item!r}: width and height must be at least 1")
        sizes.append((int(m[1]), int(m[2])))
    return once(sizes)


def parse_ints(text: str, option: str) -> list[int]:
    try:
        return once(int(v) for v in split_items(text, option))
    except ValueError:
        raise SettingsError(f"{option}: expected comma-separated integers, got {text!r}") from None


def parse_floats(text: str, option: str) -> list[float]:
    try:
        return once(float(v) for v in split_items(text, option))
    except ValueError:
        raise SettingsError(f"{option}: expected comma-separated numbers, got {text!r}") from None


def parse_shadows(text: str, modes=None) -> list[str]:
    """Shadow modes from `off,grid,...`, `all` or `on`, checked against `modes` (default: the
    `shadows` setting's choices, RenderSettings' field metadata)."""
    modes = tuple(settings_module.choices("shadows") if modes is None else modes)
    out: list[str] = []
    for item in split_items(text, "--shadows"):
        if item == "all":
            chosen = list(modes)
        elif item == "on":
            chosen = [m for m in modes if m != "off"]
            if not chosen:
                raise SettingsError("--shadows on: this build has no indirect-shadow mode yet "
                                    f"(modes: {list(modes)})")
        elif item in modes:
            chosen = [item]
        else:
            raise SettingsError(f"--shadows: unknown mode {item!r}; this build has {list(modes)} "
                                "(or 'all', 'on')")
        out += [m for m in chosen if m not in out]
    return out


#: the settings the bench sweeps with options of their own, which --set refuses
OWN_OPTIONS = {"width": "--sizes", "height": "--sizes", "kernel": "--kernel",
               "shadows": "--shadows", "rsm_size": "--rsm-size", "il": "--il",
               "il_scale": "--il-scale"}


def parse_set(items: list[str]) -> dict[str, list]:
    """`--set NAME=V1,V2`: sweep any RenderSettings field, values typed by the field's
    annotation (int, float, bool, str; `none` for optional fields; tuples as A+B+C). A
    repeated NAME sweeps the values of all its --set options, each value once."""
    fields = {f.name: f for f in dataclasses.fields(RenderSettings)}
    out: dict[str, list] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values:
            raise SettingsError(f"--set {item!r}: expected NAME=V1[,V2...]")
        if name not in fields:
            # the known ones are those --set takes (they listed kernel, il, width ..., which
            # --set refuses for their own options), with the near one, as a setting's typo
            # says elsewhere
            known = sorted(set(fields) - set(OWN_OPTIONS))
            near = difflib.get_close_matches(name, list(fields), n=1, cutoff=0.7)
            hint = ("" if not near else f" (did you mean {OWN_OPTIONS[near[0]]}?)"
                    if near[0] in OWN_OPTIONS else f" (did you mean {near[0]!r}?)")
            raise SettingsError(f"--set: unknown setting {name!r}{hint}; known: {known}")
        if name in OWN_OPTIONS:
            raise SettingsError(f"--set {name}: use its own option, {OWN_OPTIONS[name]}")
        annotation = fields[name].type
        if not isinstance(annotation, str):
            annotation = getattr(annotation, "__name__", str(annotation))
        # a repeated --set NAME adds its values to the sweep (it replaced the earlier ones,
        # while the results' "command" listed both)
        swept = out.setdefault(name, [])
        for text in split_items(values, f"--set {name}"):
            value = parse_value(text, annotation, name)
            if value not in swept:
                swept.append(value)
    return out


def parse_value(text: str, annotation: str, name: str):
    """`text` as a value of a field annotated `annotation` (e.g. "int | None")."""
    kinds = [k.strip() for k in re.sub(r"\[.*\]", "", annotation).split("|")]
    if "None" in kinds and text.lower() == "none":
        return None
    try:
        if "bool" in kinds:
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
        if "int" in kinds:
            return int(text)
        if "float" in kinds:
            return float(text)
        if "tuple" in kinds or "list" in kinds:
            return tuple(t for t in text.split("+") if t)
        return text
    except ValueError:
        raise SettingsError(f"--set {name}: {text!r} is not a valid {annotation}") from None


def parse_count(text: str) -> float:
    """'100k', '1M', '2.5m', '100000' → a number."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([kKmM]?)\s*", text)
    if not m:
        raise SettingsError(f"{text!r} is not a count (e.g. 10k, 100k, 1M)")
    return float(m[1]) * {"": 1, "k": 1e3, "m": 1e6}[m[2].lower()]


def once(values) -> list:
    """`values` in order, each once, as --shadows and --set take theirs: `--sizes 64x64,64x64`
    (or `--kernel 9,9`, `--il hybrid,hybrid`) measured one configuration twice, its rows
    repeated in the results."""
    return list(dict.fromkeys(values))


def split_items(text: str, option: str) -> list[str]:
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise SettingsError(f"{option}: no values given")
    return items


def resolve_scene_spec(spec: str) -> str:
    """`atrium@100k` → `atrium:N` with N from `atrium_for_triangles`; other specs unchanged."""
    name, sep, target = spec.partition("@")
    if not sep:
        return spec
    if name != "atrium":
        raise SettingsError(f"scene {spec!r}: a triangle target (@N) applies only to the atrium")
    from ..scenes.atrium import atrium_for_triangles

    return f"atrium:{atrium_for_triangles(parse_count(target))}"


@dataclasses.dataclass
class BenchOptions:
    scenes: list[str] = dataclasses.field(default_factory=lambda: ["cornell"])
    sizes: list[tuple[int, int]] = dataclasses.field(default_factory=lambda: parse_sizes(DEFAULT_SIZES))
    kernels: list[int] = dataclasses.field(default_factory=lambda: [DEFAULTS.kernel])
    shadows: list[str] = dataclasses.field(default_factory=lambda: ["off"])
    rsm_sizes: list[int] = dataclasses.field(default_factory=lambda: [DEFAULTS.rsm_size])
    il: list[str] = dataclasses.field(default_factory=lambda: [DEFAULTS.il])
    il_scales: list[float] = dataclasses.field(default_factory=lambda: [DEFAULTS.il_scale])
    extra: dict[str, list] = dataclasses.field(default_factory=dict)
    frames: int = DEFAULT_FRAMES
    warmup: int = DEFAULT_WARMUP
    #: frames with `depth` in flight after the timed ones (0: none): the wall-clock FPS
    pipelined: int = DEFAULT_PIPELINED
    depth: int = DEFAULT_DEPTH

    def validate(self):
        if not self.scenes:
            raise SettingsError("bench: no scene given")
        if not isinstance(self.frames, int) or self.frames < 1:
            raise SettingsError(f"--frames must be an integer ≥ 1, got {self.frames!r}")
        if not isinstance(self.pipelined, int) or self.pipelined < 0:
            raise SettingsError(f"--pipelined must be an integer ≥ 0, got {self.pipelined!r}")
        if not isinstance(self.depth, int) or not 1 <= self.depth <= MAX_FRAMES_IN_FLIGHT:
            raise SettingsError(f"--depth must be an integer in 1…{MAX_FRAMES_IN_FLIGHT}, got "
                                f"{self.depth!r}")
        if not isinstance(self.warmup, int) or self.warmup < 0:
            raise SettingsError(f"--warmup must be an integer ≥ 0, got {self.warmup!r}")
        for name in ("sizes", "kernels", "shadows", "rsm_sizes", "il", "il_scales"):
            if not getattr(self, name):
                raise SettingsError(f"bench: {name} is empty")

    def configurations(self) -> list[tuple[str, dict]]:
        """(scene spec, RenderSettings keyword arguments) for every swept combination, each
        validated by building its RenderSettings (SettingsError on the first invalid one)."""
        self.validate()
        extra_names = list(self.extra)
        configs = []
        for scene, (w, h), k, sh, rsm, il, scale, *extra in itertools.product(
                self.scenes, self.sizes, self.kernels, self.shadows, self.rsm_sizes, self.il,
                self.il_scales, *(self.extra[n] for n in extra_names)):
            kw = dict(width=w, height=h, kernel=k, shadows=sh, rsm_size=rsm, il=il, il_scale=scale,
                      **dict(zip(extra_names, extra)))
            try:
                RenderSettings(**kw)
            except SettingsError as e:
                raise SettingsError(f"bench configuration {scene} {w}x{h} K={k} shadows={sh} "
                                    f"rsm={rsm}: {e}") from None
            configs.append((scene, kw))
        return configs
