"""The viewer's HUD: its text lines, the imgui panel (a control for every setting, read from
RenderSettings' fields and their metadata), and text drawn into the image with Pillow."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .controls import CONE_RANGE, key_help
from .presentation import Presenter, fit_rect
from .state import GRID_SETTING, RSM_SIZES, UNSHOWN_SETTINGS, grid_value, setting_choices, shadows_traced


def hud_lines(viewer, timings: bool = True) -> list[str]:
    """The HUD's text: frame rate and GPU time, scene, view, settings, light, camera, timings."""
    s = viewer.renderer.settings
    f = viewer.last_frame
    # real FPS: frames presented per wall second (what the screen shows), beside the GPU time
    # of a frame (what the GPU alone would allow)
    real = viewer.real_fps() if hasattr(viewer, "real_fps") else viewer.fps
    lines = [f"{real:5.1f} FPS" + (f"   CPU {f.cpu_ms:.1f} ms" if f else "")]
    if f and f.timings.get("frame") is not None:
        lines[0] += f"   GPU {f.timings['frame']:.2f} ms"
    if f and f.stats.get("overflowed"):
        lines[0] += "   (shadow structure grown: this frame incomplete)"
    lines.append(viewer.gpu.name)
    cw, ch = viewer.canvas.get_physical_size() if viewer.canvas is not None else viewer.size
    lines.append(f"{viewer.scene.name}: {viewer.scene.triangle_count} triangles, "
                 f"{s.width}x{s.height} of {cw}x{ch}")
    view = viewer.effective_view()
    # the view of the frame shown: with frames in flight the frames after a switch of view
    # were rendered before it, and the line named the new view over the old one's picture
    shown = getattr(viewer, "last_view", None) or view
    if shown != view:
        lines.append(f"view: {view_label(viewer, shown)} (next: {view_label(viewer, view)})")
    else:
        lines.append(f"view: {view_label(viewer, view)}"
                     + ("" if view == viewer.view else f" ({viewer.view} not produced)"))
    il = f"{s.il} K={s.kernel} L={s.vpl_map_level} scale {s.il_scale:g}" if s.gather.gathers else "off"
    lines.append(f"IL {il}")
    n = grid_value(viewer.renderer)
    # the grid N of a structure built on a grid (its setup has one: grid, occupancy)
    structure = viewer.renderer.structure
    gridded = getattr(getattr(structure, "setup", None), "n", None) is not None
    shadows = s.shadows + (f", grid {n}^3" if n is not None and gridded else "")
    if s.shadows != "off" and not shadows_traced(viewer.renderer):
        shadows += " (needs IL)"
    if f is not None and "segments_traced" in f.stats:
        shadows += f", {f.stats['segments_traced'] / 1e6:.2f} M segments"
    lines.append(f"indirect shadows {shadows}")
    lines.append(f"exposure {s.exposure:+.1f} EV, {s.tonemap}, RSM {s.rsm_size}")
    light = viewer.light_ctl
    cone = f", cone {math.degrees(light.outer):.1f} deg" if light.is_spot else ""
    lights = getattr(viewer, "lights", None)
    selected = lights.describe() if lights is not None else "light"
    lines.append(f"{selected}: {light.intensity:.3g} {light.unit}{cone}")
    chosen = viewer.camera_label() if hasattr(viewer, "camera_label") else ""
    lines.append(f"camera{' ' + chosen if chosen else ''}: "
                 + ("fly (WASD)" if viewer.camera_ctl.fly else "orbit"))
    playback = getattr(viewer, "playback", None)
    if playback is not None and playback.active:  # the time of the frame shown
        lines.append(playback.describe(getattr(viewer, "shown_time", None)))
    if timings and f is not None:
        lines += [f"  {name:<12}{ms:7.3f} ms" for name, ms in f.timings.items() if name != "frame"]
    if viewer.status:
        lines.append(viewer.status)
    return lines

def view_label(viewer, view: str) -> str:
    """A view as the HUD names it: a light's debug view says which light (and a point light's
    faces), the others are the buffer's name."""
    from .light_views import FACE_NAMES, light_label, parse_light_view

    parsed = parse_light_view(view)
    if parsed is None:
        return view
    index, channel = parsed
    home = viewer.lights.controllers[index].home
    faces = f", faces {' '.join(FACE_NAMES[0::2])} over {' '.join(FACE_NAMES[1::2])}" \
        if not hasattr(home, "direction") else ""
    return f"light {light_label(home, index)}: {channel}{faces}"


