"""wgpu_il: one-bounce indirect illumination from Reflective Shadow Maps with ray-traced
indirect shadows (after Gruen & Thibieroz, GDC 2010), on WebGPU through wgpu-py."""

from .errors import (
    DeviceLimitError,
    PoolOverflowError,
    SceneError,
    SettingsError,
    WgpuIlError,
    WgpuIlWarning,
)
from .scene import Camera, DirectionalLight, Material, Mesh, PointLight, Scene, SpotLight

__version__ = "0.1.0"

__all__ = ["Camera", "DirectionalLight", "Material", "Mesh", "PointLight", "Scene", "SpotLight",
           "load_scene",
           "Renderer", "Frame", "RenderSettings", "WgpuIlError", "SceneError", "SettingsError",
           "DeviceLimitError", "PoolOverflowError", "WgpuIlWarning"]


def load_scene(path_or_name, **kw):
    """Load a glTF 2.0 (.gltf/.glb) or OBJ file, or a built-in scene by name."""
    from .scenes.load import load_scene as _load

    return _load(path_or_name, **kw)


def __getattr__(name):  # the GPU side is imported lazily so that scene tools work without wgpu
    if name in ("Renderer", "Frame"):
        from . import renderer

        return getattr(renderer, name)
    if name == "RenderSettings":
        from .settings import RenderSettings

        return RenderSettings
    raise AttributeError(name)


def __dir__():
    # the lazy names too: without them a notebook's wgpu_il.<Tab> offered no Renderer, Frame
    # or RenderSettings (dir() lists a module's globals only)
    return sorted(set(globals()) | set(__all__))
