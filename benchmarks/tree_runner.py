"""Run a benchmark's child script inside another source tree (an A/B of two revisions on one
warm machine): the tree first on PYTHONPATH, the checkout this script runs from dropped, and
the child's JSON lines back as rows tagged with the tree's name. before_after.py and
far_field_ab.py share it."""

from __future__ import annotations

import json
import os
import subprocess
import sys


def run_in_tree(name: str, folder: str, child: str, args, timeout: float) -> list[dict]:
    """`child` (Python source; argv[1] is `args` as JSON) run in `folder`: its stdout lines
    that start with "{" as dicts, each with "tree": `name`. A failed child exits this script
    with its last stderr line."""
    env = dict(os.environ)
    others = [p for p in env.get("PYTHONPATH", "").split(os.pathsep)
              if p and os.path.abspath(p) != os.path.abspath(os.getcwd())]
    env["PYTHONPATH"] = os.pathsep.join([os.path.abspath(folder), *others])
    out = subprocess.run([sys.executable, "-c", child, json.dumps(args)], cwd=folder, env=env,
                         capture_output=True, text=True, timeout=timeout)
    if out.returncode != 0:
        raise SystemExit(f"{name}: exit {out.returncode}: {out.stderr.strip().splitlines()[-1:]}")
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    for row in rows:
        row["tree"] = name
    return rows
