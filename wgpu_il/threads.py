"""One thread at a time in a Renderer and its frame loops: `serialized` methods hold the
renderer's lock (an RLock: a FrameLoop's collect re-renders an overflowed frame with render()).

Why: a frame is prepared in the renderer's shared state (its uniforms, textures, packed views,
last light plan), so two threads' render() calls interleaved there and returned each other's
frames without a word (two cameras from two threads: 2 of 30 images wrong on lavapipe). Held,
the frames are rendered one after the other, each whole; an uncontended RLock costs ~0.1 µs."""

from __future__ import annotations

import functools


def serialized(method):
    """`method` run holding `self.lock` (a threading.RLock shared by a renderer and its loops)."""

    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        with self.lock:
            return method(self, *args, **kwargs)

    return locked
