"""Replacing an output file (io.publish, the rename every writer ends with): the replaced
file's permissions are kept, its bytes reach the disk before the rename and the folder's entry
after it, and a hard-linked file is replaced (the other names keep the old content) with one
warning. Each test fails without the fix it names (no GPU: the writers are fed arrays)."""

import os
import stat
import warnings
from pathlib import Path

import numpy as np
import pytest

from wgpu_il.batch.spec import Job, Output
from wgpu_il.batch.writing import write_job_files
from wgpu_il.output import files as io
from wgpu_il.output.writers import FrameSequence

IMAGE = np.full((4, 5, 3), 7, np.uint8)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("write", [
    lambda p: io.save(p.with_suffix(".png"), IMAGE),
    lambda p: io.save(p.with_suffix(".exr"), IMAGE.astype(np.float32)),
    lambda p: io.save_bytes(p.with_suffix(".npy"), io.npy_parts(IMAGE))])
def test_a_replaced_file_keeps_its_permissions(tmp_path, write):
    """`chmod 640 out.png` and a rerun: the file came back 644 (the temporary's mode, set to
    the umask's, won), so an output made private, or read-only, was neither any more. A new
    file still gets 0666 less the umask."""
    umask = os.umask(0o022)
    try:
        write(tmp_path / "new")
        (new,) = tmp_path.iterdir()
        assert mode(new) == 0o644
        for kept in (0o640, 0o444, 0o600, 0o200):  # (0o200: unreadable, but by root)
            os.chmod(new, kept)
            write(tmp_path / "new")
            assert mode(new) == kept, oct(mode(new))
    finally:
        os.umask(umask)
    assert sorted(tmp_path.iterdir()) == [new] and io.live_temporaries() == []


