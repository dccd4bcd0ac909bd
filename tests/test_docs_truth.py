"""What the README and docs/ name exists (audit 11, G): docs/ARCHITECTURE.md had a light kind
define `shadow_texel_world`, which no light's WGSL defines, and a new setting's CLI option
written in "cli.py", which is no file (the option is generated from the field); the render
options' --shadows help described five of its nine choices."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_every_python_file_the_docs_name_exists():
    present = {p.name for d in ("wgpu_il", "tests", "examples", "benchmarks")
               for p in (ROOT / d).rglob("*.py")}
    named = {(doc.name, m) for doc in DOCS
             for m in re.findall(r"[A-Za-z0-9_/.-]+\.py\b", doc.read_text(encoding="utf-8"))}
    assert {(doc, m) for doc, m in named if Path(m).name not in present} == set()


def test_every_file_path_the_docs_name_is_that_path():
    """The check above matches names only: after the package moved into folders by role, a
    `wgpu_il/messages.py` (now core/messages.py) would pass it. A path with a folder names a
    file at that path from the repository, wgpu_il/, wgsl/ or one of the package's folders
    (a table row's `structures/bvh.py` under passes/)."""
    bases = [ROOT, ROOT / "wgpu_il", ROOT / "wgsl",
             *(p for p in (ROOT / "wgpu_il").iterdir() if p.is_dir())]
    missing = [(doc.name, m) for doc in DOCS
               for m in sorted(set(re.findall(r"(?<![\w/.-])((?:[\w-]+/)+[\w-]+\.(?:py|wgsl))\b",
                                              doc.read_text(encoding="utf-8"))))
               if not any((base / m).is_file() for base in bases)]
    assert missing == []


def test_the_light_kind_functions_the_architecture_names_are_each_kinds():
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    section = text.split("## How to add a light kind", 1)[1].split("\n## ", 1)[0]
    listed = section.split("the functions", 1)[1].split("The passes", 1)[0]
    functions = re.findall(r"`(\w+)`", re.sub(r"\([^)]*\)", "", listed))  # not the asides
    assert "cone_falloff" in functions and "shadow_segment_end" in functions
    from wgpu_il.gpu import shaders

    for wgsl in sorted((ROOT / "wgsl" / "lights").glob("*.wgsl")):  # with its includes
        source = shaders.load(f"lights/{wgsl.name}")
        defined = set(re.findall(r"^fn (\w+)\(", source, re.M))
        assert set(functions) <= defined, (wgsl.name, set(functions) - defined)


def test_the_shadows_help_names_every_choice():
    from wgpu_il.settings import choices, field

    help_text = field("shadows").metadata["help"]
    missing = [c for c in choices("shadows") if not re.search(rf"(?<![\w-]){re.escape(c)}(?![\w-])",
                                                                help_text)]
    assert missing == []


def test_the_docs_name_the_default_structure_and_the_grids_automatic_size():
    """docs/SHADOW_STRUCTURES.md called `grid` "the default, everywhere" (the default is `auto`,
    which takes the BVH for dense scenes), and docs/PIPELINE.md gave the grid a default N of
    64 (32 on lavapipe), the occupancy grid's, not the grid's automatic size."""
    from wgpu_il.passes.structures import base
    from wgpu_il.settings import RenderSettings

    text = (ROOT / "docs" / "SHADOW_STRUCTURES.md").read_text(encoding="utf-8")
    section = text.split("\n## Which structure when\n", 1)[1].split("\n## ", 1)[0]
    assert re.findall(r"\*\*`([\w-]+)`, the default", section) == [RenderSettings().shadows]
    auto = (f"{base.AUTO_GRID_PER_CBRT:g}·∛(blocker triangles) within {base.AUTO_GRID_MIN}…"
            f"{base.AUTO_GRID_MAX}, {base.AUTO_GRID_MIN}…{base.AUTO_GRID_MAX_CPU} on")
    pipeline = (ROOT / "docs" / "PIPELINE.md").read_text(encoding="utf-8")
    grid = pipeline.split("## Indirect shadows: 3D grid of triangle lists", 1)[1].split("\n- Buffers", 1)[0]
    assert auto in " ".join(grid.split())


def test_the_batch_docs_table_has_every_spec_key():
    """docs/BATCH.md's key table left out `name`, which examples/batch_cornell.json uses."""
    from wgpu_il.batch.spec import TOP_KEYS

    text = (ROOT / "docs" / "BATCH.md").read_text(encoding="utf-8")
    table = text.split("| key | meaning |", 1)[1].split("\n\n", 1)[0]
    assert sorted(re.findall(r"^\| `(\w+)` \|", table, re.M)) == sorted(TOP_KEYS)


def test_the_temporal_stability_example_labels_each_case_by_what_it_renders(gpu):
    """examples/temporal_stability.py labelled its default case "kernel K=15 L=2 R=256
    (defaults)" and "cornell, kernel (defaults), shadows=..." after the default became the
    hybrid gather at L=1: its table named the wrong gather."""
    import importlib.util

    from wgpu_il.settings import RenderSettings

    spec = importlib.util.spec_from_file_location("temporal_stability",
                                                  ROOT / "examples" / "temporal_stability.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    for label, scene, settings, _ in example.CASES + example.shadow_cases():
        s = RenderSettings(**settings)
        assert label.startswith(f"{scene}, il={s.il} K={s.kernel} L={s.vpl_map_level} "
                                f"R={s.rsm_size} ("), label
    result = example.measure("cornell", {"rsm_size": 32, "kernel": 3}, frames=3, size=(32, 24))
    assert result["indirect"] and all(r["mean"] > 0 for r in result["indirect"].values())


def test_the_readmes_python_api_block_runs_as_written(gpu):
    """The README's Python API example, at 32×24 instead of 640×512: every name it uses
    exists and every buffer it reads is there (the audit ran it by hand)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## Python API", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert "Renderer(640, 512" in block
    namespace: dict = {}
    exec(compile(block.replace("Renderer(640, 512", "Renderer(32, 24"), "README.md", "exec"),
         namespace)
    frame = namespace["frame"]
    assert frame.color.shape == (24, 32, 3) and frame.image.dtype.name == "uint8"
    assert {"gbuffer", "rsm", "frame"} <= set(frame.timings) or not frame.timings


def test_arrays_are_compared_by_identity_as_the_docs_say(gpu):
    """README and ARCHITECTURE said the upload compares the scene's arrays every frame "since
    arrays may be edited in place", but vertex arrays and textures are compared by identity:
    an edit in place of a mesh's positions rendered the old geometry without a word. Now the
    upload marks them read-only (the edit fails at its line), as the README says, and a new
    array is seen."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert "compared by identity, not content" in readme
    assert "Once uploaded they are read-only, so an edit in place fails at its own line" in readme
    renderer = Renderer(32, 24, il="kernel", shadows="off", rsm_size=32, kernel=3)
    scene = builtin_scene("cornell")
    before = renderer.render(scene, buffers=()).color
    box = scene.meshes[5]
    with pytest.raises(ValueError, match="read-only"):
        box.positions[:] += np.float32([0.1, 0.0, 0.0])  # in place: refused, not ignored
    np.testing.assert_array_equal(renderer.render(scene, buffers=()).color, before)
    box.positions = box.positions + np.float32([0.1, 0.0, 0.0])  # a new array: seen
    assert not np.array_equal(renderer.render(scene, buffers=()).color, before)


def _shell_commands(text: str) -> list[str]:
    """The `wgpu-il ...` lines of a document's shell blocks (``` or ```sh fences; not python),
    continuations joined, comments cut."""
    commands, blocks, fence = [], [], None
    for line in text.splitlines():
        if line.startswith("```"):
            if fence is None:
                fence = line.strip()
                blocks.append([])
            else:
                fence = None
        elif fence in ("```", "```sh", "```bash"):
            blocks[-1].append(line)
    for lines in blocks:
        for line in "\n".join(lines).replace("\\\n", " ").splitlines():
            line = line.split(" #", 1)[0].strip()
            if line.startswith("wgpu-il "):
                commands.append(line)
    return commands


def _parse(argv: list[str]):
    """The command line's parse of argv: its namespace, or the exit status and the error."""
    import contextlib
    import io

    from wgpu_il.cli.parser import build_parser

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            return build_parser().parse_args(argv), None
        except SystemExit as e:
            return None, (e.code, err.getvalue().strip())


def test_every_command_in_the_docs_shell_blocks_parses():
    """A command with an option its subcommand lacks, or a value out of its choices, fails as
    written: every `wgpu-il` line of a shell block in the README and docs/ parses (`--help`
    lines exit 0; a synopsis with [OPTIONAL] parts is not a command)."""
    import shlex

    bad = []
    for doc in DOCS:
        commands = _shell_commands(doc.read_text(encoding="utf-8"))
        assert commands or doc.name in ("ARCHITECTURE.md", "PIPELINE.md", "VPL_FORM_FACTOR.md"), doc
        for command in commands:
            if " [" in command:
                continue  # a synopsis: `wgpu-il render [SCENE] [-o OUT.png|.exr|.npy]`
            parsed, failed = _parse(shlex.split(command)[1:])
            if failed and not (failed[0] == 0 and "--help" in command):
                bad.append((doc.name, command, failed))
    assert bad == []


def test_every_option_the_docs_give_a_subcommand_is_one_of_its_options():
    """Inline `wgpu-il SUB ... --option` spans too: each option is SUB's."""
    import argparse

    from wgpu_il.cli.parser import build_parser

    subparsers = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    options = {name: {o for a in p._actions for o in a.option_strings}
               for name, p in subparsers.choices.items()}
    wrong = []
    for doc in DOCS:
        text = doc.read_text(encoding="utf-8")
        for command in re.findall(r"`(wgpu-il [^`]+)`", text) + _shell_commands(text):
            words = command.split()
            if words[1] not in options:
                continue  # prose such as `wgpu-il render: error: ...`
            wrong += [(doc.name, words[1], w) for w in words[2:]
                      if re.fullmatch(r"--[a-z][a-z0-9-]*", w) and w not in options[words[1]]]
    assert wrong == []


def test_the_readmes_scene_list_is_the_built_in_scenes():
    """The README's render line listed cornell, occluder and cornell_lamp of the five."""
    from wgpu_il.scenes.builtins import BUILTIN_SCENES

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    line = text.split("# SCENE: ", 1)[1].split("\n# SCENE", 1)[0].split("wgpu-il render cornell", 1)[0]
    listed = re.findall(r"\b(\w+)(?:\[:N\])?[,)]", " ".join(line.replace("#", " ").split()))
    assert sorted(listed) == sorted(BUILTIN_SCENES)


def _readme_table(heading: str) -> list[list[str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text.split(heading, 1)[1].split("\n\n", 1)[0]
    return [[c.strip() for c in row.strip("|").split("|")] for row in table.splitlines()[2:]]


def test_the_readmes_lavapipe_frame_loop_table_is_its_results_file():
    """The table came without the gather it measured (`--il kernel`, then the default) under a
    section whose H100 table is the hybrid gather's: each figure is the results file's."""
    import json

    results = json.loads((ROOT / "benchmarks/results/frameloop-lavapipe.json").read_text())
    assert results["options"]["il"] == ["kernel"]
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "`--il kernel`, the default gather then" in " ".join(text.split())
    rows = {(r["scene"], r["settings"]["shadows"]): r for r in results["results"]}
    names = {"Cornell box": "cornell", "atrium 81k": "atrium", "no shadows": "off", "grid shadows": "grid"}
    table = _readme_table("| lavapipe, 160×128, kernel |")
    assert len(table) == 4
    for label, gpu_fps, real, wall, cpu in table:
        scene, shadows = (names[part.strip()] for part in label.split(","))
        r = rows[(scene, shadows)]
        piped = r["pipelined"]
        assert gpu_fps == f"{r['fps']:.1f}", label
        assert real == f"{piped['wall_fps']:.1f} ({piped['wall_over_gpu_fps']:.2f})", label
        assert float(wall) == pytest.approx(r["wall_ms"]["median"], abs=0.051 if "." in wall else 0.51)
        assert cpu == f"{piped['cpu_ms']['median']:.2f}", label  # pipelined, median


def test_the_readmes_h100_table_is_its_results_file():
    """The H100 rows against benchmarks/results/h100-2026-12-17/frameloop.json (and the BVH
    row's bvh-curve.json): FPS, real FPS and ratio, IL + upsampling (near, far field and both
    upsamplers), segments/s."""
    import json

    folder = ROOT / "benchmarks/results/h100-2026-12-17"
    rows = {(r["scene_spec"], r["settings"]["il"], r["settings"]["shadows"]): r
            for r in json.loads((folder / "frameloop.json").read_text())["results"]}
    names = {"Cornell box": "cornell", "atrium 81k": "atrium@100k"}
    table = [row for row in _readme_table("| scene, gather | frame, no shadows |") if "talk" not in row[0]]
    assert len(table) == 4
    for label, fps, real, il_ms, fps_shadowed, real_shadowed, segments in table:
        scene, il = (part.strip() for part in label.split(","))
        off, grid = rows[(names[scene], il, "off")], rows[(names[scene], il, "grid")]
        for cell, r in ((fps, off), (fps_shadowed, grid)):
            assert cell.split(" FPS")[0] == f"{r['fps']:.0f}", (label, cell)
        for cell, r in ((real, off), (real_shadowed, grid)):
            p = r["pipelined"]
            assert re.match(rf"{p['wall_fps']:.0f} \({p['wall_over_gpu_fps']:.2f}[);]", cell), (label, cell)
        passes = ("indirect", "far_field", "upsample", "far_upsample")
        il_sum = sum(off["passes"][p]["median"] for p in passes if p in off["passes"])
        assert il_ms == f"{il_sum:.2f} ms", (label, il_ms, il_sum)
        assert segments.split(" G")[0] in (f"{grid['segments_traced_per_s'] / 1e9:.1f}",
                                           f"{grid['segments_traced_per_s'] / 1e9:.2f}"), (label, segments)
    bvh = {r["settings"]["shadows"]: r for r in json.loads((folder / "bvh-curve.json").read_text())["results"]}
    atrium = next(row for row in table if row[0] == "atrium 81k, kernel")
    assert f"({bvh['bvh']['fps']:.0f} with `--shadows bvh`)" in atrium[4]
    assert f"{bvh['bvh']['pipelined']['wall_fps']:.0f} with the BVH" in atrium[5]
    assert f"({bvh['bvh']['segments_traced_per_s'] / 1e9:.2f} G)" in atrium[6]


@pytest.mark.parametrize("results, out", [
    ("shadow_structures-lavapipe.md", "benchmarks/results/shadow_structures-lavapipe.json"),
    ("shadow_structures-h100.md", "OUTDIR/h100-structures-small.json"),
    ("shadow_structures-h100-atrium.md", "OUTDIR/h100-structures-atrium.json")])
def test_the_structure_docs_commands_are_the_ones_their_results_record(results, out):
    """docs/SHADOW_STRUCTURES.md gave `compare-shadows --size 160x128 --kernel 5 --rsm-size 64`
    for a table of five structures under the kernel gather: run today, that command adds bvh
    and proxies and gathers hybrid. Each command is now the one its results file records
    (what it writes aside)."""
    import shlex

    text = (ROOT / "docs" / "SHADOW_STRUCTURES.md").read_text(encoding="utf-8")
    documented = [c for c in _shell_commands(text) if c.split()[1] == "compare-shadows" and out in c]
    recorded = re.search(r"command: `(wgpu-il compare-shadows [^`]+)`",
                         (ROOT / "benchmarks" / "results" / results).read_text(encoding="utf-8")).group(1)
    assert len(documented) == 1
    a, b = (vars(_parse(shlex.split(c)[1:])[0]) for c in (documented[0], recorded))
    for parsed in (a, b):
        parsed.pop("out"), parsed.pop("markdown")
    assert a == b


def test_the_readmes_fidelity_figures_are_docs_fidelity_tables():
    """The README gave `--il kernel` with grid shadows 0 %, 18 % and 69 % of the Cornell box's
    one-bounce energy by thirds; docs/FIDELITY.md's table has 0 %, 19 % and 67 %."""
    table = {}
    fidelity = (ROOT / "docs" / "FIDELITY.md").read_text(encoding="utf-8")
    for row in fidelity.split("<!-- fidelity-table -->", 1)[1].split("<!--", 1)[0].splitlines()[3:]:
        cells = [c.strip() for c in row.strip("|").split("|")]
        if len(cells) > 8:
            table[tuple(cells[:3])] = cells
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    kernel = table[("cornell", "kernel", "grid")]
    hybrid = table[("cornell", "hybrid (default)", "auto")]
    full = table[("cornell", "full (RSM 128²)", "grid")]
    thirds = "{}, {} and {}".format(*kernel[6:9])
    assert f"`--il kernel` has {thirds} of the path tracer's one-bounce energy" in readme
    assert f"({', '.join(hybrid[6:9])}; indirect rel. RMSE {float(kernel[4]):.2f} → {hybrid[4]})" in readme
    assert f"(the reference: {full[4]} at a 128² RSM)" in readme


def test_the_readmes_render_and_export_commands_run_as_written(gpu, tmp_path, monkeypatch, capsys):
    """Each `wgpu-il render` and `export-scene` line of the README's command-line block, run at
    32×24 (only the size replaced; `scene.glb` is the exported Cornell box): exit 0, the file
    it names written. (animate, bench, batch and the references are GPU-time or Mitsuba-time
    work, run by hand for the audit: their options are checked by the parse test above.)"""
    import shlex

    from wgpu_il.cli import main

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## Command line", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    commands = [c for c in _shell_commands(f"```sh\n{block}```")
                if c.split()[1] in ("render", "export-scene") and " [" not in c and "--help" not in c]
    assert len(commands) >= 8
    monkeypatch.chdir(tmp_path)
    assert main(["export-scene", "cornell", "scene.glb"]) == 0
    for command in commands:
        argv = shlex.split(command)[1:]
        if argv[0] == "render":
            argv += ["--width", "32", "--height", "24"]
        code = main(argv)
        out, err = capsys.readouterr()
        assert code == 0, (command, err)
        written = out.split("wrote ", 1)[1].split(" ", 1)[0]
        assert (tmp_path / written).stat().st_size > 0, command


def test_a_name_the_docs_place_in_a_file_is_in_that_file():
    """docs/VPL_FORM_FACTOR.md put `MIN_PATCH_COSINE` in rsm.wgsl; it is rsm_unpack.wgsl's
    (the unpack derives the patch area). Every "FILE `NAME`" of the README and docs/ (a .py or
    .wgsl file followed by a name) names something that file has."""
    pairs, wrong = 0, []
    for doc in DOCS:
        text = " ".join(doc.read_text(encoding="utf-8").split())
        for name, ident in re.findall(r"`?([\w/]+\.(?:wgsl|py))`?(?:'s)? \(?`([A-Za-z_]\w*)", text):
            candidates = [p for d in ("wgpu_il", "wgsl", "examples", "tests", "benchmarks")
                          for p in (ROOT / d).rglob(Path(name).name)
                          if str(p.relative_to(ROOT)).endswith(name)]
            pairs += 1
            if not any(ident in p.read_text(encoding="utf-8") for p in candidates):
                wrong.append((doc.name, name, ident))
    assert pairs >= 5 and wrong == []


def test_every_quoted_section_the_docs_point_to_exists():
    """`docs/X.md "Section"`, `README "Section"` and `"Section" below/above` name a heading (or a
    bold paragraph title) of that document."""
    docs = {doc.name: doc.read_text(encoding="utf-8") for doc in DOCS}
    titles = {name: [h.strip("# ").lower() for h in text.splitlines() if h.startswith("#")]
              + [b.lower().rstrip(".") for b in re.findall(r"\*\*([^*]+)\*\*", text)]
              for name, text in docs.items()}

    def found(name, section):
        return any(section.lower().rstrip(".") in t for t in titles[name])

    pointers, missing = 0, []
    for name, text in docs.items():
        text = " ".join(text.split())
        for m in re.finditer(r"(?:(?:docs/)?([A-Z_]+\.md)|README),? \"([^\"]{3,80})\"", text):
            pointers += 1
            if not found(m.group(1) or "README.md", m.group(2)):
                missing.append((name, m.group(0)))
        for m in re.finditer(r"\"([^\"]{3,60})\" (?:below|above)", text):
            pointers += 1
            if not found(name, m.group(1)):
                missing.append((name, m.group(0)))
    assert pointers >= 10 and missing == []


def test_every_option_the_docs_give_a_script_is_one_it_reads():
    """`benchmarks/X.py --option` and `examples/X.py --option` in the README and docs/: the
    script declares each option."""
    uses, wrong = 0, []
    for doc in DOCS:
        text = " ".join(doc.read_text(encoding="utf-8").split())
        for m in re.finditer(r"((?:benchmarks|examples)/\w+\.py)((?: --?[\w-]+(?: [^\s`-][^\s`]*)?)+)", text):
            source = (ROOT / m.group(1)).read_text(encoding="utf-8")
            for option in re.findall(r"(?<![\w-])(--[\w-]+)", m.group(2)):
                uses += 1
                if f'"{option}"' not in source:
                    wrong.append((doc.name, m.group(1), option))
    assert uses >= 3 and wrong == []


def test_the_viewer_examples_window_is_wgpu_il_views(monkeypatch):
    """examples/viewer.py said its `__main__` window loop was the one `wgpu-il view` runs and
    was tested under Xvfb; it built its own canvas, capped at 60 FPS, which no test ran. It now
    opens `wgpu-il view`'s window (viewer/window.py run_window, which test_viewer.py's
    test_window_under_xvfb runs), with the scene from its command line."""
    import runpy
    import sys
    import types

    from wgpu_il.viewer import window

    def own_canvas(*args, **kwargs):
        raise AssertionError("examples/viewer.py made a window of its own")

    # a glfw canvas of its own would need a display (and crash the process without one)
    monkeypatch.setitem(sys.modules, "rendercanvas.glfw",
                        types.SimpleNamespace(RenderCanvas=own_canvas, loop=None))
    opened = []
    monkeypatch.setattr(window, "run_window", lambda *a, **k: opened.append((a, k)))
    monkeypatch.setattr(sys, "argv", ["viewer.py", "occluder"])
    runpy.run_path(str(ROOT / "examples" / "viewer.py"), run_name="__main__")
    assert [a[0] for a, _ in opened] == ["occluder"]


def _python_blocks() -> list[tuple[str, str]]:
    """(document, source) of every ```python block of the README and docs/."""
    return [(doc.name, block) for doc in DOCS
            for block in re.findall(r"^```python\n(.*?)^```", doc.read_text(encoding="utf-8"), re.M | re.S)]


def test_every_python_block_of_the_docs_runs(gpu, tmp_path, monkeypatch):
    """A newcomer copies the docs' Python blocks: only the README's API block was run (above).
    docs/ARCHITECTURE.md's bindings block declared the upsampling's params uniform without
    `dynamic=True`, which that pass's is (its uniform changes per frame: the paragraph after
    it); docs/BATCH.md's run_batch block was never run. Each block now runs as written (the
    batch block on a one-job copy of examples/batch_cornell.json in a scratch folder, the name
    it gives), and a new block fails this test until it is run here too."""
    import json

    blocks = _python_blocks()
    assert sorted(doc for doc, _ in blocks) == ["ARCHITECTURE.md", "BATCH.md", "README.md"], blocks
    (bindings_block,) = [b for doc, b in blocks if doc == "ARCHITECTURE.md"]
    from wgpu_il.gpu import bindings, layouts
    from wgpu_il.passes.upsample import BilateralUpsamplePass

    namespace = {**vars(bindings), **vars(layouts)}
    exec(compile(bindings_block, "ARCHITECTURE.md", "exec"), namespace)
    assert namespace["bindings"] == BilateralUpsamplePass.bindings

    (batch_block,) = [b for doc, b in blocks if doc == "BATCH.md"]
    spec = json.loads((ROOT / "examples" / "batch_cornell.json").read_text(encoding="utf-8"))
    spec["cameras"][0]["count"] = 1
    spec["lights"] = ["scene"]
    spec["sweep"] = {"shadows": ["off"]}
    spec["settings"] = dict(spec["settings"], width=24, height=24, rsm_size=32, kernel=3)
    (tmp_path / "examples").mkdir()
    (tmp_path / "examples" / "batch_cornell.json").write_text(json.dumps(spec))
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(batch_block, "BATCH.md", "exec"), namespace)
    result = namespace["result"]
    assert (result.total, result.done, result.skipped, result.failed, result.errors) == (1, 1, 0, 0, [])
    assert (tmp_path / "cornell-set" / "manifest.jsonl").is_file()


def _constant(name: str):
    """The value of the module constant the docs write as `NAME` or `module.path.NAME`: the
    one module of wgpu_il that assigns it at its top (None when none or several do)."""
    import importlib

    *path, name = name.split(".")
    if path:
        return getattr(importlib.import_module(".".join(["wgpu_il", *path])), name, None)
    owners = [p for p in (ROOT / "wgpu_il").rglob("*.py")
              if re.search(rf"^{name}\b(?:\s*:[^=\n]*)?\s*=|^(?:\w+, )+{name}\b.*=",
                           p.read_text(encoding="utf-8"), re.M)]
    if len(owners) != 1:
        return None
    module = ".".join(owners[0].relative_to(ROOT).with_suffix("").parts)
    return getattr(importlib.import_module(module), name, None)


def test_a_constants_value_the_docs_quote_is_its_value():
    """`NAME` = 64, `NAME` (4,096 ...) and 1,000,000 jobs (`NAME` ...) in the README and docs/:
    the module constant has that value (a changed constant left its old number in the text)."""
    number = r"(-?\d[\d,]*(?:\.\d+)?)(?![\d.])"
    name = r"`((?:[a-z_]+\.)*[A-Z][A-Z0-9_]+)`"
    forms = [rf"{name}(?: = | \(){number}", rf"{number} [a-z]+ \({name}"]
    quoted, wrong = 0, []
    for doc in DOCS:
        text = " ".join(doc.read_text(encoding="utf-8").split())
        for i, form in enumerate(forms):
            for m in re.finditer(form, text):
                constant, value = (m.group(1), m.group(2)) if i == 0 else (m.group(2), m.group(1))
                actual = _constant(constant)
                quoted += 1
                if not (isinstance(actual, (int, float)) and actual == float(value.replace(",", ""))):
                    wrong.append((doc.name, m.group(0), actual))
    assert quoted >= 5 and wrong == []


def test_a_settings_default_the_docs_quote_is_its_default():
    """`il="hybrid"`, the default; `lightmap_buckets` (default 4); (`bounce2_grid`, 32) in the
    README and docs/: RenderSettings' default (for a field whose default is None, resolved
    later, the value its help names as the default: `shadow_map_size`: 1024)."""
    import dataclasses

    from wgpu_il.settings import RenderSettings, field

    defaults = {f.name: getattr(RenderSettings(), f.name) for f in dataclasses.fields(RenderSettings)}
    forms = (r'`(\w+)="([^"`]+)"`[,;]? \(?(?:the )?default\b',
             r"`(\w+)` \((?:default|by default) (-?\d[\d,.]*)(?![\d.])",
             r"`(\w+)`[:,] (-?\d[\d,.]*)\)")
    quoted, wrong = 0, []
    for doc in DOCS:
        text = " ".join(doc.read_text(encoding="utf-8").split())
        for form in forms:
            for m in re.finditer(form, text):
                name, value = m.groups()
                if name not in defaults:
                    continue
                quoted += 1
                default = defaults[name]
                if default is None:
                    ok = re.search(rf"default:? {re.escape(value)}\b", field(name).metadata["help"] or "")
                elif isinstance(default, str):
                    ok = default == value
                else:
                    ok = float(value.replace(",", "")) == default
                if not ok:
                    wrong.append((doc.name, m.group(0), default))
    assert quoted >= 8 and wrong == []
