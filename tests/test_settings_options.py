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


# -- audit 11, C and D: settings given from Python -----------------------------------------

def test_numpy_scalars_are_plain_numbers():
    """Sizes from an array's shape are np.int64: "width must be an integer, got np.int64(32)"
    refused an integer, "temporal must be in [0, 1), got np.float32(0.5)" a number in range."""
    import numpy as np

    s = RenderSettings(width=np.int64(32), height=np.int32(24), kernel=np.int64(5),
                       rsm_size=np.uint16(64), temporal=np.float32(0.5), exposure=np.float64(1))
    assert (s.width, s.height, s.kernel, s.rsm_size, s.temporal) == (32, 24, 5, 64, 0.5)
    assert {type(s.width), type(s.kernel), type(s.rsm_size), type(s.temporal)} == {int, float}
    assert type(s.replace(kernel=np.int8(3)).kernel) is int


@pytest.mark.parametrize("values, match", [
    ({"exposure": "1"}, r"^exposure must be a number, got '1'$"),
    ({"exposure": None}, r"^exposure must be a number, got None$"),
    ({"d_min": "x"}, r"^d_min must be a number, got 'x'$"),
    ({"poison": "yes"}, r"^poison must be True or False, got 'yes'$"),
    ({"kernl": 9}, r"^unknown setting\(s\) \['kernl'\] \('kernl': did you mean 'kernel'\?\); known: "),
    ({"rsm_size": 33}, r"^rsm_size 33 must be a multiple of 4 \(the VPL map merges 4² RSM texels "
                       r"at vpl_level 2, its default here\)$"),
])
def test_a_setting_of_the_wrong_type_or_name_is_one_settings_error(values, match):
    """Python's "'<=' not supported between instances of 'int' and 'str'" and the dataclass's
    "__init__() got an unexpected keyword argument" before; the rsm_size error named
    vpl_level, which the user had not set."""
    with pytest.raises(SettingsError, match=match):
        RenderSettings.create(**values)


def test_the_renderer_and_the_viewer_name_an_unknown_setting(gpu):
    from wgpu_il import Renderer
    from wgpu_il.viewer import Viewer

    for make in (lambda: Renderer(32, 24, kernl=9), lambda: Viewer(None, "cornell", size=(32, 24),
                                                                   kernl=9)):
        with pytest.raises(SettingsError, match=r"did you mean 'kernel'\?"):
            make()


def test_a_renderers_settings_are_changed_by_configure_not_in_place(gpu):
    """`renderer.settings.kernel = 5` (API audit 13) was taken without validation, and unseen by
    the caches keyed by the settings object: a KeyError from the pass cache, `rsm_size =
    5000000` a wgpu validation error, `exposure = nan` a black image without a word."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    renderer = Renderer(32, 24, il="kernel", shadows="off", rsm_size=32, kernel=3)
    for name, value in (("kernel", 5), ("rsm_size", 5000000), ("exposure", float("nan"))):
        with pytest.raises(SettingsError, match=rf"^RenderSettings are read-only: renderer\."
                                                rf"configure\({name}=.*\) changes a renderer's"):
            setattr(renderer.settings, name, value)
    assert renderer.settings.kernel == 3
    renderer.configure(kernel=5)  # the way to change them, validated
    assert renderer.settings.kernel == 5
    assert renderer.render(builtin_scene("cornell"), buffers=()).color.mean() > 0
    # made whole by replace() and pickling (batch workers) alike, and read-only the same way
    import pickle

    copy = pickle.loads(pickle.dumps(renderer.settings.replace(kernel=3)))
    assert copy.kernel == 3
    with pytest.raises(SettingsError, match="read-only"):
        copy.kernel = 7
    with pytest.raises(SettingsError, match=r"configure\(kernl=7\)"):  # no new attribute either
        copy.kernl = 7
    # nothing but the settings in the instance: they make a renderer again as given
    assert sorted(vars(copy)) == sorted(f.name for f in dataclasses.fields(copy))
    assert Renderer(**vars(copy)).settings == copy
    # a settings object given whole: "unknown setting(s) ['settings']" said nothing of the way
    with pytest.raises(SettingsError, match=r"^Renderer takes its settings as keywords: "
                                            r"Renderer\(\*\*vars\(settings\)\) \(width and height "
                                            r"included\)$"):
        Renderer(settings=copy)


def test_an_integer_given_to_a_float_setting_is_that_float():
    """exposure=1 stayed the int 1: a batch spec's `"exposure": 1` gave every job another key
    than `"exposure": 1.0` (the same render), so the folder of one was refused as "the dataset
    of another spec" to the other."""
    import numpy as np

    from wgpu_il.batch.spec import expand_jobs, parse_spec

    s = RenderSettings(exposure=1, temporal=0, d_min=np.int64(0), il_scale=1, shadow_scale=1)
    assert all(type(getattr(s, n)) is float
               for n in ("exposure", "temporal", "d_min", "il_scale", "shadow_scale"))
    keys = {expand_jobs(parse_spec({"scenes": ["cornell"], "outputs": ["image"],
                                    "settings": {"width": 16, "height": 16, "exposure": e,
                                                 "il_scale": e}}))[0].key for e in (1, 1.0)}
    assert len(keys) == 1


@pytest.mark.parametrize("name", ["il_scale", "shadow_scale", "emissive_shadow_scale"])
def test_a_bool_is_no_scale_choice(name):
    """True == 1.0, so shadow_scale=True (a batch spec's `"shadow_scale": true`) passed the
    choice check as the scale 1.0, where every other number setting refuses a bool."""
    with pytest.raises(SettingsError, match=rf"^{name} must be one of \[1.0, 0.5, 0.25\], got "
                                            r"True$"):
        RenderSettings(**{name: True})
    assert getattr(RenderSettings(**{name: 1.0}), name) == 1.0


def test_d_min_takes_its_whole_command_line_range():
    """`--d-min 1000` passed the command line's check, "a finite number in [0, 1000]", and was
    then refused by the settings as "d_min must be ≥ 0 metres, got 1000.0" (the bound was < 1e3
    and the message named the other end); NaN got the same message."""
    from wgpu_il.settings import MAX_D_MIN

    assert RenderSettings(d_min=MAX_D_MIN).d_min == 1000.0
    for bad in (-0.5, 1000.5, float("nan")):
        with pytest.raises(SettingsError, match=r"^d_min must be in \[0, 1000\] metres, got "):
            RenderSettings(d_min=bad)


@pytest.mark.parametrize("blockers", [["floor", ""], ("",), ["", ""]])
def test_an_empty_shadow_blocker_name_is_refused_with_the_settings(blockers):
    """`--shadow-blockers floor,` (a stray comma) gave the mesh name "", refused only once the
    scene was loaded as "shadow_blockers ['floor', ''] are not meshes of scene ..."."""
    with pytest.raises(SettingsError, match=r"^shadow_blockers has an empty mesh name, .*: name "
                                            r"each mesh \(--shadow-blockers A,B: no stray comma\)$"):
        RenderSettings(shadow_blockers=blockers)
    assert RenderSettings(shadow_blockers=["floor", "tall_box"]).shadow_blockers == ["floor",
                                                                                    "tall_box"]
