"""One voice for what the command line tells the user.

Every warning reaches stderr as one line, ``wgpu-il: warning: ...`` (also those raised with
`warnings.warn` anywhere in the package or its libraries: `cli_session` routes them here instead
of Python's default two-line form with a source line). Errors are ``wgpu-il: error: ...``.
Messages meant for stdout (``wrote out.png ...``) go through `report`, which treats a closed or
full stdout as "nobody is listening", not as a failure: the work is done by then.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import re
import sys
import warnings

from ..errors import WgpuIlWarning

PROG = "wgpu-il"


#: Longest message line: a hostile file can put a 400-digit index into an error message.
MAX_LINE = 600


def one_line(text) -> str:
    """`text` on one line: newlines (e.g. from a GPU driver's multi-line report) become '; ';
    runs of more than 40 digits (a hostile index or count echoed back) are shortened."""
    import re

    parts = [p.strip() for p in str(text).splitlines() if p.strip()]
    line = "; ".join(parts) if parts else str(text).strip()
    line = re.sub(r"\d{40,}", lambda m: f"{m.group()[:6]}…({len(m.group())} digits)", line)
    return line if len(line) <= MAX_LINE else line[: MAX_LINE - 1] + "…"


#: this package's directory: the frames warn() skips to reach the user's line
PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep  # core/..


def warn(message, category: type[Warning] = WgpuIlWarning, once_as: str | None = None) -> None:
    """`warnings.warn(message, category)` attributed to the first caller outside wgpu_il: the
    user's line that called render(), frames(), configure(), load_scene(), ..., whichever path
    inside the package raised it. A fixed `stacklevel` named a line of the package as soon as
    the path was one call longer or shorter (a warning raised while frames()' generator records
    a frame pointed into frame/loop.py). Python ≥ 3.12 skips the package's frames itself
    (`skip_file_prefixes`); before, and in a thread, the frames are counted here (_caller_level).
    No caller outside the package (a thread the package started, an atexit handler): the
    outermost frame of the package. `once_as`: what a cli_session says
    once, where the text holds a number that changes from one check to the next (the memory
    available now: the command line checks a frame's options, then the Renderer its settings,
    and both lines were printed, "2.0 MiB available" and "1.8 MiB")."""
    if once_as is not None:
        message = category(message)
        message.once_as = once_as
    import threading

    if sys.version_info >= (3, 12) and threading.current_thread() is threading.main_thread():
        warnings.warn(message, category, skip_file_prefixes=(PACKAGE_DIR,))
        return
    warnings.warn(message, category, stacklevel=_caller_level())


def _caller_level() -> int:
    """warn's stacklevel for warnings.warn: the first frame outside the package, counted from
    warn's own (level 1) past warn and this function. In a thread whose frames outside the
    package are only the thread's machinery (threading.py, concurrent.futures' pool: the
    batch's writer threads, a thread the package started), the outermost package frame: the
    first frame outside was threading.py's `self._target(...)` or the pool's `self.fn(...)`,
    a line of the standard library that says nothing of where the warning came from (and, as
    `module=`, a filter's module)."""
    # each stacklevel past 1 is the next frame that is not importlib's bootstrap (as Python
    # counts them), from warn's (level 1)
    frame, level = sys._getframe(1), 1
    while True:
        outer = frame.f_back
        while outer is not None and _is_import_machinery(outer):
            outer = outer.f_back
        if outer is None:  # the outermost frame is the package's own
            return level
        if not outer.f_code.co_filename.startswith(PACKAGE_DIR):
            return level if _only_thread_machinery(outer) else level + 1
        frame, level = outer, level + 1


def _only_thread_machinery(frame) -> bool:
    """`frame` and every frame outside it are the standard library's thread machinery."""
    import threading

    stdlib = os.path.dirname(threading.__file__)
    machinery = (threading.__file__, os.path.join(stdlib, "concurrent", "futures", "thread.py"))
    while frame is not None:
        if frame.f_code.co_filename not in machinery:
            return False
        frame = frame.f_back
    return True


def _is_import_machinery(frame) -> bool:
    """A frame of importlib's bootstrap, which warnings.warn leaves out of its stacklevel."""
    name = frame.f_code.co_filename
    return "importlib" in name and "_bootstrap" in name


def _stderr_line(line: str):
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr closed (e.g. after SIGHUP): nothing left to tell
        pass


def warning(text) -> None:
    """Print ``wgpu-il: warning: TEXT`` on stderr."""
    _stderr_line(f"{PROG}: warning: {one_line(text)}")


def error(text) -> None:
    """Print ``wgpu-il: error: TEXT`` on stderr."""
    _stderr_line(f"{PROG}: error: {one_line(text)}")


def note(text) -> None:
    """Print ``wgpu-il: TEXT`` on stderr (e.g. what an interrupted run kept)."""
    _stderr_line(f"{PROG}: {one_line(text)}")


#: how many cli_sessions are open (a command run inside another's, as the tests do, counts)
_sessions = 0


def command_note(text) -> None:
    """`note`, from library code that a command runs (batch's expand_jobs): said inside a
    cli_session only. Called from Python, the same library stays quiet, as render() is about
    which of several cameras it renders: a bare stderr line there was neither a warning that
    a filter could silence nor part of the result."""
    if _sessions:
        note(text)


def _silence_stdout():
    """Point stdout at /dev/null so that the interpreter's final flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
    with contextlib.suppress(Exception):
        sys.stdout = open(os.devnull, "w")


def stdout_is_gone() -> bool:
    """True when stdout is a pipe whose reader has gone (a BrokenPipeError came from there)."""
    import select

    try:
        poller = select.poll()
        poller.register(sys.__stdout__.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def silence_stdout() -> None:
    """After stdout failed: make further writes (and the interpreter's last flush) no-ops."""
    _silence_stdout()


def report(text: str) -> None:
    """Print `text` on stdout; a closed pipe or a full device there is not an error."""
    try:
        print(text, flush=True)
    except (OSError, ValueError):  # BrokenPipeError, ENOSPC on /dev/full, a closed file
        _silence_stdout()


#: the warnings a cli_session has printed: each distinct one goes out once. Python's own
#: "once per place" registry forgets what it has shown whenever a filter changes (any
#: catch_warnings: Renderer.buffer_names has one), so `batch` printed a scene's load warnings
#: twice: when it checked the spec and when it rendered the scene.
_shown: set[str] = set()


def _show_warning(message, category, filename, lineno, file=None, line=None):
    text = getattr(message, "once_as", None) or str(message)  # (warn's once_as)
    if text not in _shown:
        _shown.add(text)
        warning(message)


def _deliver_again(interrupt: KeyboardInterrupt) -> None:
    """Raise the signal behind `interrupt` again in the main thread, a few ms from now: from a
    helper thread, because raised from here (the unraisable hook) it would be dropped again.
    Should it land in another finalizer, the hook comes back here; it ends in ordinary code."""
    import _thread
    import signal
    import threading
    import time

    signum = getattr(interrupt, "signum", None) or signal.SIGINT

    def later():
        time.sleep(0.005)
        _thread.interrupt_main(signum)

    threading.Thread(target=later, name="wgpu-il-redeliver-signal", daemon=True).start()


def _quiet_unraisable(unraisable):
    """Finalizers that fail after an error we already reported (imageio's plugin closing a file
    on a full disk: 'Exception ignored in PluginV3.__del__') stay quiet; others are one line."""
    exc = unraisable.exc_value
    if isinstance(exc, Exception):  # the failure itself has been (or will be) reported
        return
    if isinstance(exc, KeyboardInterrupt):
        # The signal's handler ran inside a finalizer (a GPU object's __del__ during a frame),
        # where Python drops what it raises: Ctrl-C/SIGTERM would be lost and the run would
        # go on to the end (seen in tests/test_hostile.py's signal test under load).
        _deliver_again(exc)
        return
    warning(f"ignored while cleaning up: {type(exc).__name__}: {exc}")


class _OneLineLogHandler(logging.Handler):
    """Library log records (trimesh, imageio, wgpu) at ERROR and above as one line each; the
    rest (trimesh's 'unable to use sparse matrix, falling back!' with a traceback) is noise."""

    def emit(self, record):
        with contextlib.suppress(Exception):
            if record.name.split(".")[0] == "wgpu":
                # A GPU error wgpu could not raise in the call that caused it (it logs those):
                # the frame may be wrong, so the next write refuses (check_gpu_errors).
                gpu_errors.append(one_line(record.getMessage())[:300])
                return
            warning(f"{record.name}: {record.getMessage()}")


#: GPU errors wgpu logged (instead of raising) during this CLI session.
gpu_errors: list[str] = []


def check_gpu_errors() -> None:
    """Raise DeviceLimitError if the GPU reported an error since the session began: an image
    rendered after one is not to be trusted, so it is not written."""
    if gpu_errors:
        from ..errors import DeviceLimitError

        raise DeviceLimitError(f"the GPU reported an error, so the image is not written: "
                               f"{gpu_errors[0]}")


@contextlib.contextmanager
def cli_session():
    """Inside: warnings print as one `wgpu-il: warning:` line (each distinct one once), and
    failing finalizers stay quiet. Restores Python's handlers afterwards."""
    old_show, old_hook = warnings.showwarning, sys.unraisablehook
    with warnings.catch_warnings():
        # numpy's float overflow notes ("overflow encountered in cast") precede the check that
        # refuses the number with a message naming it: they are noise, not a second report.
        warnings.filterwarnings("ignore", r"(overflow|invalid value|divide by zero) encountered",
                                RuntimeWarning)
        warnings.showwarning = _show_warning
        sys.unraisablehook = _quiet_unraisable
        # On the root logger (never creating a library's logger before the library does: wgpu
        # insists on its own logger class): with a handler there, logging's last-resort
        # handler no longer prints library records in their own multi-line format.
        handler = _OneLineLogHandler(logging.ERROR)
        gpu_errors.clear()
        _shown.clear()
        root = logging.getLogger()
        root.addHandler(handler)
        global _sessions
        _sessions += 1
        try:
            yield
        finally:
            _sessions -= 1
            warnings.showwarning = old_show
            sys.unraisablehook = old_hook
            root.removeHandler(handler)
            # the session's: left behind, they made every frame written from Python after a
            # CLI call in the same process refuse (output.writers._check_frame), a GPU error of
            # another render long gone
            gpu_errors.clear()


def _near(word: str, candidates) -> str | None:
    import difflib

    return next(iter(difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.7)), None)


def _near_option(parser: argparse.ArgumentParser, extra: list[str]) -> str:
    """"; did you mean --width?" for a misspelt option among `extra` (`--widht 32` was
    "unrecognized arguments: --widht 32" and no more), else ""."""
    options = [o for a in parser._actions for o in a.option_strings if o.startswith("--")]
    for word in extra:
        if word.startswith("--"):
            near = _near(word.split("=", 1)[0], options)
            if near:
                return f"; did you mean {near}?"
    return ""


def _near_choice(message: str) -> str:
    """" (did you mean 'kernel'?)" for argparse's "invalid choice: 'kernal' (choose from ...)",
    else "": the list names every choice, the near one names the slip."""
    m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
    # Python ≤ 3.12 quotes the choices, later ones may not
    choices = m and (re.findall(r"'([^']*)'", m.group(2)) or [c.strip() for c in m.group(2).split(",")])
    near = m and _near(m.group(1).lower(), choices)
    return f"; did you mean '{near}'?" if near else ""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (`wgpu-il render: error: ... (see
    wgpu-il render --help)`) and exit with status 1, as every other bad input does (the
    project's rule for out-of-range options, rather than argparse's 2)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse reads only -5 and -.5 as negative numbers: `--exposure -1e3` and `--camera
        # -1,1,3:0,0,0` were taken for options ("expected one argument"). No option of ours
        # starts with '-' and a digit, so every such word is a value. (A private attribute of
        # argparse, set in its __init__; subcommands' parsers are OneLineParsers too.)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message):
        _stderr_line(f"{self.prog}: error: {one_line(message)}{_near_choice(message)} "
                     f"(see {self.prog} --help)")
        self.exit(1)

    def parse_args(self, args=None, namespace=None):
        # argparse reports a subcommand's unknown options from the top-level parser
        # ("wgpu-il: error: unrecognized arguments ... (see wgpu-il --help)"), whose help does
        # not list them: report them from the subcommand that was given instead.
        parsed, extra = self.parse_known_args(args, namespace)
        if extra:
            parser = self._parser_of(parsed)
            parser.error(f"unrecognized arguments: {' '.join(extra)}{_near_option(parser, extra)}")
        return parsed

    def _parser_of(self, parsed) -> argparse.ArgumentParser:
        """The subcommand's parser that parsed `parsed`, or this one without subcommands."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                chosen = action.choices.get(getattr(parsed, action.dest, None))
                if chosen is not None:
                    return chosen
        return self
