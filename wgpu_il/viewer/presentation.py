"""Putting the viewer's 8-bit image on the canvas: a texture upload and a blit (present.wgsl)."""

from __future__ import annotations

import numpy as np

# ----------------------------------------------------------------------------- presenting


class Presenter:
    """Uploads an 8-bit image into a texture and blits it onto the canvas (present.wgsl)."""

    BACKGROUND = (0.08, 0.08, 0.08, 1.0)

    def __init__(self, device, canvas):
        import wgpu

        from ..gpu import resources as g

        self.wgpu = wgpu
        self.device = device
        self.context = canvas.get_wgpu_context()
        preferred = self.context.get_preferred_format(device.adapter)
        # Our image is already sRGB-encoded: a plain unorm target takes its bytes as they are.
        # Where only an sRGB target exists, the image texture is sRGB too, so the hardware's
        # decode on load and encode on store cancel.
        self.format = preferred.replace("-srgb", "")
        try:
            self.context.configure(device=device, format=self.format)
        except Exception:
            self.format = preferred
            self.context.configure(device=device, format=self.format)
        self.image_format = "rgba8unorm-srgb" if self.format.endswith("-srgb") else "rgba8unorm"
        module = g.shader_module(device, "present.wgsl")
        self.pipeline = device.create_render_pipeline(
            label="present", layout="auto",
            vertex={"module": module, "entry_point": "vs_main", "buffers": []},
            primitive={"topology": "triangle-list"},
            fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": self.format}]})
        self.params = device.create_buffer(label="present params", size=32,
                                           usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.texture = None
        self.bind_group = None

    def _ensure_texture(self, w: int, h: int):
        if self.texture is not None and tuple(self.texture.size[:2]) == (w, h):
            return
        if self.texture is not None:
            self.texture.destroy()
        usage = self.wgpu.TextureUsage.TEXTURE_BINDING | self.wgpu.TextureUsage.COPY_DST
        self.texture = self.device.create_texture(label="viewer image", size=(w, h, 1),
                                                  format=self.image_format, usage=usage)
        self.bind_group = self.device.create_bind_group(
            layout=self.pipeline.get_bind_group_layout(0),
            entries=[{"binding": 0, "resource": {"buffer": self.params, "offset": 0, "size": 32}},
                     {"binding": 1, "resource": self.texture.create_view()}])

    @property
    def can_present_textures(self) -> bool:
        """Whether `present_texture` can show the renderer's rgba8unorm display texture as it
        is: on a non-sRGB canvas format (an sRGB one would encode its bytes a second time)."""
        return self.image_format == "rgba8unorm"

    def present(self, image: np.ndarray):
        h, w = image.shape[:2]
        self._ensure_texture(w, h)
        rgba = np.empty((h, w, 4), np.uint8)
        rgba[..., :3] = image[..., :3]
        rgba[..., 3] = 255
        self.device.queue.write_texture({"texture": self.texture}, rgba,
                                        {"bytes_per_row": w * 4, "rows_per_image": h}, (w, h, 1))
        self._blit(self.bind_group, w, h)

    def present_texture(self, texture):
        """Blit an rgba8unorm texture on the GPU (the renderer's `display`): no read-back and
        no upload. At 1280×1024 that saves reading 5 MB of display and 21 MB of HDR back and
        writing 5 MB up again per frame, which on a GPU cost the viewer more than the frame."""
        key = id(texture)
        if getattr(self, "_texture_group", (None,))[0] != key:
            group = self.device.create_bind_group(
                layout=self.pipeline.get_bind_group_layout(0),
                entries=[{"binding": 0, "resource": {"buffer": self.params, "offset": 0, "size": 32}},
                         {"binding": 1, "resource": texture.create_view()}])
            self._texture_group = (key, group, texture)  # the texture is kept alive with its group
        self._blit(self._texture_group[1], texture.size[0], texture.size[1])

    def _blit(self, bind_group, w: int, h: int):
        target = self.context.get_current_texture()
        tw, th = target.size[0], target.size[1]
        self.device.queue.write_buffer(self.params, 0, np.array(
            [*fit_rect(w, h, tw, th), *self.BACKGROUND], np.float32).tobytes())
        encoder = self.device.create_command_encoder(label="present")
        rp = encoder.begin_render_pass(color_attachments=[{
            "view": target.create_view(), "clear_value": self.BACKGROUND,
            "load_op": "clear", "store_op": "store"}])
        rp.set_pipeline(self.pipeline)
        rp.set_bind_group(0, bind_group)
        rp.draw(3)
        rp.end()
        self.device.queue.submit([encoder.finish()])


def fit_rect(w: int, h: int, tw: int, th: int) -> tuple[float, float, float, float]:
    """Where a w×h image goes on a tw×th canvas: all of it when the aspects agree (full- and
    IL-resolution buffers), else the largest centred rectangle of the image's aspect (RSM)."""
    if abs(w / h - tw / th) <= 0.05 * (tw / th):
        return 0.0, 0.0, float(tw), float(th)
    s = min(tw / w, th / h)
    return (tw - w * s) / 2, (th - h * s) / 2, w * s, h * s
