"""DIR/manifest.jsonl: one JSON line per finished (or failed) job, appended as jobs end.

Only the batch's main process writes it, one line per `os.write` on an O_APPEND descriptor, so
a kill leaves at most one cut-off last line; reading skips such a line and a resumed batch first
rewrites the file without it (atomically). The last record of a job id wins.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

from ..output import files as io
from .spec import Job

MANIFEST = "manifest.jsonl"
#: held (flock) by the batch writing DIR; on Ray it also carries the batch's token, which each
#: actor reads back to prove it sees the same folder (shared storage)
LOCK = "manifest.lock"
REVISION_ENV = "WGPU_IL_REVISION"


def read_records(path: Path) -> tuple[list[dict], int]:
    """The manifest's records in file order, and the number of unreadable (cut-off) lines."""
    records, bad, _ = _parse(path)
    return records, len(bad)


def _parse(path: Path) -> tuple[list[dict], list[int], int | None]:
    """(records in file order, the numbers of the lines that are no record, the number of the
    last line if it is cut short: no newline after it, as a kill in the middle of a write
    leaves it). Read line by line: a million jobs' manifest is ~2.5 GB, which a read of the
    whole text held twice (the text and its lines) beside the records."""
    if not path.is_file():
        return [], [], None
    records, bad, number, line = [], [], 0, "\n"
    try:
        with open(path, errors="replace", newline="\n") as f:
            for number, line in enumerate(f, 1):  # noqa: B007 — the last is wanted after
                if line.strip():
                    _take(line, number, records, bad)
    except OSError as e:  # an unreadable manifest was an internal PermissionError
        raise io.OutputError(f"cannot read {path}: {io.os_error_text(e)}; the batch needs to "
                             "read its manifest to resume: fix its permissions, or give "
                             "another --out") from None
    return records, bad, None if line.endswith("\n") else number


def _take(line: str, number: int, records: list, bad: list) -> None:
    """The record of manifest line `number`, or its number among the bad ones."""
    try:
        record = json.loads(line)
    except json.JSONDecodeError:
        bad.append(number)
        return
    # a job id that is no string (a hand-edited or foreign line) is not one of ours: it met
    # a dict's hash as "internal error: TypeError: unhashable type: 'list'"
    if isinstance(record, dict) and isinstance(record.get("job"), str):
        records.append(record)
    else:
        bad.append(number)


def latest_by_job(records: list[dict]) -> dict[str, dict]:
    latest = {}
    for record in records:
        latest[record["job"]] = record
    return latest


def scene_changed(job: Job, record: dict) -> bool:
    """The job's scene file is not what it was when `record`'s job was rendered (records
    made before scene digests were recorded say nothing)."""
    return "scene_sha256" in record and record["scene_sha256"] != job.scene_sha256


def is_complete(job: Job, record: dict | None, out_dir: Path) -> bool:
    """The job is done: its last record says so for the same job key (what it renders), and
    every file it lists is there with the recorded size."""
    if not record or record.get("status") != "done" or record.get("key") != job.key:
        return False
    if scene_changed(job, record):
        return False
    files = record.get("files") or {}
    if not isinstance(files, dict) or sorted(files) != sorted(o.filename for o in job.outputs):
        return False
    folder = Path(out_dir) / job.id
    for name, info in files.items():
        path = folder / name
        # (a line whose file entry is no mapping is not a record this batch wrote: render)
        try:
            if (not isinstance(info, dict) or not path.is_file()
                    or path.stat().st_size != info.get("bytes")):
                return False
        except OSError:  # an unreadable job folder was an internal PermissionError: render,
            return False  # and the job's write says what is wrong with the folder
    return True


