"""Writing images and buffers: the extension picks the format, and files are written whole or
not at all: a temporary file in the target folder, checked (size, and read back where that is
cheap), then an atomic rename. Disk-full and permission errors are one-line `OutputError`s
that say the existing file is untouched.

Temporary files are registered while they exist: `remove_temporaries` (run by the CLI on
SIGTERM, SIGHUP and SIGINT, see `install_signal_handlers`) deletes whatever is left.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import os
import re
import signal
import tempfile
from pathlib import Path

import numpy as np

from ..errors import SettingsError, WgpuIlError

FORMATS = (".png", ".exr", ".npy")

#: Temporary files (and folders) that exist right now, for cleanup on a signal.
_live_temporaries: set[Path] = set()


class OutputError(WgpuIlError):
    """An output file could not be written (disk full, permissions, a failed encoder)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised like Ctrl-C so that every writer's interrupt path runs."""

    def __init__(self, signum: int):
        super().__init__()
        self.signum = signum


def os_error_text(e: BaseException) -> str:
    """A short reason for an OSError: 'no space left on device', 'permission denied', ..."""
    code = getattr(e, "errno", None)
    if code == errno.ENOSPC or code == errno.EDQUOT:
        return "no space left on the device"
    if code in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if code == errno.EROFS:
        return "read-only file system"
    if isinstance(e, OSError) and e.strerror:
        return e.strerror.lower()
    text = str(e).strip()
    if "no space left" in text.lower():  # OpenEXR's RuntimeError, ffmpeg's log
        return "no space left on the device"
    if re.search(r"\d+ requested and \d+ written", text):  # numpy's short write: a full disk
        return "no space left on the device (short write)"
    return text.splitlines()[0] if text else type(e).__name__


def register_temporary(path) -> Path:
    path = Path(path)
    _live_temporaries.add(path)
    return path


def discard_temporary(path) -> None:
    """Delete a temporary file (if still there) and forget it."""
    path = Path(path)
    with contextlib.suppress(OSError):
        if path.is_dir():
            for child in path.iterdir():
                child.unlink()
            path.rmdir()
        elif path.exists() or path.is_symlink():
            path.unlink()
    _live_temporaries.discard(path)


def live_temporaries() -> list[Path]:
    """The registered temporary files that exist right now (for tests and diagnostics)."""
    return sorted(_live_temporaries)


def remove_temporaries() -> None:
    """Delete every registered temporary file that still exists."""
    for path in list(_live_temporaries):
        discard_temporary(path)


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def install_signal_handlers() -> dict:
    """SIGTERM and SIGHUP raise `Terminated` (a KeyboardInterrupt) in the main thread, so that
    writers clean up as on Ctrl-C. Returns the previous handlers for `restore_signal_handlers`."""
    previous = {}
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        try:
            previous[sig] = signal.signal(sig, _raise_terminated)
        except (ValueError, OSError):  # not the main thread
            pass
    return previous


def restore_signal_handlers(previous: dict) -> None:
    for sig, handler in previous.items():
        with contextlib.suppress(ValueError, OSError, TypeError):
            signal.signal(sig, handler)


#: Signals noted inside `deferred_interrupts()` (None outside it), raised at safe points.
_pending_signals: list[int] | None = None
DEFERRED_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