def _record_syncs(monkeypatch):
    """The fsyncs (of which path) and renames, in order."""
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src), str(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    return events


def test_a_file_is_on_the_disk_before_its_rename_and_the_rename_after(tmp_path, monkeypatch):
    """Nothing was fsync'd: a power cut after the rename could leave the good name holding an
    empty file (ext4 without data=ordered, XFS), the new file's blocks never written. Now the
    temporary is fsync'd before it is renamed, and the folder after (a write of its own);
    the batch's job files and a frame sequence sync their folder once, after all of them."""
    events = _record_syncs(monkeypatch)
    target = tmp_path / "a.png"
    io.save(target, IMAGE)
    (tmp,) = [e[1] for e in events if e[0] == "replace"]
    assert events == [("fsync", tmp), ("replace", tmp, str(target)),
                      ("fsync", str(tmp_path))], events

    events.clear()

    class Frame:
        image = IMAGE
        color = IMAGE.astype(np.float32)
        buffers = {"direct": np.ones((4, 5, 4), np.float32)}

    job = Job(index=0, id="00000_x", scene="cornell", seed=0, camera={}, light={}, settings={},
              outputs=[Output("image", "png"), Output("direct", "npy")])
    write_job_files(tmp_path / "set", job, Frame())
    folder = str(tmp_path / "set" / "00000_x")
    renames = [e for e in events if e[0] == "replace"]
    assert [e[2] for e in renames] == [folder + "/image.png", folder + "/direct.npy"]
    assert events == [("fsync", renames[0][1]), renames[0], ("fsync", renames[1][1]),
                      renames[1], ("fsync", folder)], events

    events.clear()
    frames = FrameSequence(str(tmp_path / "f" / "%02d.png"), linear=False)
    frames.open((5, 4))

    class Shown:
        image = IMAGE
        color = IMAGE.astype(np.float32)

    for _ in range(3):
        frames.write(Shown())
    frames.close()
    assert [e for e in events if e[0] == "fsync" and e[1] == str(tmp_path / "f")] == \
        [("fsync", str(tmp_path / "f"))]
    assert [e[2] for e in events if e[0] == "replace" and not Path(e[2]).name.startswith(".")] \
        == [str(tmp_path / "f" / f"{k:02d}.png") for k in range(3)]


def test_a_hard_linked_output_is_replaced_with_one_warning(tmp_path, monkeypatch):
    """`out.png` also named `snapshot/out.png` (cp -al): the rename gave out.png a new file
    and left the other name with the old content, without a word. Kept (writing in place
    would let a kill leave half a file under both names), said once a run: the second such
    file says nothing more."""
    monkeypatch.setattr(io, "_hard_link_warned", False)
    (tmp_path / "snapshot").mkdir()
    for name in ("a.npy", "b.npy"):
        io.save(tmp_path / name, np.zeros(3))
        os.link(tmp_path / name, tmp_path / "snapshot" / name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        io.save(tmp_path / "a.npy", np.ones(3))
        io.save(tmp_path / "b.npy", np.ones(3))
    assert [str(w.message) for w in caught] == [
        f"{tmp_path / 'a.npy'} has 1 other hard link(s): it is replaced by a new file "
        "(written whole, then renamed into place), and the other names keep the old content; "
        "said once, for every file this run replaces"]
    for name in ("a.npy", "b.npy"):
        assert np.load(tmp_path / name).tolist() == [1, 1, 1]
        assert np.load(tmp_path / "snapshot" / name).tolist() == [0, 0, 0]
        assert os.stat(tmp_path / name).st_nlink == 1
    assert not Path(tmp_path / "snapshot").joinpath("c").exists()


def test_a_hard_link_warning_made_an_error_refuses_every_such_file(tmp_path, monkeypatch):
    """With the warning made an error (`warnings.simplefilter("error")`), the first hard-linked
    file was refused, and the "once a run" flag, set before the warning, let the second be
    replaced without a word (its snapshot's link broken)."""
    from wgpu_il import WgpuIlWarning

    monkeypatch.setattr(io, "_hard_link_warned", False)
    (tmp_path / "snapshot").mkdir()
    for name in ("a.npy", "b.npy"):
        io.save(tmp_path / name, np.zeros(3))
        os.link(tmp_path / name, tmp_path / "snapshot" / name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in ("a.npy", "b.npy"):
            with pytest.raises(WgpuIlWarning, match="other hard link"):
                io.save(tmp_path / name, np.ones(3))
    for name in ("a.npy", "b.npy"):
        assert np.load(tmp_path / name).tolist() == [0, 0, 0]
        assert os.stat(tmp_path / name).st_nlink == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npy", "b.npy", "snapshot"]


def test_the_hard_link_warning_is_said_once_a_run_of_several_processes(tmp_path, monkeypatch,
                                                                         capsys):
    """Each batch worker warns of its own first hard-linked file, another path each: the
    batch process said every distinct text once, so a run of N workers said "said once" N
    times. It says it by `once_as` now (the flag reset here: another process's first)."""
    from wgpu_il.core.messages import cli_session

    (tmp_path / "snapshot").mkdir()
    for name in ("a.npy", "b.npy"):
        io.save(tmp_path / name, np.zeros(3))
        os.link(tmp_path / name, tmp_path / "snapshot" / name)
    with cli_session():
        for name in ("a.npy", "b.npy"):
            monkeypatch.setattr(io, "_hard_link_warned", False)
            io.save(tmp_path / name, np.ones(3))
    said = [line for line in capsys.readouterr().err.splitlines() if "hard link" in line]
    assert said == [f"wgpu-il: warning: {tmp_path / 'a.npy'} has 1 other hard link(s): it is "
                    "replaced by a new file (written whole, then renamed into place), and the "
                    "other names keep the old content; said once, for every file this run "
                    "replaces"]


def test_an_exported_scene_keeps_the_replaced_files_permissions(tmp_path):
    """`wgpu-il export-scene` (scenes/export.py) writes its own temporary (os.open 0666 less
    the umask) and renamed it over a `chmod 600` scene.glb: it came back 644."""
    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.scenes.export import export_gltf

    target = tmp_path / "scene.glb"
    export_gltf(builtin_scene("cornell"), target)
    os.chmod(target, 0o600)
    export_gltf(builtin_scene("cornell"), target)
    assert mode(target) == 0o600 and sorted(tmp_path.iterdir()) == [target]


@pytest.mark.parametrize("code, fails", [(28, "no space left on the device"), (5, "input/output"),
                                         (22, None), (38, None)])
def test_what_fsync_raises_fails_the_write_unless_the_disk_cannot_sync(tmp_path, monkeypatch,
                                                                        code, fails):
    """ENOSPC (NFS may report a full disk only at fsync) or EIO from the file's fsync fails the
    write in one line, the old file untouched and no temporary left; EINVAL or ENOSYS (a file
    system that cannot sync, some FUSE mounts) is no reason to refuse a write that worked."""
    import errno

    target = tmp_path / "a.npy"
    io.save(target, np.zeros(3))

    def fsync(fd):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(os, "fsync", fsync)
    if fails:
        with pytest.raises(io.OutputError, match=f"cannot write {target}: {fails}"):
            io.save(target, np.ones(3))
        assert np.load(target).tolist() == [0, 0, 0]
    else:
        assert code in (errno.EINVAL, errno.ENOSYS)
        io.save(target, np.ones(3))
        assert np.load(target).tolist() == [1, 1, 1]
    assert sorted(tmp_path.iterdir()) == [target] and io.live_temporaries() == []


def test_a_replaced_write_only_file_is_replaced_by_its_owner():
    """The replaced file's mode was given to the temporary before it was opened to be synced:
    replacing an output of mode 0200 (or 0) failed "permission denied" for anyone but root.
    Run as an unprivileged user (nobody, through setpriv: the tests run as root here)."""
    import shutil
    import subprocess
    import sys

    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and setpriv to run a write as an unprivileged user")
    import tempfile

    # (pytest's tmp_path lies in a folder only root may enter)
    folder = Path(tempfile.mkdtemp(prefix="wgpu-il-nobody-"))
    os.chmod(folder, 0o755)
    os.chown(folder, 65534, 65534)
    script = ("import os, sys, numpy as np\n"
              f"sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})\n"
              "from wgpu_il.output import files as io\n"
              f"p = {str(folder / 'a.npy')!r}\n"
              "io.save(p, np.zeros(3)); os.chmod(p, 0o200)\n"
              "io.save(p, np.ones(3)); print(oct(os.stat(p).st_mode & 0o777))\n")
    try:
        done = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups",
                               sys.executable, "-c", script], capture_output=True, text=True,
                              timeout=120)
    finally:
        shutil.rmtree(folder)
    assert done.returncode == 0 and done.stdout.strip() == "0o200", done.stderr[-500:]
