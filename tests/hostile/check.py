"""What counts as a clean outcome for a hostile case (shared by the tests and the report)."""

from __future__ import annotations

import re

ERROR_LINE = re.compile(r"^wgpu-il( [\w-]+)?: error: \S")
WARNING_LINE = re.compile(r"^wgpu-il: warning: \S")
#: Darkest mean an "ok" case's PNG may have: the Cornell box at 64² averages ~40-60 (8-bit).
NOT_BLACK = 2.0


def problems(case, record: dict) -> list[str]:
    """Everything wrong with `record` (the driver's result for `case`); [] when clean."""
    found = []
    code, err = record["code"], record["stderr"]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if record.get("escaped"):
        found.append(f"escaped main(): {record['escaped'].strip().splitlines()[-1]}")
    if "Traceback" in err or "Exception ignored" in err:
        found.append("a traceback on stderr")
    if "internal error" in err:
        found.append("an unforeseen exception (internal error)")
    if record["leftovers"] or record["registered"]:
        found.append(f"temporary files left: {record['leftovers'] or record['registered']}")
    expect = case.expect
    if expect == "any":
        expect = "ok" if code == 0 else "error"
    warnings = [ln for ln in lines if WARNING_LINE.match(ln)]
    others = [ln for ln in lines if not WARNING_LINE.match(ln)]
    if expect in ("error", "usage"):
        if code != 1:  # bad input of every kind exits 1 (core.messages.OneLineParser says why)
            found.append(f"exit {code}, expected 1")
        if expect == "usage" and "--help" not in err:
            found.append("a usage error that does not name --help")
        if len(others) != 1 or not ERROR_LINE.match(others[0]):
            found.append(f"stderr is not one error line: {lines[:3]!r}")
        if any(len(ln) > 700 for ln in lines):
            found.append("a message line longer than 700 characters")
        if any("encountered in" in ln for ln in lines):
            found.append("a numpy floating-point warning reached the user")
        if case.says and case.says not in err:
            found.append(f"the message does not say {case.says!r}")
        if record["output"] not in ("untouched", "n/a", "absent"):
            found.append(f"the existing output was {record['output']}")
        if case.output and record["output"] == "absent":
            found.append("the existing output was removed")
        if record["stdout"].startswith("wrote"):
            found.append("claims to have written a file")
    else:  # "ok"
        if code != 0:
            found.append(f"exit {code}, expected 0: {lines[:2]!r}")
        if others:
            found.append(f"stderr has non-warning lines: {others[:2]!r}")
        if len(warnings) > 10:
            found.append(f"{len(warnings)} warning lines")
        state = record["output"]
        if code == 0 and state == "nonfinite":
            found.append("exit 0 with NaN or infinite pixels")
        elif code == 0 and state.startswith("image:") and float(state[6:]) < NOT_BLACK:
            found.append(f"the image is (nearly) black: mean {state[6:]}")
        elif code == 0 and state.startswith("video:") and int(state[6:]) < 1:
            found.append("the video holds no frame")
        elif code == 0 and case.output and not (state.startswith(("image:", "video:", "array:"))
                                                or state == "replaced"):
            found.append(f"no valid output: {state}")
    return found