class Manifest:
    def __init__(self, out_dir: Path):
        """Read DIR's manifest; made under the batch's lock (run._lock), so that no writer
        but a dead one can have left the manifest's own temporaries: they are removed (a
        kill in the middle of a rewrite below, or of keep_only's, left one beside it, as big
        as the manifest: 2.5 GB for a million jobs, which no later run took away)."""
        self.path = Path(out_dir) / MANIFEST
        for stale in Path(out_dir).glob(io.temporary_glob(MANIFEST)):
            stale.unlink(missing_ok=True)
        records, bad, cut = _parse(self.path)
        foreign = [n for n in bad if n != cut]
        if foreign:
            # only a cut-off last line is what a kill leaves; anything else is no line this
            # batch wrote (another tool's manifest.jsonl in --out, a hand edit), and the
            # rewrite below deleted it without a word
            raise io.OutputError(
                f"{self.path} has {len(foreign)} line(s) that are no batch record (line "
                f"{foreign[0]} first): it is not a wgpu-il batch manifest or was edited; give "
                "another --out, or remove those lines")
        if bad or cut is not None:
            # a kill cut the last line short: keep the whole ones, atomically. A whole last
            # record without its newline (a kill between the writes of a short write, an
            # editor) is rewritten too: the next record appended was glued to it, and that
            # line, no longer the last, stopped every later run as "no batch record"
            with io.atomic_path(self.path) as tmp:
                Path(tmp).write_text("".join(json.dumps(r) + "\n" for r in records))
        self.records = latest_by_job(records)
        self.dropped_lines = len(bad)
        self._fd = None

    def keep_only(self, job_ids) -> None:
        """Rewrite the manifest (atomically) without the lines of jobs not in `job_ids`."""
        keep = set(job_ids)
        records, _ = read_records(self.path)
        with io.atomic_path(self.path) as tmp:
            Path(tmp).write_text("".join(json.dumps(r) + "\n" for r in records
                                         if r["job"] in keep))
        self.records = {job: r for job, r in self.records.items() if job in keep}

    def open(self):
        """The manifest opened for its records before any job renders: one that cannot be
        written (read-only, a folder in its place) stopped the batch at the first record,
        after that job's files had replaced the ones there."""
        if self._fd is None:
            try:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            except OSError as e:
                raise io.OutputError(f"cannot write {self.path}: {io.os_error_text(e)}; nothing "
                                     "was rendered: fix it, or give another --out") from None

    def append(self, record: dict):
        """One line for `record`. A full disk or a lost permission is one line naming the
        manifest (it was "internal error: OSError: [Errno 28]"), and a short write is carried
        on, not left as half a line that the next line would be glued to."""
        line = memoryview((json.dumps(record) + "\n").encode())
        try:
            if self._fd is None:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            while line:
                line = line[os.write(self._fd, line):]
        except OSError as e:
            raise io.OutputError(
                f"cannot record job {record['job']} in {self.path}: {io.os_error_text(e)}; the "
                "jobs recorded before it are kept (a line cut short is dropped by the next "
                "run): make room or fix the folder and run the same command again") from None
        self.records[record["job"]] = record

    def close(self):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def revision(root: Path | None = None) -> str:
    """WGPU_IL_REVISION, else `git describe` of the source tree, else the package version."""
    if os.environ.get(REVISION_ENV):
        return os.environ[REVISION_ENV]
    root = Path(__file__).resolve().parents[2] if root is None else Path(root)
    if not (root / ".git").exists() or not (root / "wgpu_il").is_dir():
        # installed (site-packages): git would describe whatever repository holds the
        # environment (a project's .venv), and the manifest would name its commit as ours
        from .. import __version__

        return f"wgpu_il {__version__}"
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=root, check=False,
                             capture_output=True, text=True, timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    from .. import __version__

    return f"wgpu_il {__version__}"


#: what a job id or a file name the manifest lists may be before a rerun removes it: a
#: manifest is a text file anyone can edit, and "../x" there must not reach outside DIR
_SAFE_NAME = re.compile(r"^(?!\.\.?$)[A-Za-z0-9_.\-]+$")


def recorded_names(value) -> set[str]:
    """The file names a record's `files` (a mapping) or `outputs` (a list) hold; nothing for
    anything else (a hand-edited line)."""
    if not isinstance(value, (dict, list)):
        return set()
    return {name for name in value if isinstance(name, str)}


def remove_job_files(out_dir: Path, record: dict, names=None) -> int:
    """Remove the files `record` lists (or those of `names` among them) and their temporaries
    from its job's folder, then the folder if nothing else is left in it; the number removed.
    Names that could leave DIR (a hand-edited manifest) are left alone, and so is a job folder
    that is a symbolic link (a batch makes real folders: one linked elsewhere is the user's,
    and `--update` removed the files listed inside its target, outside DIR)."""
    job = record.get("job")
    if not isinstance(job, str) or not _SAFE_NAME.match(job):
        return 0
    folder = Path(out_dir) / job
    if folder.is_symlink():
        return 0
    listed = recorded_names(record.get("files")) | recorded_names(record.get("outputs"))
    wanted = listed if names is None else listed & set(names)
    removed = 0
    for name in wanted:
        if not isinstance(name, str) or not _SAFE_NAME.match(name):
            continue
        paths = [folder / name] + sorted(folder.glob(io.temporary_glob(name)))
        for path in paths:
            if path.is_file() or path.is_symlink():
                _remove(path.unlink, path)
                removed += 1
    if names is None and folder.is_dir() and not any(folder.iterdir()):
        _remove(folder.rmdir, folder)
    return removed


def _remove(remove, path: Path) -> None:
    """`remove()` of `path`; an OSError (a read-only job folder) is one line, before the
    manifest is rewritten (it was an internal PermissionError), so a rerun finds the same jobs
    to remove."""
    try:
        remove()
    except OSError as e:
        raise io.OutputError(f"--update cannot remove {path}: {io.os_error_text(e)}; the jobs of "
                             "the other spec stay listed until it can: fix the folder and run "
                             "the same command again") from None
