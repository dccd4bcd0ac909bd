"""The viewer's scene cameras: `Viewer(camera=NAME|INDEX)` starts at one of the scene's
cameras, e / E cycle them (the view at home, which `r` returns to and an animated camera node
moves, becomes the chosen camera), and the HUD and the window's startup line name it. A mixin
of `app.Viewer`, which has `scene`, `camera_ctl` and `_say` (kept out of app.py: its size is
capped, tests/test_architecture.py)."""

from __future__ import annotations

from ..scenes.cameras import find_camera, label


class CameraActions:
    #: which of `scene.cameras` the view's home is
    camera_index = 0

    def _choose_camera(self, camera) -> None:
        """`camera`: a name or index of the scene's cameras, None for the first."""
        self.camera_index = 0 if camera is None else find_camera(self.scene, camera, "camera=")

    @property
    def scene_camera(self):
        """The chosen scene camera, posed by the animation (the view at home follows it)."""
        return self.scene.cameras[self.camera_index]

    def camera_label(self) -> str:
        """"'Top' (1 of 3)" for a scene of several cameras; "" for one of one."""
        n = len(self.scene.cameras)
        if n < 2:
            return ""
        return f"{label(self.scene_camera, self.camera_index)[:-1]} of {n})"

    def next_camera(self, step: int = 1):
        """Go to the scene's next (step 1) or previous (−1) camera: the view is reset to it."""
        n = len(self.scene.cameras)
        if n < 2:
            self._say("the scene has one camera: nothing to cycle")
            return
        self.camera_index = (self.camera_index + step) % n
        self.camera_ctl.follow(self.scene_camera)
        self.camera_ctl.reset()  # asked for by name: a view moved by hand goes there too
        self._say(f"camera {self.camera_label()}")


def startup_line(viewer) -> str | None:
    """The window's line naming the camera of a scene with several, and the keys."""
    if len(viewer.scene.cameras) < 2:
        return None
    return (f"wgpu-il view: camera {viewer.camera_label()} (e / E: next / previous camera, "
            "--camera NAME|INDEX starts at another)")
