"""Errors a user can act on. Every failure we can foresee is raised as one of these, with a
message that names the file, option or limit involved and what to do instead."""


class WgpuIlError(Exception):
    """Base class: the CLI prints these as one line and exits with status 1."""


class WgpuIlWarning(UserWarning):
    """Base class of the package's warnings (a light skipped, a camera's aspect, memory
    pressure, ...). core.messages.warn raises each at the caller's own line, so `module=` filters
    name the caller's module: filter the package's by this category instead,
    `warnings.simplefilter("ignore", wgpu_il.WgpuIlWarning)`."""


class SceneError(WgpuIlError):
    """A scene file is missing, malformed, unsupported or incomplete."""


class SettingsError(WgpuIlError, ValueError):
    """An option is out of range or inconsistent with another option."""


class DeviceLimitError(WgpuIlError):
    """The request exceeds what the GPU adapter supports."""


class PoolOverflowError(WgpuIlError):
    """A GPU node pool (grid, light map) could not hold the scene even after growing."""