def interrupt_for(signum: int) -> KeyboardInterrupt:
    """The interrupt a noted signal is raised as: KeyboardInterrupt for SIGINT, else
    Terminated (SIGTERM, SIGHUP: exit status 128 + the signal's number)."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def _note_signal(signum, frame):
    """Inside deferred_interrupts: remember the signal; a second one of the same kind while
    the first waits acts at once (a GPU wait that never ends stays interruptible)."""
    if _pending_signals is None or signum in _pending_signals:
        raise interrupt_for(signum)
    _pending_signals.append(signum)


def raise_pending_interrupt() -> None:
    """A safe point: raise the interrupt (KeyboardInterrupt, or Terminated for SIGTERM/SIGHUP)
    of a signal that arrived inside `deferred_interrupts()`, if one did."""
    if _pending_signals:
        signum = _pending_signals[0]
        _pending_signals.clear()
        raise interrupt_for(signum)


@contextlib.contextmanager
def deferred_interrupts():
    """Inside: SIGINT, SIGTERM and SIGHUP are noted, and raised by `raise_pending_interrupt()`
    at the caller's safe points (between frames), or on leaving, rather than wherever the
    main thread happens to be.

    Why: raised asynchronously, an interrupt lands inside whatever Python code runs, wgpu-py's
    included, which builds a GPU object or maps a buffer in several steps: an object left half
    built then crashed the process when the garbage collector finalised it (SIGSEGV in the
    CLI's final gc.collect(), 2 of 40 SIGHUP'd `animate` runs on a loaded lavapipe machine),
    instead of exiting with the signal's status and the partial video."""
    import threading

    global _pending_signals
    if threading.current_thread() is not threading.main_thread() or _pending_signals is not None:
        yield  # signals are the main thread's; nested: the outer one defers already
        return
    previous = {}
    _pending_signals = []
    try:
        for name in DEFERRED_SIGNALS:
            sig = getattr(signal, name, None)
            if sig is not None:
                with contextlib.suppress(ValueError, OSError):
                    previous[sig] = signal.signal(sig, _note_signal)
        yield
    finally:
        pending, _pending_signals = _pending_signals, None
        restore_signal_handlers(previous)
    if pending:
        raise interrupt_for(pending[0])


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def make_folder(folder, option: str) -> Path:
    """`mkdir -p folder` for the output option `option` (e.g. "--out set/"): a regular file on
    the way (afile/sub, /dev/null/x) or a permission error is one line naming the path, where
    it was an "internal error: NotADirectoryError" (batch) or FileExistsError (bench)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        blocker = next((p for p in (folder, *folder.parents) if p.exists()), None)
        why = (f"{blocker} is not a folder" if blocker is not None and not blocker.is_dir()
               else os_error_text(e))
        raise OutputError(f"{option}: cannot create the folder {folder}: {why}") from None
    return folder


#: bytes in one path component on Linux/macOS file systems
MAX_NAME_BYTES = 255


def written_path(path) -> Path:
    """The file that writing `path` replaces: a symlink's target, so that the rename updates
    the file the link names (as `cp` or a shell's `>` do) — renaming onto the link itself
    replaced it with a regular file and left its target stale; any other path as given."""
    path = Path(path)
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def temporary_prefix(name: str, suffix: str) -> str:
    """`.NAME.`, the start of a temporary file's name beside NAME (mkstemp adds 8 characters
    and `suffix`), with NAME cut short where the whole would pass the file system's 255 bytes:
    `-o` of a valid 240-byte name was refused ("file name too long") after the render, for the
    temporary's name alone."""
    room = MAX_NAME_BYTES - len(os.fsencode(suffix)) - 8 - 2
    return "." + os.fsdecode(os.fsencode(name)[:max(room, 1)]) + "."


def temporary_glob(name: str) -> str:
    """A glob for the temporaries `make_temporary` makes beside the file `name` (the prefix,
    mkstemp's 8 characters, the suffix), for removing what a killed writer left: `.NAME.*`
    also matched a file of the user's such as `.image.png.bak`, which a resume deleted."""
    suffix = Path(name).suffix
    return glob.escape(temporary_prefix(name, suffix)) + "?" * 8 + glob.escape(suffix)


def make_temporary(path: Path, suffix: str | None = None) -> Path:
    """A new, registered, hidden temporary file beside `path` (same folder: rename is atomic;
    beside a symlink's target, which `publish` replaces)."""
    path = Path(path)
    real = written_path(path)
    folder = real.parent if str(real.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"cannot write {path}: folder {folder} does not exist")
    suffix = suffix or path.suffix
    try:
        fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(real.name, suffix), suffix=suffix,
                                   dir=folder)
    except OSError as e:
        raise OutputError(f"cannot write {path}: {os_error_text(e)}") from None
    os.close(fd)
    return register_temporary(tmp)


def replaced_mode(target: Path) -> int:
    """The permission bits the file written at `target` gets: those of the file it replaces
    (`chmod 640 out.png` stayed 640 through a rerun as it does through `>`: the temporary's
    mode won, and an output made private became the umask's), else 0666 less the umask (as
    open() makes one; mkstemp makes 0600). Only the rwx bits: a set-user-ID or sticky bit is
    nothing an image file is given anew."""
    try:
        st = os.stat(target)
    except OSError:
        return 0o666 & ~_umask()
    import stat

    return stat.S_IMODE(st.st_mode) & 0o777 if stat.S_ISREG(st.st_mode) else 0o666 & ~_umask()


_hard_link_warned = False


