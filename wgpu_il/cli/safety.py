"""How the command line runs a subcommand: one line for every failure, no traceback, no file
left behind.

- `WgpuIlError`s print ``wgpu-il: error: ...`` and exit 1;
- GPU out-of-memory/validation errors and MemoryError become the same kind of line
  (`core.limits.gpu_error`), and so does a JSON nested too deeply for Python (RecursionError);
- Ctrl-C exits 130, SIGTERM/SIGHUP 128 + the signal's number (they are raised as
  `io.Terminated` so every writer's interrupt path runs), after removing every registered
  temporary file;
- warnings print as ``wgpu-il: warning: ...`` (`messages.cli_session`);
- anything unforeseen is still one line, ``wgpu-il: error: internal error: ...``, with the
  traceback only when $WGPU_IL_TRACEBACK is set (the fuzz tests treat it as a failure).
"""

from __future__ import annotations

import gc
import os
import signal

from ..core import messages
from ..errors import WgpuIlError
from ..output import files as io

TRACEBACK_ENV = "WGPU_IL_TRACEBACK"


def _interrupt_status(e: BaseException) -> int:
    signum = getattr(e, "signum", None)
    return 128 + signum if signum else 130


def _status_of(func) -> int:
    """The exit status of `func()`, every failure reported as one line."""
    from ..gpu.environment import prepare_environment

    try:
        prepare_environment()
        func()
    except WgpuIlError as e:
        messages.error(e)
        return 1
    except KeyboardInterrupt as e:
        if not getattr(e, "reported", False):
            messages.note(str(e) if str(e) else "interrupted")
        return _interrupt_status(e)
    except RecursionError:
        messages.error("the input is nested too deeply to read (a recursion limit); "
                       "is it a hostile or broken file?")
        return 1
    except Exception as e:
        if isinstance(e, BrokenPipeError) and messages.stdout_is_gone():
            messages.silence_stdout()  # `wgpu-il bench ... | head`: nobody listens
            return 0
        from ..core.limits import gpu_error

        translated = gpu_error(e)
        if translated is not None:
            messages.error(translated)
            return 1
        if os.environ.get(TRACEBACK_ENV):
            raise
        messages.error(f"internal error: {type(e).__name__}: {messages.one_line(e)[:300]} "
                       f"(set {TRACEBACK_ENV}=1 for the traceback; please report it)")
        return 1
    return 0


def _ignore_signals() -> dict:
    """Ignore SIGINT, SIGTERM and SIGHUP; return the handlers they had."""
    held = {}
    for name in io.DEFERRED_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        try:
            held[sig] = signal.signal(sig, signal.SIG_IGN)
        except (ValueError, OSError):  # not the main thread
            pass
    return held


def run_safely(func) -> int:
    """Run `func()`; return the exit status."""
    previous = io.install_signal_handlers()
    held: dict = {}
    try:
        with messages.cli_session():
            try:
                return _status_of(func)
            finally:
                # The command is over: a second signal (a Ctrl-C pressed twice, ~20 ms apart)
                # must not interrupt the collection or the cleanup below; it printed a
                # traceback from inside gc.collect().
                held = _ignore_signals()
                # An interrupt can land inside a GPU object's constructor (wgpu's GPUBuffer):
                # the half-built object is reachable only through the traceback's reference
                # cycles, and its __del__ fails. Collect it now, while that stays quiet, not
                # at interpreter exit with Python's multi-line "Exception ignored" report.
                gc.collect()
    finally:
        held = held or _ignore_signals()
        io.remove_temporaries()
        io.restore_signal_handlers(held)  # SIGINT's own handler; SIGTERM/SIGHUP's ours, then
        io.restore_signal_handlers(previous)  # theirs from before the command
