"""One thread at a time in a Renderer and its frame loops, and none after close().

`serialized` methods hold the renderer's `RendererLock` (an RLock: a FrameLoop's collect
re-renders an overflowed frame with render()). Why: a frame is prepared in the renderer's
shared state (its uniforms, textures, packed views, last light plan), so two threads' render()
calls interleaved there and returned each other's frames without a word (two cameras from two
threads: 2 of 30 images wrong on lavapipe). Held, the frames are rendered one after the other,
each whole; an uncontended lock costs ~0.2 µs.

`Closable.close()` frees a renderer's GPU memory when the caller says so (a notebook's
renderers held theirs until the garbage collector came), and any later use is one line saying
so: the lock refuses it, and what close() dropped is named by `__getattr__`."""

from __future__ import annotations

import functools
import threading
import time
import weakref

from ..errors import WgpuIlError

CLOSED = "this Renderer was closed (Renderer.close()): make a new Renderer"
#: how long a thread waits for a renderer whose lock a light-view hook of another thread has
#: held, before it raises instead (HOOK_WAITS). A hook records a few GPU commands (~µs): one
#: that holds the lock this long waits for something, likely this very thread
HOOK_WAIT_S = 10.0
HOOK_WAITS = ("waited {:g} s for this Renderer while a light-view hook (Renderer.light_view_hooks) "
              "of another thread held it: a hook runs inside that thread's frame with the "
              "renderer's lock held, so a hook that waits for a thread using this renderer never "
              "returns (a deadlock); do that work after the frame, once render() returns")
IN_HOOK = ("Renderer.{}() called from a light-view hook (Renderer.light_view_hooks): a hook "
           "records into the frame being encoded (its encoder and ctx); it cannot use the "
           "renderer itself: do that after the frame, once render() returns")


class RendererLock:
    """`with lock:` waits for the other threads' frames, then refuses a closed renderer's.
    While a light-view hook runs (`run_hook`) the lock knows it: a use of the renderer from the
    hook itself is refused (IN_HOOK), and another thread that waits past HOOK_WAIT_S for a hook
    raises (HOOK_WAITS) rather than wait for ever, where the hook waits for that thread."""

    def __init__(self):
        self.rlock = threading.RLock()
        self.closed = False
        #: (thread id, monotonic start) of the light-view hook running with the lock held
        self.hook = None
        #: the renderer's frame loops (frame/loop.py), weakly: close() releases their frames in
        #: flight, whose pending maps held their read-back buffers past close()
        self.loops = weakref.WeakSet()

    def acquire(self):
        """Take the lock (see the class docstring for a hook that holds it)."""
        rlock = self.rlock
        if rlock.acquire(blocking=False):
            return
        while not rlock.acquire(timeout=min(0.25, HOOK_WAIT_S)):  # woken to look at the hook
            hook = self.hook  # one read: a tuple, set and cleared whole
            if hook is not None and time.monotonic() - hook[1] > HOOK_WAIT_S:
                raise WgpuIlError(HOOK_WAITS.format(HOOK_WAIT_S))

    def run_hook(self, hook, *args):
        """Run light-view hook `hook(*args)` inside a frame (lock held)."""
        self.hook = (threading.get_ident(), time.monotonic())
        try:
            hook(*args)
        finally:
            self.hook = None

    def __enter__(self):
        self.acquire()
        if self.closed or self.hook is not None:
            self.rlock.release()
            raise WgpuIlError(CLOSED if self.closed else IN_HOOK.format("close"))
        return self

    def __exit__(self, *exc):
        self.rlock.release()


def serialized(method):
    """`method` run holding `self.lock` (a RendererLock shared by a renderer and its loops)."""

    name = method.__name__

    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        lock = self.lock
        rlock = lock.rlock
        if not rlock.acquire(False):  # uncontended: one C call, as `with rlock:` was
            lock.acquire()
        try:
            if lock.closed:
                raise WgpuIlError(CLOSED)
            if lock.hook is not None:  # held here, so by this thread: from inside its hook
                raise WgpuIlError(IN_HOOK.format(name))
            return method(self, *args, **kwargs)
        finally:
            rlock.release()

    return locked


class Closable:
    """close() and `with Renderer(...) as renderer:` for a class whose state lives in its
    __dict__ beside a RendererLock named `lock`; neither pickled nor copied (GPU objects)."""

    #: what close() keeps: the lock (which says it is closed), the settings, the shared device
    KEPT = ("lock", "_settings", "gpu", "device")

    def close(self) -> None:
        """Free the GPU memory held (textures, buffers, passes, the scene's copy) now, not when
        the garbage collector gets to it; afterwards any call raises WgpuIlError in one line.
        A second close() does nothing."""
        lock = self.__dict__.get("lock")
        if lock is None or lock.closed:
            return
        with lock:  # after a frame another thread is making
            lock.closed = True
            for loop in list(lock.loops):  # their read-back buffers freed now, not at their maps
                loop.release()
            kept = {name: self.__dict__[name] for name in self.KEPT if name in self.__dict__}
            self.__dict__.clear()  # no reference cycle holds them (test_renderer_reuse)
            self.__dict__.update(kept)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __reduce_ex__(self, protocol):
        # pickle and copy.copy/deepcopy reached the device's cffi handles: "cannot pickle
        # '_cffi_backend._CDataBase' object", and the half-made GPUAdapter copies' finalizers
        # printed "Exception ignored ... has no attribute '_internal'" tracebacks after it
        raise TypeError(f"a {type(self).__name__} holds GPU objects: it cannot be pickled or "
                        f"copied; make one where it is used ({type(self).__name__}"
                        "(**vars(renderer.settings)) makes one of the same settings)")

    def __getattr__(self, name):
        # only for a name not found: after close(), the state it dropped
        lock = self.__dict__.get("lock")
        if lock is not None and lock.closed:
            raise WgpuIlError(CLOSED)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
