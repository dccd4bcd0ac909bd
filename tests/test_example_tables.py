"""The two table examples of docs/FIDELITY.md run as their docstrings say, at one scene and
one row (the full tables take minutes on lavapipe): examples/fidelity_table.py (its `run`,
`markdown` and `write_markdown`, the pictures) and examples/bounce2_fidelity_table.py (its
`main` with --json). Neither was run by any test: test_fidelity.py and
test_bounce2_fidelity.py measure the same figures through wgpu_il.fidelity."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _example(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.gpu
def test_the_fidelity_table_example_writes_its_rows_and_pictures(tmp_path):
    example = _example("fidelity_table")
    rows = [({"il": "hybrid"}, "auto")]  # the default row: it is also drawn as a picture
    results = example.run(["cornell"], tmp_path, log=lambda *a: None, rows=rows)
    assert [(r["scene"], r["il"], r["shadows"]) for r in results] == [("cornell", "hybrid (default)", "auto")]
    assert 0 < results[0]["indirect_rel_rmse"] < 0.2  # docs/FIDELITY.md: 0.078
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["cornell_hybrid.png", "cornell_reference.png"]
    doc = tmp_path / "FIDELITY.md"
    doc.write_text("# prose\n\n<!-- fidelity-table -->\nold\n<!-- /fidelity-table -->\n\nmore prose\n")
    from wgpu_il.fidelity.reference import load_reference

    example.write_markdown(doc, example.markdown(results), {"cornell": load_reference("cornell").info})
    text = doc.read_text()
    assert text.startswith("# prose\n") and text.endswith("more prose\n") and "old" not in text
    assert "| cornell | hybrid (default) | auto |" in text


@pytest.mark.gpu
def test_the_two_bounce_table_example_runs_and_writes_its_json_whole(tmp_path, capsys, monkeypatch):
    """--json was written with open(..., "w"): a failure while writing left a cut file where
    the last table was. It is staged and renamed (output.files.atomic_path) now."""
    example = _example("bounce2_fidelity_table")
    out = tmp_path / "b2.json"
    rows = example.main(["--grid", "16", "--scenes", "cornell", "--json", str(out)])
    table = capsys.readouterr().out
    assert "| cornell | 1 | – |" in table and "| cornell | 2 | 16 |" in table
    assert json.loads(out.read_text()) == json.loads(json.dumps(rows))
    assert [r["settings"] for r in rows] == [{"bounces": 1}, {"bounces": 2, "bounce2_grid": 16}]

    def broken_dumps(*args, **kwargs):
        raise OSError(28, "No space left on device")

    from wgpu_il.fidelity import bounce2
    from wgpu_il.output.files import OutputError

    measured = {k: v for k, v in rows[0].items() if k not in ("scene", "settings")}
    monkeypatch.setattr(bounce2, "measure_two_bounce", lambda *a, **k: measured)  # no second render
    before = out.read_bytes()
    monkeypatch.setattr(json, "dumps", broken_dumps)
    monkeypatch.setattr(json, "dump", broken_dumps)
    with pytest.raises(OutputError, match="the existing file is untouched"):
        example.main(["--grid", "16", "--scenes", "cornell", "--json", str(out)])
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["b2.json"]


def test_every_example_is_run_by_a_test():
    """A guard for new examples: each examples/ script is named by some test (its file name, or
    its stem as the tests' example loaders take it), and each other file of examples/ (a
    shader, a spec) by a test or by such a script. (A name in a comment counts too: the two
    table scripts above were named in test_fidelity.py's and test_bounce2_fidelity.py's
    comments and run by neither, which this would not have caught.)"""
    tests = "\n".join(p.read_text(encoding="utf-8") for p in (ROOT / "tests").glob("test_*.py"))
    scripts = sorted((ROOT / "examples").glob("*.py"))
    run = {p.name for p in scripts if p.name in tests or f'"{p.stem}"' in tests}
    assert sorted(p.name for p in scripts if p.name not in run) == []
    by_scripts = "\n".join((ROOT / "examples" / name).read_text(encoding="utf-8") for name in run)
    others = [p.name for p in sorted((ROOT / "examples").iterdir()) if p.is_file() and p.suffix != ".py"]
    assert [n for n in others if n not in tests and n not in by_scripts] == []
