"""The gather registry (wgpu_il/frame/gathers.py): it is the only list of `il` modes, the only place
that tells them apart by name, and what each entry says it gathers is what a frame does."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from wgpu_il.frame.gathers import GATHERS

PACKAGE = Path(__file__).resolve().parent.parent / "wgpu_il"
#: the registry itself, and the numpy references, which mirror each mode independently of it
#: on purpose (a test of a pass against its reference must not share the pass's tables)
EXEMPT = ("frame/gathers.py", "reference/")


def _compares_il_with_text(node: ast.Compare) -> bool:
    """`X.il == "..."`, `X.il in ("...", ...)` and the like (either side)."""
    sides = [node.left, *node.comparators]

    def names_il(n):
        return isinstance(n, ast.Attribute) and n.attr == "il"

    def is_text(n):
        return (isinstance(n, ast.Constant) and isinstance(n.value, str)) or (
            isinstance(n, (ast.Tuple, ast.List, ast.Set))
            and all(isinstance(e, ast.Constant) and isinstance(e.value, str) for e in n.elts))

    return any(names_il(a) for a in sides) and any(is_text(a) for a in sides)


def test_il_modes_are_told_apart_only_by_the_registry():
    """A new mode is one registry entry: no module compares the `il` setting with mode names
    (each such comparison is a place a new mode would silently fall through)."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if any(rel == e or rel.startswith(e) for e in EXEMPT):
            continue
        for node in ast.walk(ast.parse(path.read_text(), filename=rel)):
            if isinstance(node, ast.Compare) and _compares_il_with_text(node):
                found.append(f"{rel}:{node.lineno}")
    assert not found, f"`il` compared with mode names (use settings.gather): {found}"


def test_the_settings_and_the_command_line_offer_the_registry_s_modes():
    from wgpu_il.cli.parser import build_parser
    from wgpu_il.settings import IL_MODES, RenderSettings

    assert IL_MODES == tuple(GATHERS)
    assert RenderSettings().il == IL_MODES[0] == "hybrid"
    render = next(a for a in build_parser()._subparsers._group_actions[0].choices["render"]._actions
                  if "--il" in a.option_strings)
    assert tuple(render.choices) == tuple(GATHERS)


def test_shader_codes_are_those_of_layouts():
    """indirect.wgsl's and blocked_il.wgsl's IL_MODE: hybrid's near field is the kernel's
    gather, and naive4's trace weighs its texels as the kernel's (their weights sum alike)."""
    from wgpu_il.gpu import layouts as lay

    assert {n: g.shader_code for n, g in GATHERS.items()} == {
        "hybrid": lay.IL_KERNEL, "kernel": lay.IL_KERNEL, "naive4": lay.IL_NAIVE4,
        "full": lay.IL_FULL, "off": None}
    assert {n: g.blocked_code for n, g in GATHERS.items()} == {
        "hybrid": lay.IL_HYBRID, "kernel": lay.IL_KERNEL, "naive4": lay.IL_KERNEL,
        "full": lay.IL_FULL, "off": None}


@pytest.mark.parametrize("mode", list(GATHERS))
def test_each_gather_does_what_its_entry_says(mode):
    """A frame of each mode: indirect light exactly when the entry gathers, a far field exactly
    when it has one, and the VPL evaluations per IL pixel of its gather, written out here
    independently of the registry ((K+1)² nine-block kernel, 4K² naive blend, R² full gather
    over the R×R map it reads, plus the far field's coarse VPLs for the hybrid)."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    k, rsm = 5, 32
    entry = GATHERS[mode]
    renderer = Renderer(24, 20, il=mode, kernel=k, rsm_size=rsm, vpl_level=1, shadows="off")
    frame = renderer.render(builtin_scene("cornell"))
    stats = frame.stats
    assert ("il_pixels" in stats) == entry.gathers
    assert ("far_field_pixels" in stats) == entry.far_field
    if not entry.gathers:
        return
    side = rsm if mode == "full" else rsm // 2  # vpl_level 1: the kernel reads a 16² VPL map
    per_pixel = {"hybrid": (k + 1) ** 2, "kernel": (k + 1) ** 2, "naive4": 4 * k * k,
                 "full": side * side}[mode]
    near = stats["il_pixels"] * per_pixel
    if entry.far_field:
        assert stats["vpl_evaluations"] > near
    else:
        assert stats["vpl_evaluations"] == near
