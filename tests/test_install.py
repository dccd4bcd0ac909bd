"""One install for everything a user expects (issue 17): the viewer window's dependencies are
core requirements, so `wgpu-il view` opens a window after the default install, with or without
the [view] extra's imgui panel."""

import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def core_requirements() -> set[str]:
    """Names of the installed wgpu_il's requirements that no extra guards."""
    names = set()
    for requirement in importlib.metadata.requires("wgpu_il") or []:
        if "extra ==" in requirement:
            continue
        names.add(re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0].lower().replace("_", "-"))
    return names


def test_window_and_progress_bar_dependencies_are_core():
    core = core_requirements()
    assert {"wgpu", "rendercanvas", "glfw", "tqdm"} <= core, core
    assert "imgui-bundle" not in core and "ray" not in core  # the HUD panel and Ray are extras


def test_default_install_opens_the_viewer_window(tmp_path):
    """`wgpu-il view` under Xvfb with imgui-bundle made unimportable (what a plain
    `pip install wgpu_il` has): the window opens, draws 6 frames with the text HUD, takes the
    screenshot and closes with status 0."""
    display = os.environ.get("DISPLAY")
    command = []
    if not display:
        if shutil.which("xvfb-run") is None:
            pytest.skip("no DISPLAY and no xvfb-run: install xvfb (bash setup.sh test does)")
        command = ["xvfb-run", "-a", "-s", "-screen 0 320x240x24 -nolisten tcp"]
    blocker = tmp_path / "no_imgui"
    blocker.mkdir()
    # sitecustomize runs at start-up: imgui_bundle then raises ImportError like a missing package
    (blocker / "sitecustomize.py").write_text("import sys\nsys.modules['imgui_bundle'] = None\n")
    script = Path(sys.executable).parent / "wgpu-il"  # the console script setup.sh installs
    entry = [str(script)] if script.is_file() else [sys.executable, "-m", "wgpu_il"]
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env["PYTHONPATH"] = os.pathsep.join([str(blocker), str(ROOT), env.get("PYTHONPATH", "")])
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    proc = subprocess.run(
        command + entry + ["view", "cornell", "--width", "96", "--height", "72", "--rsm-size", "64",
                           "--kernel", "5", "--scale", "1", "--frames", "6", "--screenshot",
                           "--screenshot-dir", str(tmp_path)],
        env=env, capture_output=True, text=True, timeout=180, cwd=tmp_path, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "needs rendercanvas" not in proc.stderr, proc.stderr
    assert "6 frames" in proc.stdout, proc.stdout
    import imageio.v3 as iio

    picture = iio.imread(tmp_path / "cornell-final-000.png")
    assert picture.shape == (72, 96, 3)
    assert picture.std() > 10 and len(np.unique(picture.reshape(-1, 3), axis=0)) > 50  # not blank


def test_readme_names_the_extra_its_mp4_example_needs():
    """The README's `animate ... -o sweep.mp4` example failed after the documented install
    (setup.sh installs [view], not [anim]) and the README did not say why; the extra's
    imageio-ffmpeg is a 29 MB wheel with its own ffmpeg binary, so it stays an extra and the
    example names it."""
    lines = (ROOT / "README.md").read_text().splitlines()
    (i,) = [i for i, line in enumerate(lines) if line.startswith("wgpu-il animate") and ".mp4" in line]
    j = i + 1  # the example's comment continues on lines that start with spaces and '#'
    while lines[j].lstrip().startswith("#") and lines[j].startswith(" "):
        j += 1
    comment = " ".join(lines[i:j])
    assert "[anim]" in comment, comment
    extras = importlib.metadata.metadata("wgpu_il").get_all("Provides-Extra")
    assert "anim" in extras and "imageio-ffmpeg" not in core_requirements()


def _pyproject() -> dict:
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_the_build_backend_floor_reads_the_license_field():
    """pyproject asked for setuptools>=68, but `license = "MIT"` (an SPDX string, PEP 639) is
    read from setuptools 77 on: `pip wheel --no-build-isolation .` with setuptools 65..76
    failed with "project.license must be valid exactly by one definition"."""
    project = _pyproject()
    assert isinstance(project["project"]["license"], str)
    (setuptools,) = [r for r in project["build-system"]["requires"] if r.startswith("setuptools")]
    floor = re.fullmatch(r"setuptools>=(\d+)(?:\.\d+)*", setuptools)
    assert floor and int(floor.group(1)) >= 77, setuptools


def test_the_license_the_package_declares_is_the_text_it_ships():
    """pyproject said `license = "MIT"` with no license text in the repository or the wheel
    (the MIT terms require the notice to go with every copy)."""
    project = _pyproject()["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n") and "Permission is hereby granted" in text


def test_wgpu_il_version_is_the_packages_version(capsys):
    """`wgpu-il --version` said "the following arguments are required: command", and the
    version was written twice (pyproject and wgpu_il.__version__): one now, shown by --version."""
    import wgpu_il
    from wgpu_il.cli import main

    project = _pyproject()["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert _pyproject()["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "wgpu_il.__version__"}
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"wgpu-il {wgpu_il.__version__}"
    assert importlib.metadata.version("wgpu_il") == wgpu_il.__version__


def _opened_package_data() -> set[str]:
    """What the code opens at run time, as paths inside the installed package (wgpu_il/...):
    each WGSL file a Python module names in a string, each `#include "..."` of a WGSL file, the
    light kinds' and structures' shaders (every file of wgsl/), and the fidelity references
    (`resources.files("wgpu_il.fidelity") / "references"`: every file there)."""
    shaders = {p.relative_to(ROOT / "wgsl").as_posix() for p in (ROOT / "wgsl").rglob("*.wgsl")}
    named = set()
    for source in (ROOT / "wgpu_il").rglob("*.py"):
        code = "\n".join(line.split("#", 1)[0] for line in source.read_text(encoding="utf-8").splitlines())
        named |= set(re.findall(r"[\"']((?:[\w]+/)*\w+\.wgsl)[\"']", code)) - {"wgpu_il.wgsl"}  # the package
    for wgsl in (ROOT / "wgsl").rglob("*.wgsl"):
        named |= set(re.findall(r'^\s*#include\s+"([^"]+)"', wgsl.read_text(encoding="utf-8"), re.M))
    assert len(named) > 30 and named <= shaders, named - shaders  # a named shader that is not there
    references = ROOT / "wgpu_il" / "fidelity" / "references"
    assert "references" in (ROOT / "wgpu_il" / "fidelity" / "reference.py").read_text(encoding="utf-8")
    return ({f"wgpu_il/wgsl/{s}" for s in shaders}
            | {p.relative_to(ROOT).as_posix() for p in references.iterdir() if p.is_file()})


def test_the_wheels_package_data_covers_every_file_the_code_opens():
    """Each shader and data file the code opens matches a [tool.setuptools.package-data]
    pattern of its package (a new wgsl/ subfolder, or a reference of another extension, would
    render from the checkout and fail from the wheel), and every subpackage is listed."""
    import glob

    tool = _pyproject()["tool"]["setuptools"]
    package_dir = tool.get("package-dir", {})

    def folder(package):
        return ROOT / package_dir[package] if package in package_dir else ROOT / package.replace(".", "/")

    shipped = set()
    for package, patterns in tool["package-data"].items():
        assert package in tool["packages"], package
        base = folder(package)
        for pattern in patterns:  # setuptools globs each pattern within the package's folder
            shipped |= {f"{package.replace('.', '/')}/{Path(m).as_posix()}"
                        for m in glob.glob(pattern, root_dir=base, recursive=True)}
    opened = _opened_package_data()
    assert opened - shipped == set()
    subpackages = {p.parent.relative_to(ROOT).as_posix().replace("/", ".")
                   for p in (ROOT / "wgpu_il").rglob("__init__.py")}
    assert subpackages - set(tool["packages"]) == set()


def test_bench_provenance_of_an_installed_package_is_its_version(tmp_path, monkeypatch):
    """bench and compare-shadows record `git rev-parse HEAD` of the folder above the package:
    installed in a project's .venv, that named the project's commit (and its dirt) as wgpu_il's
    revision. An installed package (no pyproject.toml beside it) records its version, as the
    batch manifest does."""
    import wgpu_il
    from wgpu_il.bench.provenance import git_revision

    monkeypatch.delenv("WGPU_IL_REVISION", raising=False)
    site = tmp_path / "project" / ".venv" / "lib" / "site-packages"
    (site / "wgpu_il").mkdir(parents=True)
    if shutil.which("git"):
        subprocess.run(["git", "init", "-q", str(tmp_path / "project")], check=True)
        subprocess.run(["git", "-C", str(tmp_path / "project"), "-c", "user.email=a@b", "-c", "user.name=a",
                        "commit", "-q", "--allow-empty", "-m", "the user's project"], check=True)
    assert git_revision(site) == {"revision": f"wgpu_il {wgpu_il.__version__}", "dirty": None,
                                  "from": "installed package"}
    assert git_revision(ROOT)["revision"] not in ("unknown", f"wgpu_il {wgpu_il.__version__}")  # a checkout


def test_the_readmes_extras_table_is_pyprojects():
    """The README named four of the seven extras in passing ([view], [anim], [reference],
    [distributed]) and no way to install the package outside setup.sh; its table now lists
    every extra with what it adds, as pyproject declares them."""
    extras = _pyproject()["project"]["optional-dependencies"]
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text.split("| extra | adds | for |", 1)[1].split("\n\n", 1)[0]
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `\[(\w+)\]` \| ([^|]+) \|", table, re.M)}
    assert sorted(rows) == sorted(extras)
    for name, adds in rows.items():
        if name == "test":
            continue
        listed = {a.strip().lower().replace("_", "-") for a in adds.split(",")}
        declared = {re.split(r"[\s<>=!~;\[]", r, maxsplit=1)[0].lower().replace("_", "-") for r in extras[name]}
        assert listed == declared - {"rendercanvas", "glfw"}, (name, listed, declared)  # those two are core


def test_every_extra_a_message_or_the_docs_name_is_pyprojects():
    """`pip install 'wgpu_il[X]'` in a message or a document installs X's extra: X is one of
    pyproject's, and where the message also names the package itself ("(or pip install
    DracoPy)"), that package is in X."""
    extras = {k: {re.split(r"[\s<>=!~;\[]", r, maxsplit=1)[0].lower().replace("_", "-") for r in v}
              for k, v in _pyproject()["project"]["optional-dependencies"].items()}
    files = [*(ROOT / "wgpu_il").rglob("*.py"), ROOT / "README.md", *(ROOT / "docs").glob("*.md"),
             *(ROOT / "examples").glob("*.py")]
    named, pairs = set(), []
    for path in files:
        text = " ".join(path.read_text(encoding="utf-8").split())
        named |= set(re.findall(r"wgpu_il\[(\w+)\]", text))
        # "pip install 'wgpu_il[gltf]' (or pip install DracoPy)", across a string split in two
        pairs += re.findall(r"wgpu_il\[(\w+)\]'[\s\"]*\(or pip install ([\w-]+)\)", text)
        # "pip install imageio-ffmpeg (or the package's extra: pip install 'wgpu_il[anim]')"
        pairs += [(x, p) for p, x in re.findall(
            r"pip install ([\w-]+) \(or the package's extra: pip install 'wgpu_il\[(\w+)\]'\)", text)]
    assert len(named) >= 6 and named <= set(extras), named - set(extras)
    assert len(pairs) >= 4 and [(x, p) for x, p in pairs if p.lower().replace("_", "-") not in extras[x]] == []
