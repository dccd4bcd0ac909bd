"""Each setting is declared once (settings.setting: help, flag, choices, metavar on the field) and
the command line is generated from that: every flagged field is an option that round-trips into
the Renderer's keyword arguments, choices are enforced on both sides, a new field needs nothing
else."""

import argparse
import dataclasses

import pytest

from wgpu_il import settings as settings_module
from wgpu_il.cli.options import SIZE_SETTINGS, add_render_options, command_line_settings, settings_from_args
from wgpu_il.errors import SettingsError
from wgpu_il.settings import RenderSettings, setting

#: a valid non-default value per command-line setting (as typed on the command line, and parsed)
NON_DEFAULT = {
    "width": ("96", 96), "height": ("80", 80), "exposure": ("1.5", 1.5), "tonemap": ("clamp", "clamp"),
    "rsm_size": ("128", 128), "pcf_radius": ("2", 2), "il": ("full", "full"), "kernel": ("9", 9),
    "il_scale": ("0.25", 0.25), "d_min": ("0.1", 0.1), "shadows": ("grid", "grid"), "grid": ("16", 16),
    "shadow_scale": ("0.5", 0.5), "lightmap_size": ("64", 64), "lightmap_buckets": ("8", 8),
    "occupancy_skip": ("2", 2), "shadow_blockers": ("a,b", ["a", "b"]), "temporal": ("0.5", 0.5),
    "direct_shadows": ("traced", "traced"), "shadow_proxies": ("ellipsoids", "ellipsoids"),
    "bvh_refit": (None, True),  # a switch (bool setting): the flag alone, no value
    "shadow_map_size": ("512", 512), "max_il_lights": ("2", 2), "far_vpls": ("16", 16),
    "max_shadowed_lights": ("3", 3),
    "emissive_vpls": ("64", 64), "emissive_shadow_scale": ("1.0", 1.0),
    "far_shadow_stride": ("2", 2), "near_shadows": ("stride4", "stride4"),
    "bounces": ("2", 2), "bounce2_grid": ("16", 16),
    "structure_builds": ("every-frame", "every-frame"),
    "trace_budget": ("per-light", "per-light"),
}


def parser():
    p = argparse.ArgumentParser()
    add_render_options(p)
    return p


def test_every_flagged_setting_round_trips():
    flagged = {f.name: f for f in command_line_settings()}
    assert set(flagged) == set(NON_DEFAULT)  # a new flagged setting: add a value above
    argv = [a for name, f in flagged.items() for a in (f.metadata["flag"], NON_DEFAULT[name][0])
            if a is not None]
    args = parser().parse_args(argv)
    kw = settings_from_args(args)
    assert set(kw) == set(flagged) - set(SIZE_SETTINGS)
    for name in flagged:
        assert getattr(args, name) == NON_DEFAULT[name][1], name
    s = RenderSettings(width=args.width, height=args.height, **kw)
    assert (s.width, s.height, s.kernel, s.shadow_blockers) == (96, 80, 9, ["a", "b"])
    # and without flags, every default is the dataclass's
    defaults = parser().parse_args([])
    assert all(getattr(defaults, f.name) == f.default for f in flagged.values())
    assert parser().parse_args(["--bvh-refit", "--no-bvh-refit"]).bvh_refit is False


def test_help_and_choices_come_from_the_fields(capsys):
    with pytest.raises(SystemExit):
        parser().parse_args(["--help"])
    text = capsys.readouterr().out
    for f in command_line_settings():
        assert f.metadata["flag"] in text and f.metadata["help"], f.name
    assert "kernel side K in RSM texels, odd (default 15)" in " ".join(text.split())
    with pytest.raises(SystemExit):
        parser().parse_args(["--shadows", "nonsense"])
    assert "invalid choice" in capsys.readouterr().err
    assert settings_module.choices("shadows") == settings_module.SHADOW_MODES
    assert settings_module.choices("kernel") is None
    with pytest.raises(SettingsError, match="shadow_scale must be one of"):
        RenderSettings(shadow_scale=0.3)
    with pytest.raises(SettingsError, match="unknown setting"):
        settings_module.field("grid_size")


def test_a_new_setting_reaches_the_command_line_by_being_declared(monkeypatch):
    @dataclasses.dataclass
    class Extended(RenderSettings):
        bounce_gain: float = setting(1.0, flag="--bounce-gain", metavar="G",
                                     help="scale of the indirect light (default %(default)s)")
        mode: str = setting("a", flag="--mode", choices=("a", "b"), help="a mode")
        # choices known only at run time (a registry): a function, read when the parser is built
        structure: str = setting("x", flag="--structure", choices=lambda: registry, help="one of them")
        internal: int = 3  # no flag: not on the command line

    registry = ["x", "y"]
    monkeypatch.setattr(settings_module, "fields", lambda: dataclasses.fields(Extended))
    args = parser().parse_args(["--bounce-gain", "2", "--mode", "b", "--structure", "y"])
    kw = settings_from_args(args)
    assert kw["bounce_gain"] == 2.0 and kw["mode"] == "b" and kw["structure"] == "y"
    assert "internal" not in kw
    with pytest.raises(SystemExit):
        parser().parse_args(["--mode", "c"])
    registry.append("z")  # registered later: a valid choice of the next parser
    assert parser().parse_args(["--structure", "z"]).structure == "z"
    assert settings_module.choices("structure") == ("x", "y", "z")
