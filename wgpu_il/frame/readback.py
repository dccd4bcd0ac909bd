"""Read-back naming: the names of the textures a frame can read back (Frame.buffers' keys: the
non-scratch outputs of the passes it records), which of them a request reads, and the image
split off from them. Renderer.render and the pipelined FrameLoop read back through the same
names, and Renderer.buffer_names lists them from the same passes (Renderer.readable_passes),
so a name is listed exactly when it can be read."""

from __future__ import annotations

import dataclasses
import difflib

from ..errors import SceneError

#: the frame's image itself (Frame.color, Frame.image), read back unless read_image=False
IMAGE = ("hdr", "display")
IMAGE_NOT_READ = ("buffers 'hdr' and 'display' are the image itself: render(read_image=False) "
                  "does not read them back")
#: what the pipelined loop says of a structure's debug view asked for by name
DEBUG_IN_FRAMES = "is read from the structure after the frame: use render(), not the pipelined frames()"


#: The settings that make the buffers a frame records only for some settings, for a request of
#: one the frame lacks (it said "unknown buffer(s) ['il.lowres']" of --il off's frame, as of a
#: typo); first match of the name or its prefix. tests/test_buffer_names.py renders with each.
MADE_WITH = (
    (("il.far_lowres", "il.near_upsampled", "vplfar."), "il='hybrid' (--il hybrid)"),
    (("vpl.",), "il='hybrid', 'kernel' or 'naive4' with vpl_level >= 1"),
    (("il.temporal",), "temporal > 0 (--temporal ALPHA) with indirect light on"),
    (("il.",), "indirect light on: il='hybrid', 'kernel', 'naive4' or 'full' (--il)"),
    (("shadow.",), "indirect light and indirect shadows on: shadows other than 'off' (--shadows auto)"),
    (("bounce2.",), "bounces=2 (--bounces 2) with indirect light on"),
    (("emissive.",), "a scene whose materials emit (e.g. cornell_lamp) and indirect shadows on"),
    (("grid.occupancy",), "shadows='grid' (--shadows grid) with indirect light on"),
    (("lightmap.occupancy",), "shadows='lightmap' (--shadows lightmap) with indirect light on"),
    (("shadow_map.depth",), "a shadow-mapped direct light: direct_shadows='map' (--direct-shadows map)"),
)


def missing_buffer_text(name: str, here=()) -> str:
    """Why a frame has no buffer `name`, naming the fix: the settings that make it, or, for a
    name no frame has, the near one: among `here` (the names this frame or these settings can
    have) first, so that a typo is not sent to a name it then lacks too."""
    known = known_buffer_names()
    if name in known:
        needs = next((text for prefixes, text in MADE_WITH if name.startswith(prefixes)), None)
        return (f"buffer {name!r} is not produced with these settings"
                + (f": it needs {needs}" if needs else ""))
    near = (difflib.get_close_matches(name, sorted(here), n=1)
            or difflib.get_close_matches(name, sorted(known), n=1))
    return f"unknown buffer {name!r}" + (f" (did you mean {near[0]!r}?)" if near else "")


def _classes(package_only: bool) -> tuple[list, list]:
    """(render pass classes, shadow structure classes) defined so far, every module of passes/
    imported first; `package_only`: those of wgpu_il itself."""
    import importlib
    import pkgutil

    from .. import passes
    from ..passes import structures
    from ..passes.base import Pass
    from ..passes.structures.base import ShadowStructure

    for package in (passes, structures):
        for module in pkgutil.iter_modules(package.__path__, package.__name__ + "."):
            importlib.import_module(module.name)
    importlib.import_module("wgpu_il.lights.emissive")  # the emissive view's passes live there

    def subclasses(cls):
        for sub in cls.__subclasses__():
            if not package_only or sub.__module__.startswith("wgpu_il."):
                yield sub
            yield from subclasses(sub)

    return list(subclasses(Pass)), list(subclasses(ShadowStructure))


def known_buffer_names(package_only: bool = False) -> set[str]:
    """Every buffer name some frame can read back: the outputs of each render pass class
    (passes/, and any defined by a loaded plugin or registered structure) that are not
    scratch, and each shadow structure's debug view. Which of them a job's frame has depends
    on its settings, scene and light (Renderer.buffer_names; a job asking for one its frame
    lacks fails alone). `package_only`: every texture name wgpu_il's own passes may hold, their
    scratch ones too (the names a pass added by frame.pass_list.register_pass must not take)."""
    from ..passes.base import Output as PassOutput

    pass_classes, structure_classes = _classes(package_only)
    names = set()
    for cls in pass_classes:
        outputs = getattr(cls, "outputs", ())
        if isinstance(outputs, (tuple, list)):
            names |= {o.name for o in outputs if isinstance(o, PassOutput)
                      and (package_only or not o.scratch)}
    names |= {cls.debug_buffer for cls in structure_classes
              if isinstance(getattr(cls, "debug_buffer", None), str)}
    return names


