"""The viewer's screenshots (the p / F12 key, the panel's button, `Viewer.screenshot`): the
display image of the view on the canvas at the request as PNG and its linear data as EXR (with
present="gpu", read back from the textures blitted: `_read_shown`). A mixin of `app.Viewer`
(moved out of app.py, at its line cap), which has `last_frame`, `last_view`, `last_image`,
`renderer`, `device`, `scene`, `screenshot_dir`, `screenshots`, `_screenshot_pending`,
`_shown_textures`, `_has_picture` and `_say`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import WgpuIlError


class ScreenshotActions:
    """Screenshots of the view shown (see the module docstring)."""

    def request_screenshot(self):
        """Save the frame on screen now (blitted from the GPU: read back for it), or the next one
        if nothing was drawn yet (the key, the panel's button). A failure (a missing or
        unwritable folder, a full disk) is the HUD's status line, not an exception: raised
        inside the window's event or draw handler it was a traceback on the terminal
        (rendercanvas logs it) and the viewer went on anyway."""
        if self.last_frame is None or not (self._has_picture() or self._read_shown()):
            # nothing drawn yet, or the textures shown were replaced since: the next frame
            self._screenshot_pending = True
            return
        self._save_screenshot()

    def _read_shown(self) -> bool:
        """Read the frame on the canvas back, where the last draw blitted it from the GPU
        (present="gpu"): its display image and the HDR radiance it was tonemapped from, the
        newest frame submitted, which the canvas shows; it becomes `last_frame`/`last_image`.
        Not a new render: that was from the camera and lights as they were at the request, so
        a zoom or a light's move between the draw and the key (events come between draws) was
        in it, the picture of the next draw. False where nothing was blitted, or the renderer
        began another frame since (another caller's: the textures hold that one now)."""
        import dataclasses

        from ..frame.readback import IMAGE
        from ..gpu import resources as g

        shown = self._shown_textures  # (the frame's FrameContext, its hdr and display)
        if shown is None:
            return False
        with self.renderer.lock:  # a copy after the frames submitted: it waits for them
            current = self.renderer.textures.textures
            if self.renderer.frame_context is not shown[0] or any(
                    current.get(n) is not t for n, t in zip(IMAGE, shown[1:])):
                return False
            data = g.read_textures(self.device, dict(zip(IMAGE, shown[1:])))
        self.last_frame = dataclasses.replace(self.last_frame, color=data["hdr"][..., :3].copy(),
                                              image=np.ascontiguousarray(data["display"][..., :3]))
        self.last_view, self.last_image = "final", self.last_frame.image
        return True

    def _save_screenshot(self):
        try:
            self.screenshot()
        except WgpuIlError:
            pass  # screenshot() said why in the status line

    def screenshot(self, stem: str | Path | None = None) -> tuple[Path, Path]:
        """Write STEM.png (the display image of the view on screen, no HUD) and STEM.exr (its
        linear data: radiance for the final image, the raw buffer for a debug view)."""
        from ..output import files as io

        if self.last_frame is None:
            raise WgpuIlError("nothing drawn yet: no screenshot")
        if not (self._has_picture() or self._read_shown()):  # blitted: read back (it failed
            # with save()'s "got NoneType" for the image never read)
            raise WgpuIlError("the frame shown is no longer on the GPU (the renderer rendered "
                              "another frame since): draw again for a screenshot")
        view = self.last_view
        def named(stem: Path, extension: str) -> Path:
            # STEM + extension, not Path.with_suffix: a scene loaded from a file is named after
            # it ("cornell.glb"), and with_suffix took ".glb-final-000" for the stem's suffix
            return stem.with_name(stem.name + extension)

        if stem is None:
            tag = view.replace(".", "-").replace("/", "-")
            n = 0
            while True:
                stem = self.screenshot_dir / f"{self.scene.name}-{tag}-{n:03d}"
                if not (named(stem, ".png").exists() or named(stem, ".exr").exists()):
                    break
                n += 1
        stem = Path(stem)
        linear = self.last_frame.color if view == "final" else self.last_frame.buffers[view]
        try:
            png = io.save(named(stem, ".png"), self.last_image)
            exr = io.save(named(stem, ".exr"), np.asarray(linear, np.float32))
        except WgpuIlError as e:
            self._say(f"screenshot failed: {e}")
            raise
        self.screenshots += [png, exr]
        self._say(f"saved {png} + {exr.name}")
        return png, exr