def warn_of_hard_links(target: Path) -> None:
    """Once a process: the file being replaced has other hard links. The rename that makes a
    write whole-or-nothing gives `target` a new file, so the other names keep the old content
    (as `cp --remove-destination` or an editor's safe save do): kept, since writing in place
    would let a failure or a kill leave a half-written file under every name, but no longer
    silent (a dataset snapshot made with `cp -al` is the case it is right for: the snapshot
    keeps the old files)."""
    global _hard_link_warned
    if _hard_link_warned:
        return
    import stat

    try:
        st = os.stat(target)
    except OSError:
        return
    links = st.st_nlink
    # a regular file's links only: a folder in the way (its own "." and its parent's entry:
    # 2 or more) is refused by the write, and was said to have "1 other hard link(s)" first
    if stat.S_ISREG(st.st_mode) and links > 1:
        from ..core.messages import warn  # at the caller's line, as every warning of the package

        warn(f"{target} has {links - 1} other hard link(s): it is replaced by a new file "
             "(written whole, then renamed into place), and the other names keep the old "
             "content; said once, for every file this run replaces",
             once_as="hard links replaced")  # once a run: each process's first file is another
        # after the warning: one a filter made an error ("error") refused this file, and
        # flagged first, the next file of more links was replaced without a word
        _hard_link_warned = True


def sync_folder(folder) -> None:
    """fsync a folder, so that a rename into it survives a power cut; where the OS cannot
    (no O_DIRECTORY, as on Windows, or a file system that refuses: EINVAL), nothing."""
    flag = getattr(os, "O_DIRECTORY", None)
    if flag is None:
        return
    try:
        fd = os.open(folder, os.O_RDONLY | flag)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


#: what fsync raises on a file system that cannot sync (some FUSE mounts, special files):
#: nothing more can be done there, so the write goes on as it did before it synced. Any other
#: error (EIO; ENOSPC or EDQUOT, which NFS may report only here) fails the write.
_CANNOT_SYNC = {errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP}