#: the 8-bit buffers (rgba8unorm): `display`, the tonemapped sRGB-encoded image. No EXR holds
#: them (output.files.save refuses; the CLI and the batch spec before rendering): an EXR is read as linear
EIGHT_BIT = ("display",)
#: the 3D buffers (the grids' N×N×N debug views, passes/structures grid.py and occupancy.py),
#: known by name: their shape cannot tell them from an image when N ≤ 4 (a 4×4×4 grid is
#: also "4×4, 4 channels"), which an EXR then held as an image and a PNG drew as one. A 2D
#: EXR image cannot hold them (the CLI and the batch spec refuse NAME as .exr before
#: anything renders); a PNG of one is a mosaic of its slices (output.views.picture)
VOLUME_BUFFERS = ("grid.occupancy",)


def package_pass_names() -> set[str]:
    """The names of wgpu_il's own passes (each times its pass: Frame.timings keys), those the
    frame list leaves out too (the light sum's, the emissive view's, the G-buffer's unpack)."""
    return {n for n in (getattr(cls, "name", "") for cls in _classes(True)[0])
            if isinstance(n, str) and n}


def texture_names(passes) -> list[str]:
    """The readable textures `passes` write, once each, in frame order (scratch ones are
    internal: they hold nothing meaningful once the frame is done)."""
    return list(dict.fromkeys(o.name for p in passes for o in p.outputs if not o.scratch))


def readback_names(passes, buffers, read_image: bool = True, possible=None) -> list[str]:
    """The textures a frame of `passes` reads back for `buffers` ("all" or a list of names)
    and, with `read_image`, the image. `possible`: possible_names of the frame's settings, when
    known: a name another frame could have is not called unknown (nor a typo of another)."""
    produced = texture_names(passes)
    image = list(IMAGE)
    if buffers == "all":
        wanted = [n for n in produced if read_image or n not in image]
    else:
        wanted = list(buffers)
        unknown = [n for n in wanted if n not in produced]
        elsewhere = [n for n in unknown if possible is not None and n in possible[0]]
        if elsewhere:
            raise SceneError(f"buffer(s) {elsewhere} are not in this frame, which its lights and "
                             "scene decide (whether it emits, the light budget: max_il_lights, "
                             f"max_shadowed_lights; shadows='auto''s pick); it has {produced}")
        if unknown:
            raise SceneError(f"{'; '.join(missing_buffer_text(n, produced) for n in unknown)}; "
                             f"this frame has {produced}")
        if not read_image and any(n in image for n in wanted):
            raise SceneError(IMAGE_NOT_READ)
    return list(dict.fromkeys(wanted + (image if read_image else [])))


def split_image(data: dict, buffers) -> tuple:
    """(hdr, display) taken out of the read-back `data`, each left in it (as Frame.buffers)
    only when `buffers` asked for it; None where the image was not read."""
    hdr, display = data.pop("hdr", None), data.pop("display", None)
    for name, value in zip(IMAGE, (hdr, display)):
        if value is not None and (buffers == "all" or name in buffers):
            data[name] = value
    return hdr, display


def possible_names(frame_passes, settings) -> tuple[list[str], list[str]]:
    """(every name a frame with `settings` can read back whatever its lights and scene, the
    structures' debug views among them): the union over the requests a sequence may make.
    `frame_passes`: the renderer's (class, enabled(settings)) pairs; their outputs are the
    classes' own (a light kind changes which instance records, never what it writes).
    The emissive view's passes are counted in: a frame has their textures when its scene emits
    and the budget traces the view (a request's lights or prepare() decide that). A `shadows`
    alias ("auto") may pick any structure, each with its own passes (the direct light's shadow
    map or trace) and debug view."""
    from ..lights.emissive import full_gather_settings, view_pass_classes
    from ..passes.base import shadows_on
    from ..passes.structures import STRUCTURES, is_alias, structure_class

    candidates = ([dataclasses.replace(settings, shadows=mode) for mode in STRUCTURES]
                  if is_alias(settings.shadows) else [settings])
    classes, debug = [], []
    for s in candidates:
        classes += [cls for cls, on in frame_passes if on(s)]
        if s.emissive_vpls > 0 and s.gather.gathers:
            classes += view_pass_classes(full_gather_settings(s))
        if shadows_on(s) and structure_class(s.shadows).debug_buffer:
            debug.append(structure_class(s.shadows).debug_buffer)
    return texture_names(classes), list(dict.fromkeys(debug))


def check_request(buffers, read_image: bool, possible: tuple, pipelined: bool) -> None:
    """`buffers` (buffer_request's: "all" or names) against `possible` (possible_names), at the
    call: an unknown name was reported only at the first frame, after its work (and, from
    frames(), after the frames before it). Each frame still checks its own names (readback_
    names: a name of the emissive view is there only when the frame's lights let it be)."""
    if buffers == "all":
        return
    names, debug = possible
    for name in buffers:
        if pipelined and name in debug:
            raise SceneError(f"buffer {name!r} {DEBUG_IN_FRAMES}")
    unknown = [n for n in buffers if n not in names and n not in debug]
    if unknown:
        known = names + (debug if not pipelined else [])
        raise SceneError(f"{'; '.join(missing_buffer_text(n, known) for n in unknown)}; a frame "
                         f"of these settings can have {known} (Renderer.buffer_names(scene) lists "
                         "a scene's)")
    if not read_image and any(n in IMAGE for n in buffers):
        raise SceneError(IMAGE_NOT_READ)
