"""Read-back naming: the names of the textures a frame can read back (Frame.buffers' keys: the
non-scratch outputs of the passes it records), which of them a request reads, and the image
split off from them. Renderer.render and the pipelined FrameLoop read back through the same
names, and Renderer.buffer_names lists them from the same passes (Renderer.readable_passes),
so a name is listed exactly when it can be read."""

from __future__ import annotations

from .errors import SceneError

#: the frame's image itself (Frame.color, Frame.image), read back unless read_image=False
IMAGE = ("hdr", "display")
#: the 8-bit buffers (rgba8unorm): `display`, the tonemapped sRGB-encoded image. No EXR holds
#: them (io.save refuses; the CLI and the batch spec before rendering): an EXR is read as linear
EIGHT_BIT = ("display",)


def texture_names(passes) -> list[str]:
    """The readable textures `passes` write, once each, in frame order (scratch ones are
    internal: they hold nothing meaningful once the frame is done)."""
    return list(dict.fromkeys(o.name for p in passes for o in p.outputs if not o.scratch))


def readback_names(passes, buffers, read_image: bool = True) -> list[str]:
    """The textures a frame of `passes` reads back for `buffers` ("all" or a list of names)
    and, with `read_image`, the image."""
    produced = texture_names(passes)
    image = list(IMAGE)
    if buffers == "all":
        wanted = [n for n in produced if read_image or n not in image]
    else:
        wanted = list(buffers)
        unknown = [n for n in wanted if n not in produced]
        if unknown:
            raise SceneError(f"unknown buffer(s) {unknown}; this frame has {produced}")
        if not read_image and any(n in image for n in wanted):
            raise SceneError("buffers 'hdr' and 'display' are the image itself: "
                             "render(read_image=False) does not read them back")
    return list(dict.fromkeys(wanted + (image if read_image else [])))


def split_image(data: dict, buffers) -> tuple:
    """(hdr, display) taken out of the read-back `data`, each left in it (as Frame.buffers)
    only when `buffers` asked for it; None where the image was not read."""
    hdr, display = data.pop("hdr", None), data.pop("display", None)
    for name, value in zip(IMAGE, (hdr, display)):
        if value is not None and (buffers == "all" or name in buffers):
            data[name] = value
    return hdr, display
