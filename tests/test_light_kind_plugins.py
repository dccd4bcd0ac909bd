"""A light kind installed as a package (the `wgpu_il.light_kinds` entry point): the command line
lists its --light form and renders it, a batch spec's mapping form renders in a spawned worker
process (which imports only installed kinds), and a plugin that fails to load is one line, exit
1. The package is a dist-info folder on PYTHONPATH whose entry point names a module that loads
examples/add_light_kind.py, as `pip install` of a real one would leave it."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "add_light_kind.py"
FORM = "linear-spot:PX,PY,PZ:TX,TY,TZ:INTENSITY[:CUTOFF_DEG[:BEAM_DEG]]"


def install(site: Path, name: str, entry_value: str, module_text: str | None = None) -> Path:
    """A package `name` whose entry point in wgpu_il.light_kinds is `entry_value`, and (given
    its text) the module the entry point names."""
    dist = site / f"{name.replace('-', '_')}-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[wgpu_il.light_kinds]\n{name} = {entry_value}\n")
    if module_text is not None:
        (site / f"{entry_value.split(':')[0]}.py").write_text(module_text)
    return site


LINEAR_SPOT_PLUGIN = f"""
import importlib.util, sys
spec = importlib.util.spec_from_file_location("add_light_kind", {str(EXAMPLE)!r})
module = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = module
spec.loader.exec_module(module)  # registers "linear-spot"
"""


def wgpu_il(site: Path, *args, cwd=None):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    return subprocess.run([sys.executable, "-m", "wgpu_il", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    return install(tmp_path_factory.mktemp("site"), "fake-linear-spot", "fake_linear_spot",
                   LINEAR_SPOT_PLUGIN)


def test_the_help_lists_an_installed_kinds_form(site):
    done = wgpu_il(site, "render", "--help")
    assert done.returncode == 0, done.stderr
    assert FORM in "".join(done.stdout.split())


@pytest.mark.gpu
def test_the_command_line_renders_an_installed_kind(site, tmp_path):
    """The Cornell box lit by a linear spot under its ceiling: lit, and no light where an
    unregistered type would have been refused."""
    out = tmp_path / "lit.npy"
    done = wgpu_il(site, "render", "cornell", "--light", "linear-spot:0,0.45,0:0,0,0:1.3:50:30",
                   "--width", "24", "--height", "24", "--rsm-size", "64", "--il", "off",
                   "-o", str(out))
    assert done.returncode == 0 and "warning" not in done.stderr, done.stderr
    assert np.load(out).mean() > 0.01
    bad = wgpu_il(site, "render", "cornell", "--light", "linear-spot:0,0.45,0:0,0,0:1.3:89",
                  "--width", "24", "--height", "24", "-o", str(tmp_path / "bad.npy"))
    assert bad.returncode == 1 and bad.stderr.count("\n") == 1, bad.stderr
    assert "linear spot angles must satisfy" in bad.stderr
    assert not (tmp_path / "bad.npy").exists()
    # without the package, the same option names every form it knows and exits 1
    plain = wgpu_il(tmp_path, "render", "cornell", "--light", "linear-spot:0,0.45,0:0,0,0:1.3",
                    "-o", str(tmp_path / "plain.npy"))
    assert plain.returncode == 1 and "is not of the form spot:" in plain.stderr
    assert "linear-spot" not in plain.stderr.split("is not of the form")[1]


@pytest.mark.gpu
def test_a_batch_worker_process_renders_an_installed_kind(site, tmp_path):
    """`--job-timeout` runs the one worker in a spawned process: it loads the installed kind
    itself, and its image is the in-process render of the same light."""
    spec = {"scenes": ["cornell"], "cameras": ["scene"], "outputs": ["color:npy"],
            "lights": [{"type": "linear-spot", "position": [0, 0.45, 0], "target": [0, 0, 0],
                        "intensity": 1.3, "cutoff_deg": 50, "color": [1, 0.9, 0.8]}],
            "settings": {"width": 24, "height": 24, "rsm_size": 64, "il": "off"}}
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    done = wgpu_il(site, "batch", str(path), "--out", str(tmp_path / "out"), "--workers", "1",
                   "--job-timeout", "120", "--no-progress")
    assert done.returncode == 0, done.stderr
    records = [json.loads(line) for line in (tmp_path / "out" / "manifest.jsonl").open()]
    assert [r["status"] for r in records] == ["done"]
    assert records[0]["light"] == {"type": "linear-spot", "position": [0.0, 0.45, 0.0],
                                   "target": [0.0, 0.0, 0.0], "intensity": 1.3,
                                   "cutoff_deg": 50.0, "color": [1.0, 0.9, 0.8]}
    color = np.load(tmp_path / "out" / records[0]["job"] / "color.npy")
    assert color.mean() > 0.01


def test_a_plugin_that_fails_to_load_is_one_line(tmp_path):
    site = install(tmp_path / "site", "fake-broken", "no_such_module_anywhere")
    done = wgpu_il(site, "render", "cornell", "-o", str(tmp_path / "o.png"))
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith(
        "wgpu-il: error: light kind plugin 'fake-broken' = 'no_such_module_anywhere' (package "
        "fake-broken) failed to load: ModuleNotFoundError: No module named "
        "'no_such_module_anywhere'; fix or uninstall it"), done.stderr
    assert not (tmp_path / "o.png").exists()


#: the example's kind, unregistered again: the entry point itself must give it
UNREGISTERED = LINEAR_SPOT_PLUGIN + """
from wgpu_il.lights.kinds import unregister_light_kind
unregister_light_kind(module.LINEAR_SPOT)
"""


@pytest.mark.parametrize("entry, text, says", [
    # review 12: each was passed over in silence, and its lights were 'not of the form'
    ("plugin_spec:SPEC", UNREGISTERED + "SPEC = module.SPEC\n",
     "failed to load: TypeError: it names a LightSpec, not a LightKind: an entry point names a "
     "module that registers its kinds, a LightKind, or a function that registers or returns "
     "them; fix or uninstall it"),
    ("plugin_text:KIND", UNREGISTERED + "KIND = 'linear-spot'\n",
     "failed to load: TypeError: it names a str, not a LightKind"),
    ("plugin_returns:kinds", UNREGISTERED + "def kinds():\n    return {'a': 1}\n",
     "failed to load: TypeError: its function kinds() returned a dict, not a LightKind"),
    # review 12: a module that ends the process when imported ended the command silently, 3
    ("plugin_exits", "raise SystemExit(3)\n", "failed to load: SystemExit: 3; fix or uninstall"),
    ("plugin_clash", UNREGISTERED + "import dataclasses\nfrom wgpu_il.lights.kinds import "
     "register_light_kind\nregister_light_kind(dataclasses.replace(module.LINEAR_SPOT, "
     "spec=dataclasses.replace(module.SPEC, type='SPOT')))\n",
     "failed to load: ValueError: light kind 'linear-spot': the light spec type 'SPOT' is taken"),
])
def test_an_entry_point_that_gives_no_light_kind_is_one_line(tmp_path, entry, text, says):
    site = install(tmp_path / "site", "fake-odd", entry, text)
    done = wgpu_il(site, "render", "--help")
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith(f"wgpu-il: error: light kind plugin 'fake-odd' = {entry!r} "
                                  "(package fake-odd) "), done.stderr
    assert says in done.stderr, done.stderr


@pytest.mark.parametrize("entry, text", [
    ("plugin_kind:LINEAR_SPOT", UNREGISTERED + "LINEAR_SPOT = module.LINEAR_SPOT\n"),
    ("plugin_returns:kinds", UNREGISTERED + "def kinds():\n    return [module.LINEAR_SPOT]\n"),
    ("plugin_registers:add", UNREGISTERED + "def add():\n    from wgpu_il.lights.kinds import "
     "register_light_kind\n    register_light_kind(module.LINEAR_SPOT)\n"),
])
def test_an_entry_point_may_name_a_kind_or_a_function(tmp_path, entry, text):
    """A LightKind, a function that returns its kinds (review 12: they were dropped) and one
    that registers them: the help lists the kind's form."""
    site = install(tmp_path / "site", "fake-kind", entry, text)
    done = wgpu_il(site, "render", "--help")
    assert done.returncode == 0, done.stderr
    assert FORM in "".join(done.stdout.split())


