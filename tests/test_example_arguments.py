"""The examples' own command lines follow `wgpu-il`'s rule for bad input: one line and exit
status 1 (wgpu_il/cli/script.py). `python examples/offscreen.py x.png abc`, `add_pass.py abc`
or `bounce2_fidelity_table.py --grid abc` were a ValueError's traceback (the last after the
GPU had started), `temporal_stability.py --frames 0` an AttributeError after rendering, and
the argparse examples' usage errors two lines and status 2."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: one bad argument for each example with a command line: each fails before any GPU work
BAD = {
    "offscreen.py": (["x.png", "abc"], "argument WIDTH: 'abc' is not a whole number"),
    "add_pass.py": (["24", "0"], "argument HEIGHT: must be at least 1, got 0"),
    "add_light_kind.py": (["abc"], "argument WIDTH: 'abc' is not a whole number"),
    "add_shadow_structure.py": (["-5"], "argument WIDTH: must be at least 1, got -5"),
    "bounce2_fidelity_table.py": (["--grid", "16,abc"], "argument --grid: 'abc' is not a whole number"),
    "fidelity_table.py": (["--quick", "--scens", "cornell"],
                          "unrecognized arguments: --scens cornell; did you mean --scenes?"),
    "temporal_stability.py": (["--frames", "0"], "argument --frames: must be at least 3, got 0"),
    "viewer.py": (["cornell", "extra"], "unrecognized arguments: extra"),
}


#: runs each example as `python examples/NAME.py ARGV` does (runpy, run_name "__main__") in one
#: child process, not in the test's: add_pass.py and its kin register their pass or kind on
#: import, which would stay in this process's registries. One child imports wgpu_il once (~1 s
#: on lavapipe's 2 cores; a process per example took ~4 s)
CHILD = """
import contextlib, io, json, runpy, sys, traceback
results = {}
for name, argv in json.loads(sys.argv[1]).items():
    sys.argv = [name, *argv]
    err, code = io.StringIO(), 0
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(err):
        try:
            runpy.run_path("examples/" + name, run_name="__main__")
        except SystemExit as e:
            code = e.code
        except BaseException:
            traceback.print_exc()
            code = "traceback"
    results[name] = [code, err.getvalue()]
print(json.dumps(results))
"""


def test_every_example_s_bad_argument_is_one_line_and_exit_status_1():
    assert set(BAD) == {p.name for p in (ROOT / "examples").glob("*.py")}, "a new example?"
    child = subprocess.run([sys.executable, "-c", CHILD,
                            json.dumps({name: argv for name, (argv, _) in BAD.items()})],
                           capture_output=True, text=True, cwd=ROOT, timeout=120,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert child.returncode == 0, child.stderr
    results = json.loads(child.stdout)
    for name, (_, message) in BAD.items():
        assert results[name] == [1, f"{name}: error: {message} (see {name} --help)\n"], (
            name, results[name])
