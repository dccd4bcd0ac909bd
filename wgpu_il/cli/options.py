"""Command-line options generated from RenderSettings' field metadata (wgpu_il/settings.py):
each setting with a `flag` becomes one option, with its help, choices, metavar and type, so a
new setting reaches `render`, `view` and `animate` by being declared once."""

from __future__ import annotations

import argparse
import dataclasses

from .. import settings as settings_module
from ..scenes.specs import light_spec_forms

#: --camera's help (the rule that keeps the two forms apart: scenes/cameras.py)
CAMERA_HELP = ("camera at E looking at T (overrides the scene's), or one of the scene's cameras "
               "by NAME or INDEX (0: the first; a text with ':' is E:T, so a name with ':' or "
               "of digits is given as name:NAME)")

#: settings that are not keyword arguments of Renderer(width, height, **settings)
SIZE_SETTINGS = ("width", "height")


def builtin_scene_names() -> str:
    """The built-in scenes for a SCENE argument's help: "atrium (atrium:N: detail N), cornell,
    ..." (the help once listed two of five)."""
    from ..scenes.builtins import BUILTIN_SCENES, PARAMETRIC_SCENES

    return ", ".join(f"{n} ({n}:N: detail N)" if n in PARAMETRIC_SCENES else n
                     for n in sorted(BUILTIN_SCENES))


def output_path(text: str) -> str:
    """The `type` of an output option: an empty path is a usage error. `-o ""` (typically an
    unset shell variable) otherwise fell back to the default name, SCENE.png in the current
    folder, replacing a file of that name."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path (an unset shell variable?): name the "
                                         "file or folder to write")
    return text


def _value_type(f: dataclasses.Field):
    """The text → value conversion of field `f`: its `parse`, or int/float/str from its
    default or (for optional fields) its annotation."""
    if f.metadata.get("parse"):
        return f.metadata["parse"]
    if f.default is not None and not isinstance(f.default, bool):
        return type(f.default)
    annotation = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    for kind in (int, float):
        if kind.__name__ in annotation:
            return kind
    return str


def _choices(f: dataclasses.Field):
    allowed = f.metadata.get("choices")
    return tuple(allowed()) if callable(allowed) else allowed


def command_line_settings() -> list[dataclasses.Field]:
    """The RenderSettings fields that are command-line options (those with a `flag`)."""
    return [f for f in settings_module.fields() if f.metadata.get("flag")]


def add_render_options(parser: argparse.ArgumentParser, exclude=()):
    """One option per command-line setting (its flag, help, choices, metavar; the dataclass
    default), stored under the field's name, plus --camera and --light."""
    for f in command_line_settings():
        if f.name in exclude:
            continue
        meta = f.metadata
        if isinstance(f.default, bool):  # a switch: --flag / --no-flag
            parser.add_argument(meta["flag"], dest=f.name, default=f.default,
                                action=argparse.BooleanOptionalAction, help=meta.get("help"))
            continue
        parser.add_argument(meta["flag"], dest=f.name, type=_value_type(f), default=f.default,
                            choices=_choices(f), metavar=meta.get("metavar"),
                            help=meta.get("help"))
    parser.add_argument("--camera", metavar="EX,EY,EZ:TX,TY,TZ[:YFOV_DEG]|NAME|INDEX",
                        help=CAMERA_HELP)
    add_light_options(parser)


def add_light_options(parser: argparse.ArgumentParser):
    """--light (repeatable: several lights) and --lights (which of the scene's to render)."""
    parser.add_argument("--light", metavar="SPEC", action="append",
                        help=f"{light_spec_forms()} (RANGE: glTF's smooth cutoff in metres; "
                             "replaces the scene's lights, unless --lights is given too; "
                             "repeat it for several lights)")
    parser.add_argument("--lights", metavar="all|first|N", default=None,
                        help="which lights to render, of the --light ones followed by the "
                             "scene's: all, the first, or the first N (default: the --light "
                             "ones if any, else all of the scene's); each has its own shadow "
                             "map, RSM, indirect light and indirect shadows")


def settings_from_args(args) -> dict:
    """The Renderer keyword arguments the parsed options give (every command-line setting but
    width and height, which Renderer takes as its first two arguments)."""
    return {f.name: getattr(args, f.name) for f in command_line_settings()
            if f.name not in SIZE_SETTINGS and hasattr(args, f.name)}