def _sync_file(path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError as e:
        if e.errno not in _CANNOT_SYNC:
            raise
    finally:
        os.close(fd)


def publish(tmp: Path, path: Path, sync: bool = True) -> None:
    """Rename `tmp` onto `path` (a symlink: onto its target, see `written_path`), with the
    replaced file's permissions (replaced_mode), its bytes on the disk first, and the folder's
    entry after (`sync`: False where the caller syncs the folder once after many renames).

    Why the fsyncs: renamed without one, a power cut can leave the good name holding an empty
    or zero-filled file on ext4 without data=ordered (and on XFS), the new file's
    blocks not yet written when the rename was: "whole or not at all" is only true of what
    reached the disk. Cost, measured on the 2-core lavapipe development machine (ext4 on a VM
    disk, shared and loaded): a batch of 100 jobs of 32² (image.png + direct.npy: 200 files,
    300 fsyncs with the batch's one folder sync a job) spent 0.56 s and 1.01 s in fsync in two
    runs, 2.8–5.1 ms a file, of batches of 6.4–8.0 s (6.9–9.1 s without the fsyncs: the load's
    noise is larger than their cost); writing the same 200 files alone, 0.8–1.1 ms a file
    without fsync, ~3 ms more for the file's and ~3 ms for the folder's when each file syncs
    its folder (so the batch syncs a job's folder once, batch/writing.py)."""
    target = written_path(path)
    try:
        _sync_file(tmp)  # before the chmod: a replaced file of mode 0200 or 0 gives one we
        os.chmod(tmp, replaced_mode(target))  # could no longer open to sync (not being root)
        warn_of_hard_links(target)
        os.replace(tmp, target)
    except OSError as e:
        raise OutputError(f"cannot write {path}: {os_error_text(e)}") from None
    _live_temporaries.discard(Path(tmp))
    if sync:
        sync_folder(target.parent if str(target.parent) else ".")


@contextlib.contextmanager
def atomic_path(path: Path, verify=None, shown_as=None, sync: bool = True):
    """Yields a temporary path beside `path`; on success checks it (`verify(tmp)` raising
    anything means "broken") and renames it into place (publish; `sync`: its folder fsync'd
    after). On any failure the temporary file is removed and `path` keeps what it had.
    Messages name `shown_as` (default: `path`)."""
    path = Path(path)
    shown = shown_as or path
    tmp = make_temporary(path)
    try:
        try:
            yield tmp
            if not tmp.exists() or tmp.stat().st_size == 0:
                raise OutputError(f"cannot write {shown}: the encoder wrote nothing "
                                  "(disk full?); the existing file is untouched")
            if verify is not None:
                verify(tmp)
        except WgpuIlError:
            raise
        except MemoryError:
            raise
        except (OSError, RuntimeError, ValueError, EOFError) as e:
            # OpenEXR reports a full disk as RuntimeError, imageio/pillow as OSError/ValueError
            reason = os_error_text(e).replace(str(tmp), str(shown))
            raise OutputError(f"cannot write {shown}: {reason}; the existing file "
                              "is untouched") from None
        try:
            publish(tmp, path, sync)
        except OutputError as e:
            raise OutputError(str(e).replace(str(path), str(shown))) from None
    finally:
        discard_temporary(tmp)


def check_writable(path) -> None:
    """A file can be written at `path` (beside it: its folder, a symlink target's), probed with
    a temporary made and removed there before the work whose result goes there: a read-only
    folder was found only once the result was written (a render's frame, a benchmark's or
    compare-shadows' measurements, an animation's frames: lost)."""
    discard_temporary(make_temporary(Path(path)))  # OutputError "cannot write PATH: ..."


def check_output_path(path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise SettingsError(f"output {path}: unknown extension {path.suffix!r}; use one of "
                            f"{', '.join(FORMATS)} (.png is sRGB 8-bit, .exr/.npy linear float32)")
    try:
        is_dir = path.is_dir()
    except OSError as e:  # a name past the file system's 255 bytes: ENAMETOOLONG, an internal error
        raise WgpuIlError(f"cannot write {path}: {e.strerror or e}") from None
    if is_dir:
        raise WgpuIlError(f"cannot write {path}: it is a directory")
    return path


def check_exr_shape(array: np.ndarray, path) -> None:
    """EXR holds 2D images of 1–4 channels: refuse a 3D volume (e.g. grid.occupancy) instead of
    silently writing its first slice."""
    a = np.asarray(array)
    if a.ndim == 2 or (a.ndim == 3 and a.shape[2] in (1, 2, 3, 4)):
        return
    raise SettingsError(f"{path}: the data has shape {tuple(a.shape)}, a volume or more than 4 "
                        "channels, which a 2D EXR image cannot hold; write .npy (all of it) or "
                        ".png (a slice mosaic)")


def write_exr(path: Path, array: np.ndarray):
    import OpenEXR

    a = np.ascontiguousarray(array, np.float32)
    check_exr_shape(a, path)
    if a.ndim == 2:
        a = a[..., None]
    names = {1: "Y", 2: "RG", 3: "RGB", 4: "RGBA"}[a.shape[2]]
    channels = {c: a[..., i].copy() for i, c in enumerate(names)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))


def _verify_png(expected_shape):
    def verify(tmp: Path):
        from PIL import Image

        with Image.open(tmp) as im:
            im.load()  # decodes every row: a truncated file raises here
            if (im.height, im.width) != tuple(expected_shape[:2]):
                raise ValueError(f"read back as {im.width}×{im.height}")
    return verify


def _verify_exr(expected_shape):
    def verify(tmp: Path):
        import OpenEXR

        with OpenEXR.File(str(tmp)) as f:
            channels = f.channels()
            first = next(iter(channels.values())).pixels
            if first.shape[:2] != tuple(expected_shape[:2]):
                raise ValueError(f"read back with shape {first.shape}")
    return verify


def _verify_npy(expected_shape):
    def verify(tmp: Path):
        data = np.load(tmp, mmap_mode="r", allow_pickle=False)
        if data.shape != tuple(expected_shape):
            raise ValueError(f"read back with shape {data.shape}")
        del data
    return verify


def png_bytes(array: np.ndarray, compress_level: int = 1) -> bytes:
    """An 8-bit H×W×3 (RGB) or H×W×4 (RGBA) array as a PNG file's bytes: every row "Sub"
    filtered (each byte minus the one a pixel to its left), deflated by zlib at
    `compress_level`. The batch's writer (batch/writing.py): numpy and zlib release the GIL,
    so writer threads encode in parallel with the renderer, and it is deterministic (the
    same bytes for the same array and zlib). A 512² Cornell box render on the loaded 2-core
    lavapipe machine: 40 ms and 171 KB at level 1, against 64 ms and 160 KB for Pillow at
    level 1 and 240 ms and 114 KB for imageio/Pillow at its default level 6 (what output.files.save
    writes)."""
    import struct
    import zlib

    a = np.ascontiguousarray(array)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] not in (3, 4):
        raise SettingsError(f"PNG rows need an 8-bit H×W×3 or H×W×4 array, got {a.dtype} "
                            f"{tuple(a.shape)}")
    h, w, c = a.shape
    flat = a.reshape(h, w * c)
    rows = np.empty((h, 1 + w * c), np.uint8)
    rows[:, 0] = 1  # the "Sub" filter (PNG spec 9.2), byte arithmetic modulo 256
    rows[:, 1:1 + c] = flat[:, :c]
    np.subtract(flat[:, c:], flat[:, :-c], out=rows[:, 1 + c:])

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data)))

    header = struct.pack(">IIBBBBB", w, h, 8, {3: 2, 4: 6}[c], 0, 0, 0)  # 8 bits, RGB/RGBA
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(rows.data, compress_level)) + chunk(b"IEND", b""))