def imgui_panel(viewer):
    """The imgui panel: stats, a control for every setting, light, camera, keys."""
    from imgui_bundle import imgui

    if not viewer.hud_visible:
        return
    w, h = viewer.logical_size
    imgui.set_next_window_pos((8, 8), imgui.Cond_.first_use_ever)
    imgui.set_next_window_size((min(290, max(0.45 * w, 160)), min(640, max(h - 16, 80))),
                               imgui.Cond_.first_use_ever)
    imgui.set_next_window_bg_alpha(0.65)
    expanded, _ = imgui.begin("wgpu_il viewer (h hides)")
    try:
        if expanded:
            _panel_body(viewer, imgui)
    finally:
        imgui.end()

def _panel_body(viewer, imgui):
    for line in hud_lines(viewer, timings=False)[:4]:
        imgui.text(line)
    f = viewer.last_frame
    if f is not None and f.timings and imgui.collapsing_header(
            "GPU time per pass", imgui.TreeNodeFlags_.default_open):
        for name, ms in f.timings.items():
            imgui.text(f"{name:<12}{ms:8.3f} ms")
    if f is not None and "vpl_evaluations" in f.stats:
        imgui.text(f"{f.stats['vpl_evaluations'] / 1e6:.2f} M VPL evaluations")

    imgui.separator_text("View")
    views = viewer.available_views()
    current = views.index(viewer.view) if viewer.view in views else 0
    changed, i = imgui.combo("buffer", current, views)
    if changed:
        viewer.set_view(views[i])
    scales = (1.0, 0.5, 0.25)
    i = min(range(len(scales)), key=lambda k: abs(scales[k] - viewer.render_scale))
    changed, i = imgui.combo("render scale", i, [f"{v:g}" for v in scales])
    if changed:
        viewer.render_scale = scales[i]

    if imgui.collapsing_header("Render settings", imgui.TreeNodeFlags_.default_open):
        _panel_settings(viewer, imgui)

    imgui.separator_text("Lights")
    from .light_views import light_label

    lights = viewer.lights
    labels = [light_label(c.home, i) for i, c in enumerate(lights.controllers)]
    changed, i = imgui.combo("selected", lights.selected, labels)
    if changed:
        viewer.select_light_number(i + 1)
    for i, label in enumerate(labels):
        changed, _ = imgui.checkbox(f"{label}##on{i}", lights.enabled[i])
        if changed:
            viewer.toggle_light(i)
    light_views = viewer.available_light_views()
    current = light_views.index(viewer.view) if viewer.view in light_views else 0
    changed, i = imgui.combo("light view", current, light_views)
    if changed:
        viewer.show_light_view(light_views[i])
    light = viewer.light_ctl
    changed, v = imgui.slider_float("intensity", light.intensity, light.home.intensity / 64,
                                    light.home.intensity * 64, "%.3g",
                                    imgui.SliderFlags_.logarithmic)
    if changed and v > 0:
        light.scale_intensity(v / light.intensity)
    if light.is_spot:
        changed, v = imgui.slider_angle("outer cone", light.outer, math.degrees(CONE_RANGE[0]),
                                        math.degrees(CONE_RANGE[1]))
        if changed:
            light.set_cone(v)
    if imgui.button("reset light"):
        viewer.reset_light()

    playback = viewer.playback
    if playback.active:
        imgui.separator_text("Animation")
        imgui.text(playback.label)
        changed, _ = imgui.checkbox("play", playback.playing)
        if changed:
            viewer.toggle_play()
        # the time of the frame on screen, as the HUD line's: read back with frames in flight,
        # the picture is a draw behind the clock, and the slider stood at the start while the
        # picture still showed the end of the loop
        shown = getattr(viewer, "shown_time", None)
        changed, t = imgui.slider_float("time (s)", playback.time if shown is None else shown,
                                        playback.begin, max(playback.end, playback.begin + 1e-3),
                                        "%.2f")
        if changed:
            playback.playing = False  # scrubbing holds the pose dragged to
            viewer.set_time(t)

    imgui.separator_text("Camera")
    if len(viewer.scene.cameras) > 1:
        imgui.text(f"scene camera {viewer.camera_label()}")
        imgui.same_line()
        if imgui.button("next camera (e)"):
            viewer.next_camera(1)
    changed, fly = imgui.checkbox("fly mode (WASD)", viewer.camera_ctl.fly)
    if changed:
        viewer.toggle_fly()
    imgui.same_line()
    if imgui.button("reset camera"):
        viewer.reset_camera()
    if imgui.button("screenshot (PNG + EXR)"):
        viewer.request_screenshot()
    if imgui.collapsing_header("Keys"):
        for keys, what in key_help():
            imgui.text(f"{keys:<12} {what}")
    if viewer.status:
        imgui.text_wrapped(viewer.status)

