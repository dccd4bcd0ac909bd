"""The interactive viewer (`wgpu-il view`): app.py (`Viewer`: events, settings, views, frames,
screenshots), controls.py (bindings, camera and light controllers), state.py (what it reads from
the renderer and the settings), hud.py (text and imgui panel), presentation.py (the blit onto the
canvas), window.py (`run_window`: a glfw window), notebook.py (`Viewer.show_in_notebook`: a
Jupyter canvas widget)."""

from .app import Viewer
from .window import run_window

__all__ = ["Viewer", "run_window"]