def npy_parts(array: np.ndarray) -> list:
    """The bytes `numpy.save` writes for `array`, as [header, the array's own memory] (no copy
    of a C-contiguous array): a writer hashes and writes them without encoding twice."""
    a = np.ascontiguousarray(array)
    if a.dtype.hasobject:
        raise SettingsError("an .npy output holds numbers, not Python objects")
    from io import BytesIO  # the standard library's (this module is wgpu_il.output.files)

    header = BytesIO()
    np.lib.format.write_array_header_1_0(header, np.lib.format.header_data_from_array_1_0(a))
    return [header.getvalue(), memoryview(a.reshape(-1)).cast("B")]


def save_bytes(path, parts, shown_as=None, sync: bool = True) -> Path:
    """Write the already encoded `parts` (bytes-like, in order) to `path` whole or not at all
    (atomic_path): the file is checked to hold exactly their length before it is renamed into
    place, which is what save()'s read-back checks catch of a cut-short write."""
    path = Path(path)
    size = sum(len(memoryview(p).cast("B")) for p in parts)

    def verify(tmp: Path):
        if tmp.stat().st_size != size:
            raise OutputError(f"cannot write {shown_as or path}: {tmp.stat().st_size} of "
                              f"{size} bytes written (disk full?); the existing file is "
                              "untouched")

    with atomic_path(path, verify, shown_as, sync) as tmp:
        with open(tmp, "wb") as f:
            for part in parts:
                f.write(part)
    return path


def save(path, array: np.ndarray, shown_as=None, sync: bool = True):
    """Write `array` to `path`: uint8 H×W×3/4 → PNG; float arrays → EXR or NPY as given.
    Messages name `shown_as` (default: `path`), e.g. the final name of a staged frame.
    `sync`: fsync the folder after the rename (publish)."""
    path = check_output_path(path)
    suffix = path.suffix.lower()
    # what each format cannot hold is refused here, in one line: a list was an AttributeError,
    # complex numbers to .exr a raw ComplexWarning (their imaginary parts dropped), an 8-bit
    # H×W×7 array to .png "read back as 7×4", object arrays to .npy were pickled
    if not isinstance(array, np.ndarray):
        raise SettingsError(f"{path}: save() writes a numpy array, got {type(array).__name__} "
                            "(np.asarray(...) it first)")
    if array.dtype.hasobject or (suffix == ".exr" and array.dtype.kind not in "biuf"):
        raise SettingsError(f"{path}: the data is of type {array.dtype}; {suffix} holds "
                            + ("numbers, not Python objects" if array.dtype.hasobject
                               else "real numbers (write .npy)"))
    if suffix == ".exr" and array.dtype == np.uint8:
        # 8-bit data is the display image (buffer `display`, Frame.image): sRGB-encoded 0–255.
        # An EXR is read as linear floats, so it held radiance 0–255 (a white of 255 times too
        # bright, and sRGB-encoded); /255 would still be sRGB-encoded values that every EXR
        # reader takes as linear: refused, naming the linear buffers
        raise SettingsError(f"{shown_as or path}: 8-bit data such as the display image "
                            "(sRGB-encoded, 0–255) would be read from an EXR as linear radiance; "
                            "write it as .png or .npy (its 8-bit values), or write the linear "
                            "radiance (buffer hdr, Frame.color) as .exr")
    if suffix == ".png" and array.dtype != np.uint8:
        raise SettingsError(f"{path}: PNG holds 8-bit display images; use .exr or .npy for float data")
    if suffix == ".png" and not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (3, 4))):
        raise SettingsError(f"{path}: PNG holds H×W images, grey or of 3 or 4 channels, not "
                            f"shape {tuple(array.shape)}; write .npy")
    if suffix == ".exr":
        check_exr_shape(array, path)
    verify = {".png": _verify_png, ".exr": _verify_exr, ".npy": _verify_npy}[suffix](array.shape)
    with atomic_path(path, verify, shown_as, sync) as tmp:
        if suffix == ".png":
            import imageio.v3 as iio

            iio.imwrite(tmp, array, extension=".png")
        elif suffix == ".exr":
            write_exr(tmp, np.asarray(array, np.float32))
        else:
            with open(tmp, "wb") as f:
                np.save(f, array)
    return path