def _panel_settings(viewer, imgui):
    s = viewer.renderer.settings
    for field in dataclasses.fields(s):
        name = field.name
        if name in UNSHOWN_SETTINGS:
            continue
        value = getattr(s, name)
        choices = setting_choices(name)
        new = value
        if choices:
            if field.default is None:
                # None is a value too: the setting's own default (emissive_shadow_scale:
                # shadow_scale's resolution), not the first choice
                choices = (None, *choices)
            labels = ["default" if c is None else f"{c:g}" if isinstance(c, float) else str(c)
                      for c in choices]
            i = choices.index(value) if value in choices else 0
            changed, i = imgui.combo(name, i, labels)
            new = choices[i] if changed else value
        elif isinstance(value, bool):
            changed, new = imgui.checkbox(name, value)
        elif name == "rsm_size":
            i = RSM_SIZES.index(value) if value in RSM_SIZES else 0
            changed, i = imgui.combo(name, i, [str(v) for v in RSM_SIZES])
            new = RSM_SIZES[i] if changed else value
        elif name == "kernel":
            changed, v = imgui.slider_int(name, value, 1, max(3, s.vpl_size | 1))
            new = v | 1 if changed else value
        elif name == "exposure":
            changed, new = imgui.slider_float(name, value, -10.0, 10.0, "%+.1f EV")
        elif name == GRID_SETTING:
            shown = grid_value(viewer.renderer) or 32
            changed, v = imgui.slider_int(f"{name} (N)", shown, 4, 128)
            new = v if changed else value
        elif value is None:
            imgui.text_disabled(f"{name}: auto")
            continue
        elif isinstance(value, int):
            changed, new = imgui.input_int(name, value)
        elif isinstance(value, float):
            changed, new = imgui.drag_float(name, value, max(abs(value), 0.01) * 0.01)
        else:
            imgui.text_disabled(f"{name}: {value}")
            continue
        if new != value:
            viewer.set_setting(name, new)


def draw_text_hud(image: np.ndarray, lines: list[str], size=None) -> np.ndarray:
    """The HUD drawn with Pillow's default font into a copy of the image, first scaled (nearest,
    placed as the blit would place it) to `size` (w, h) so the text is at the canvas's
    resolution rather than the render's."""
    from PIL import Image, ImageDraw, ImageFont

    pil = Image.fromarray(np.ascontiguousarray(image[..., :3]), "RGB")
    if size is not None and tuple(size) != pil.size:
        x0, y0, w, h = fit_rect(pil.width, pil.height, *size)
        background = tuple(round(255 * c) for c in Presenter.BACKGROUND[:3])
        canvas = Image.new("RGB", tuple(size), background)
        canvas.paste(pil.resize((max(1, round(w)), max(1, round(h))), Image.NEAREST),
                     (round(x0), round(y0)))
        pil = canvas
    pil = pil.convert("RGBA")
    overlay = Image.new("RGBA", pil.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    font = ImageFont.load_default()
    pad, step = 4, 12
    width = max((draw.textlength(line, font=font) for line in lines), default=0)
    draw.rectangle([0, 0, width + 2 * pad, len(lines) * step + 2 * pad], fill=(0, 0, 0, 150))
    for i, line in enumerate(lines):
        draw.text((pad, pad + i * step), line, fill=(255, 255, 255, 255), font=font)
    return np.asarray(Image.alpha_composite(pil, overlay).convert("RGB"))
