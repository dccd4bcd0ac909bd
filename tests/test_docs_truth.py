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


def test_the_light_kind_functions_the_architecture_names_are_each_kinds():
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    section = text.split("## How to add a light kind", 1)[1].split("\n## ", 1)[0]
    listed = section.split("the functions", 1)[1].split("The passes", 1)[0]
    functions = re.findall(r"`(\w+)`", re.sub(r"\([^)]*\)", "", listed))  # not the asides
    assert "cone_falloff" in functions and "shadow_segment_end" in functions
    from wgpu_il import shaders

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
