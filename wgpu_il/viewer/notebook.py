"""The viewer inside Jupyter, through rendercanvas's Jupyter canvas (`rendercanvas.jupyter`, which
needs jupyter_rfb: `pip install 'wgpu_il[notebook]'`).

    from wgpu_il.viewer import Viewer
    viewer = Viewer.show_in_notebook("cornell", 480, 360)
    viewer            # the last expression of a cell: shows the live canvas widget

The widget is a jupyter_rfb RemoteFrameBuffer: the kernel renders, and each frame travels to the
browser as a JPEG/PNG; mouse and keyboard events come back as the same rendercanvas event dicts a
glfw window sends, so every control of `wgpu-il view` works. The kernel's asyncio loop drives the
draws (rendercanvas.jupyter's loop), so nothing here blocks the notebook.
"""

from __future__ import annotations

from ..errors import WgpuIlError

NOTEBOOK_EXTRA = "pip install 'wgpu_il[notebook]' (or pip install jupyter_rfb)"


def jupyter_canvas_class():
    """rendercanvas's Jupyter canvas class, or a one-line WgpuIlError naming what to install."""
    try:
        from rendercanvas.jupyter import RenderCanvas
    except ImportError as e:
        raise WgpuIlError(f"the notebook viewer needs jupyter_rfb ({e}): {NOTEBOOK_EXTRA}") from None
    return RenderCanvas


def notebook_canvas(title: str, width: int, height: int, canvas_class=None):
    """A new canvas of `width`×`height` logical pixels for Viewer.show_in_notebook: rendercanvas's
    Jupyter canvas unless `canvas_class` replaces it (tests pass the offscreen canvas; any
    rendercanvas canvas class works). 30 FPS at most: each frame is encoded and sent to the
    browser, which a faster rate would only queue up."""
    canvas_class = canvas_class or jupyter_canvas_class()
    return canvas_class(size=(width, height), title=title, update_mode="continuous", max_fps=30)