def test_a_failed_plugin_fails_every_later_load_too(tmp_path):
    """run_batch() again in the same process (a notebook): the plugins after the one that
    failed never loaded, so the failure is said again (review 12: it went on without them)."""
    site = install(tmp_path / "site", "fake-broken", "no_such_module_anywhere")
    code = ("from wgpu_il.lights.kinds import load_light_kind_plugins\n"
            "for _ in range(2):\n"
            "    try:\n        load_light_kind_plugins()\n"
            "    except Exception as e:\n        print(type(e).__name__, e)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)
    lines = done.stdout.splitlines()
    assert len(lines) == 2 and lines[0] == lines[1], done.stdout + done.stderr
    assert lines[0].startswith("WgpuIlError light kind plugin 'fake-broken'")


def test_a_second_command_in_one_process_skips_the_plugin_loading_session(monkeypatch, capsys):
    """main() loads the plugins under run_safely once a process: a later main() (the tests',
    the hostile-case drivers') runs only its command's session, and one full gc.collect() (the
    empty loading session's took ~50-180 ms a command). A failed load is still said by every
    later command, in one line."""
    import gc

    from wgpu_il.cli import main
    from wgpu_il.lights import kinds

    assert main(["render", "cornell", "--width", "0"]) == 1  # loaded here, if not before
    assert kinds.light_kind_plugins_loaded()
    collections = []
    real = gc.collect
    monkeypatch.setattr(gc, "collect", lambda *a: collections.append(a) or real(*a))
    assert main(["render", "cornell", "--width", "0"]) == 1
    assert len(collections) == 1
    capsys.readouterr()
    monkeypatch.setattr(kinds, "_plugin_failure", "light kind plugin 'x' failed to load: E")
    for _ in range(2):
        assert main(["render", "cornell", "--width", "0"]) == 1
        assert capsys.readouterr().err == "wgpu-il: error: light kind plugin 'x' failed to load: E\n"
