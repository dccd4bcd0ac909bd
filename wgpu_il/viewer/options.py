"""The Viewer's own keyword options checked before anything is made (audit 11): size=(32,)
ended in an IndexError, size="ab" in int()'s ValueError, renderer="x" in "'str' object has no
attribute 'gpu'", screenshot_dir=123 in pathlib's TypeError, and frames_in_flight=0 was taken
as 1 without a word. Out of app.py, which is at its length cap."""

from __future__ import annotations

import numbers
import os
from pathlib import Path

from ..core.arguments import MAX_FRAMES_IN_FLIGHT
from ..errors import SettingsError, WgpuIlError


def _count(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 1


def check_viewer_options(size, renderer, screenshot_dir, frames_in_flight, canvas=None,
                         settings=()) -> tuple:
    """(size as two ints, screenshot_dir as a Path), or a WgpuIlError naming the option.

    `canvas` first: a scene given first, as Viewer(scene, camera="Top") (once the README's own
    example), was taken as the canvas and ended in "'Scene' object has no attribute
    'get_wgpu_context'". `settings` (the render settings among the keywords): width= and
    height= met the size the viewer passes Renderer(), in "Renderer.__init__() got multiple
    values for argument 'width'"."""
    from ..renderer import Renderer
    from ..scene import Scene

    if canvas is not None and not hasattr(canvas, "get_physical_size"):
        what = ("a Scene" if isinstance(canvas, Scene) else f"{canvas!r:.40}"
                if isinstance(canvas, (str, os.PathLike)) else type(canvas).__name__)
        raise WgpuIlError(f"Viewer's first argument is the canvas (a rendercanvas canvas, or None "
                          f"to run headless), got {what}: pass the scene after it, "
                          "Viewer(canvas, scene, ...), or as scene=")
    given = [name for name in ("width", "height") if name in settings]
    if given:
        raise WgpuIlError(f"Viewer takes its size as size=(width, height) (headless; a canvas "
                          f"has its own), not {' or '.join(n + '=' for n in given)}")
    if not (isinstance(size, (tuple, list)) and len(size) == 2 and all(map(_count, size))):
        raise WgpuIlError(f"size must be (width, height) in whole pixels ≥ 1, got {size!r}")
    if renderer is not None and not isinstance(renderer, Renderer):
        raise WgpuIlError(f"renderer must be a wgpu_il.Renderer (or None: a new one), got "
                          f"{type(renderer).__name__}")
    if not isinstance(screenshot_dir, (str, os.PathLike)):
        raise WgpuIlError(f"screenshot_dir must be a folder's path, got {screenshot_dir!r}")
    if frames_in_flight != "auto" and not (_count(frames_in_flight)
                                           and frames_in_flight <= MAX_FRAMES_IN_FLIGHT):
        raise WgpuIlError(f"frames_in_flight must be 'auto' or an integer in "
                          f"1..{MAX_FRAMES_IN_FLIGHT}, got {frames_in_flight!r}")
    return (int(size[0]), int(size[1])), Path(screenshot_dir)


def imgui_missing(hud: str) -> str | None:
    """Why the imgui HUD cannot be had (None: it can, or `hud` does not ask for it): imgui-bundle
    and wgpu's imgui renderer must import. One place for the CLI, which asks before the window
    opens (the Viewer found out only once its window was up: the window flashed, then the
    error), and for the Viewer's own "auto"/"imgui" choice."""
    if hud not in ("auto", "imgui"):
        return None
    try:
        import imgui_bundle  # noqa: F401
        from wgpu.utils.imgui import ImguiRenderer  # noqa: F401
    except ImportError as e:
        return str(e) or type(e).__name__
    return None


def check_imgui_hud(hud: str) -> None:
    """WgpuIlError naming the install when `hud` is "imgui" and imgui-bundle does not import."""
    why = imgui_missing(hud) if hud == "imgui" else None
    if why is not None:
        raise WgpuIlError(f"the imgui HUD needs imgui-bundle ({why}): pip install "
                          "'wgpu_il[view]', or use --hud text")


def default_render_scale(gpu) -> float:
    """The render resolution as a fraction of the window when none is asked for: 0.5 on a CPU
    adapter such as lavapipe (whose frames cost the host's cores), else 1."""
    return 0.5 if gpu.info.get("adapter_type") == "CPU" else 1.0


def check_window_size(width: int, height: int, render_scale: float | None, rsm_size: int,
                      shadow_map_size: int | None = None) -> None:
    """`wgpu-il view --width W --height H [--scale S]` before the window opens: S in (0, 4] (NaN
    was an internal error), the window's own W×H surface texture within the GPU's texture
    limit, and the frame at W·S×H·S within it and the memory budget. Else the window opened
    and every draw failed, a "Draw error" line again and again with no end, even with --frames."""
    from ..core.limits import check_render_memory
    from ..gpu.device import get_gpu

    if render_scale is not None and not 0 < render_scale <= 4:
        raise SettingsError(f"--scale must be in (0, 4] (a fraction of the window), got "
                            f"{render_scale}")
    gpu = get_gpu()
    try:
        gpu.check_texture_size(width, height, "window size")
    except WgpuIlError as e:
        raise type(e)(f"{e}: ask for a smaller --width/--height") from None
    scale = default_render_scale(gpu) if render_scale is None else render_scale
    w, h = max(1, round(width * scale)), max(1, round(height * scale))
    try:
        check_render_memory(w, h, rsm_size, shadow_map_size)
    except WgpuIlError as e:
        raise type(e)(f"{e} (the {width}×{height} window renders at --scale {scale:g}: "
                      f"{w}×{h}; --scale lowers it)") from None
