"""The interactive viewer (`wgpu-il view`): a window, input controls and a HUD around a Renderer."""

from .app import Viewer, run_window

__all__ = ["Viewer", "run_window"]
