"""examples/add_pass.py: a pass added outside the package (one module, one WGSL file, one
registry line: frame_passes.register_pass) runs in every renderer's frame, once after the light
loop, and its buffer is the numpy share of the same frame's `indirect` and `hdr`, on fresh
random scenes, with several lights and through the pipelined frames() loop; its frames are
replayed (it says `replayable = True`) bit for bit as recorded ones, a changed replay_key or
pass list records the frame again, and a pass whose word is wrong is found: before its first
replay, or within reverify_every − 1 stale frames of an input changing later (an honest pass
is recorded only at those comparisons, and never warned about)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from test_frame_replay import REPLAYS
from test_indirect import random_scene, seeds

from wgpu_il.errors import SettingsError
from wgpu_il.passes.base import ComputePass, Output

pytestmark = pytest.mark.gpu

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "add_pass.py"
KW = dict(rsm_size=32, kernel=5, vpl_level=1, poison=True)


@pytest.fixture(scope="module")
def example():
    from wgpu_il.frame import pass_list as frame_passes

    spec = importlib.util.spec_from_file_location("add_pass", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # registers IndirectSharePass
    try:
        assert module.IndirectSharePass in frame_passes.added_passes()
        yield module
    finally:
        frame_passes.unregister_pass(module.IndirectSharePass)
    assert not frame_passes.added_passes()


def _check_share(example, frame):
    share = frame.buffers["indirect_share"][..., 0]
    want = example.numpy_share(frame.buffers["indirect"], frame.buffers["hdr"])
    assert not np.isnan(share).any()
    np.testing.assert_allclose(share, want, rtol=1e-5, atol=1e-6)
    assert share.max() > 0.05, "a scene with bounced light has a share to show"


def test_added_pass_equals_numpy_on_random_scenes(example):
    from wgpu_il import Renderer

    for seed in seeds(2):
        frame = Renderer(40, 32, shadows="grid", **KW).render(
            random_scene(seed), buffers=["indirect_share", "indirect", "hdr"])
        try:
            _check_share(example, frame)
        except AssertionError as e:
            raise AssertionError(f"seed {seed}: {e}") from None
        assert "indirect_share" in frame.timings or not frame.timings
        names = [cls.name for cls in frame_pass_order()]
        assert names.index("indirect_share") == names.index("composite") + 1


def frame_pass_order():
    from wgpu_il.frame.pass_list import frame_passes

    return [cls for cls, _ in frame_passes()]


def test_added_pass_runs_once_on_the_sum_of_several_lights(example):
    """Three lights (spot, point, sun): the pass reads the light-summed composite, so its share
    is that of the whole frame, not of the last light view."""
    from wgpu_il import DirectionalLight, PointLight, Renderer

    scene = random_scene(seeds(1)[0])
    scene.lights = [scene.light, PointLight(position=(0.3, 1.2, 0.4), intensity=0.5),
                    DirectionalLight(direction=(0.3, -1.0, 0.2), intensity=0.5)]
    renderer = Renderer(40, 32, shadows="grid", **KW)
    frame = renderer.render(scene, buffers=["indirect_share", "indirect", "hdr"])
    assert frame.stats["lights"] == 3
    _check_share(example, frame)
    assert [p.name for p in renderer.active_passes()].count("indirect_share") == 1


def test_added_pass_through_the_frame_loop(example):
    """frames() (several frames in flight) gives each frame its own share, as render() does."""
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import builtin_scene

    renderer = Renderer(32, 24, **KW)
    scene = builtin_scene("cornell")
    frames = list(renderer.frames(scene, [None] * 4, depth=2,
                                  buffers=["indirect_share", "indirect", "hdr"]))
    for frame in frames:
        _check_share(example, frame)
    single = renderer.render(scene, buffers=["indirect_share"])
    np.testing.assert_array_equal(frames[-1].buffers["indirect_share"], single.buffers["indirect_share"])


def test_enabled_unregister_and_refusals(example):
    from wgpu_il import Renderer
    from wgpu_il.frame.pass_list import register_pass, unregister_pass
    from wgpu_il.passes.base import ComputePass, Output
    from wgpu_il.passes.rsm import RsmPass
    from wgpu_il.passes.tonemap import TonemapPass
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    renderer = Renderer(24, 20, **KW)
    assert "indirect_share" in renderer.render(scene, buffers=["indirect_share"]).buffers

    class Twice(example.IndirectSharePass):  # same outputs: refused, they'd be two passes' keys
        name = "indirect_share_2"

    with pytest.raises(SettingsError, match="another pass's"):
        register_pass(Twice)
    with pytest.raises(SettingsError, match="already one of the frame's passes"):
        register_pass(example.IndirectSharePass)
    with pytest.raises(SettingsError, match="after the light loop"):
        register_pass(type("Early", (ComputePass,), {"name": "early", "outputs": ()}), after=RsmPass)
    with pytest.raises(SettingsError, match="ComputePass subclass"):
        register_pass(object)

    # a pass after an added one, enabled only with il on; removed with the pass it follows
    class Darkness(example.IndirectSharePass):  # the same share, into a buffer of its own
        name = "darkness"
        outputs = (Output("darkness", "r32float", "full"),)

    register_pass(Darkness, enabled=lambda s: s.gather.gathers, after=example.IndirectSharePass)
    try:
        order = frame_pass_order()
        assert order.index(Darkness) == order.index(example.IndirectSharePass) + 1
        assert order.index(TonemapPass) > order.index(Darkness)
        f = renderer.render(scene, buffers=["darkness", "indirect_share"])
        np.testing.assert_array_equal(f.buffers["darkness"], f.buffers["indirect_share"])
        renderer.configure(il="off")
        assert "darkness" not in [p.name for p in renderer.active_passes()]
        assert "indirect_share" in [p.name for p in renderer.active_passes()]
        renderer.configure(il="kernel")
    finally:
        unregister_pass(Darkness)
    assert Darkness not in frame_pass_order()
    with pytest.raises(SettingsError, match="not an added pass"):
        unregister_pass(Darkness)


def test_unregistered_pass_is_dropped_by_renderers_and_frames_in_flight_keep_theirs(example):
    """unregister_pass: a renderer that ran the pass lets go of its instance (pipeline, bind
    groups) and its output texture at its next frame (it kept them for good, one set per pass
    ever added); a frame recorded before the unregister, still in flight, reads its buffer back
    whole, and the frames after it have none."""
    import gc
    import weakref

    from wgpu_il import Renderer
    from wgpu_il.frame.pass_list import added_passes, register_pass, unregister_pass
    from wgpu_il.passes.base import Output
    from wgpu_il.scenes.builtins import builtin_scene

    class Dropped(example.IndirectSharePass):
        name = "dropped_share"
        outputs = (Output("dropped_share", "r32float", "full"),)

    scene = builtin_scene("cornell")
    renderer = Renderer(24, 20, **KW)
    register_pass(Dropped)
    try:
        renderer.render(scene, buffers=["dropped_share"])
        alive = weakref.ref(next(p for p in renderer.active_passes() if type(p) is Dropped))
    finally:
        unregister_pass(Dropped)
    renderer.render(scene)
    gc.collect()
    assert alive() is None, "the renderer kept the unregistered pass's instance"
    assert "dropped_share" not in renderer.textures.textures

    register_pass(Dropped)  # again: made anew, and unregistered with two frames in flight
    had = []
    try:
        for i, frame in enumerate(renderer.frames(scene, [None] * 5, depth=2, buffers="all")):
            if "dropped_share" in frame.buffers:
                np.testing.assert_allclose(frame.buffers["dropped_share"][..., 0], example.numpy_share(
                    frame.buffers["indirect"], frame.buffers["hdr"]), rtol=1e-5, atol=1e-6)
            had.append("dropped_share" in frame.buffers)
            if i == 0:
                unregister_pass(Dropped)
    finally:
        if Dropped in added_passes():
            unregister_pass(Dropped)
    assert had[0] and not had[-1], had
    assert "dropped_share" not in renderer.textures.textures


@pytest.mark.parametrize("taken", ["lights.sum0.direct", "temporal.history", "gbuffer.packed",
                                   "emissive.il_lowres", "grid.occupancy"])
def test_a_name_only_other_parts_of_the_frame_write_is_refused(example, taken):
    """The clash check knew the frame list's outputs only: an added pass writing a light sum's
    texture (several lights), a scratch one, the emissive view's or a structure's debug buffer
    was taken, and it and the package's pass then wrote one texture (a silently wrong frame)."""
    from wgpu_il.frame.pass_list import added_passes, register_pass
    from wgpu_il.passes.base import Output

    cls = type("Taker", (example.IndirectSharePass,),
               {"name": "taker", "outputs": (Output(taken, "r32float", "full"),)})
    with pytest.raises(SettingsError, match=r"names \['" + taken.replace(".", r"\.") + r"'\] are another pass's"):
        register_pass(cls)
    assert cls not in added_passes()


def test_the_example_s_main_runs_as_its_docstring_says(example, capsys):
    """`python examples/add_pass.py [WIDTH HEIGHT]`: no test ran main() (the tests above use
    its pass and numpy_share only): one line per gather, the pass equal to numpy."""
    frames = example.main(24, 20)
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == ["il=hybrid", "il=kernel"], lines
    assert all(float(line.rsplit("= ", 1)[1]) < 1e-5 for line in lines), lines
    assert set(frames) == {"hybrid", "kernel"}


@pytest.mark.parametrize("taken", ["light_sum", "emissive_indirect", "gbuffer_unpack"])
def test_a_pass_name_only_other_parts_of_the_frame_use_is_refused(example, taken):
    """A pass's name times it (Frame.timings): the check knew the frame list's names only, so
    a pass named as the light sum's or the emissive view's merged their times with its own."""
    from wgpu_il.frame.pass_list import added_passes, register_pass
    from wgpu_il.passes.base import Output

    cls = type("Named", (example.IndirectSharePass,),
               {"name": taken, "outputs": (Output("named_share", "r32float", "full"),)})
    with pytest.raises(SettingsError, match=r"names \['" + taken + r"'\] are another pass's"):
        register_pass(cls)
    assert cls not in added_passes()


# -- replay (wgpu_il/frame/replay.py): the example's pass says `replayable = True` -----------------

replays = pytest.mark.skipif(not REPLAYS, reason="frames are recorded every time here")


def _replaying(renderer, on=True):
    """`renderer` with replay on (or off), counting replays: a suite run with
    WGPU_IL_CHECK_REPLAY=1 records every frame, but where a test turns check mode on itself."""
    renderer.replay.enabled, renderer.replay.check = on, False
    return renderer


def _sourced(example):
    """A replayable pass that reads a texture picked by an attribute (`source`), its share of the
    frame's radiance, held by its replay_key."""

    class Sourced(example.IndirectSharePass):
        name = "sourced_share"
        outputs = (Output("sourced_share", "r32float", "full"),)
        source = "indirect"
        replayable = True  # its own record(): it says so itself

        def record(self, encoder, ctx):
            t = ctx.textures
            bg = self.bind(ctx.generation, {"indirect": t[self.source], "hdr": t["hdr"],
                                            "share_out": t[self.outputs[0].name]})
            self.dispatch(encoder, ctx, bg, *ctx.full)

        def replay_key(self, ctx):
            return self.source

    return Sourced


def _frame(renderer, scene, buffers):
    """render() once: the frame, and whether it was replayed."""
    before = renderer.replay.replayed
    frame = renderer.render(scene, buffers=buffers)
    return frame, renderer.replay.replayed > before


@replays
@pytest.mark.parametrize("lights", [1, 3])
def test_frames_with_the_added_pass_are_replayed_as_recorded(example, lights):
    """Still frames, then a moving camera and light(s), through the pipelined loop, with the
    example's pass (replayable = True): every frame but the first three is replayed (the first
    makes the passes' buffers, the second is recorded for replay, the third is recorded once
    more and compared with it before the pass's word is taken), and every image, the pass's
    buffer and the composite's equal the same frames recorded every time."""
    from test_frame_replay import light_set_requests, requests

    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    scene = make_cornell()
    seq = requests(scene, 4) if lights == 1 else light_set_requests(scene, 3)
    buffers = ("indirect_share", "indirect", "hdr")
    recorded = _replaying(Renderer(40, 32, shadows="grid", **KW), on=False)
    expected = list(recorded.frames(scene, seq, buffers=buffers))
    replayed = _replaying(Renderer(40, 32, shadows="grid", **KW))
    got = list(replayed.frames(scene, seq, buffers=buffers))
    assert recorded.replay.replayed == 0
    assert replayed.replay.replayed == len(seq) - 3 and replayed.replay.verified == 1
    assert "indirect_share" in [p.name for p in replayed.active_passes()]
    for i, (a, b) in enumerate(zip(got, expected)):
        np.testing.assert_array_equal(a.image, b.image, err_msg=f"frame {i}")
        for name in buffers:
            np.testing.assert_array_equal(a.buffers[name], b.buffers[name], err_msg=f"frame {i}: {name}")
        _check_share(example, a)
    assert not np.array_equal(got[0].buffers["indirect_share"], got[-1].buffers["indirect_share"])


@replays
def test_a_changed_replay_key_records_the_frame_again(example):
    """A replayable pass that binds by an attribute (its replay_key): replayed while it holds,
    the frame after it changes is recorded (the new source's share appears), then replayed
    again; the same attribute left out of replay_key is found by the comparison before the
    first replay (one warning; its frames recorded every time from then on, never stale) and
    at any frame by check mode (ReplayMismatch)."""
    from wgpu_il import Renderer, WgpuIlWarning
    from wgpu_il.frame.pass_list import register_pass, replays, unregister_pass
    from wgpu_il.frame.replay import ReplayMismatch
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    buffers = ["sourced_share", "indirect", "direct", "hdr"]
    Sourced = register_pass(_sourced(example))
    try:
        r = _replaying(Renderer(32, 24, **KW))
        done = [_frame(r, scene, buffers)[1] for _ in range(5)]
        assert done == [False, False, False, True, True], done
        pass_ = r.passes["sourced_share"]
        for source in ("direct", "indirect"):
            pass_.source = source
            f, replayed = _frame(r, scene, buffers)
            assert not replayed, source
            share = example.numpy_share(f.buffers[source], f.buffers["hdr"])
            np.testing.assert_allclose(f.buffers["sourced_share"][..., 0], share, rtol=1e-5, atol=1e-6)
            done = [_frame(r, scene, buffers) for _ in range(3)]
            assert [d[1] for d in done] == [False, True, True], source  # compared, then replayed
            np.testing.assert_array_equal(done[-1][0].buffers["sourced_share"], f.buffers["sourced_share"])
    finally:
        unregister_pass(Sourced)

    class Blind(_sourced(example)):  # the same pass, its source not in its replay key
        name, outputs = "blind_share", (Output("blind_share", "r32float", "full"),)
        replayable = True  # its own replay_key(): it says so itself (wrongly)

        def replay_key(self, ctx):
            return ()

    buffers = ["blind_share", "direct", "hdr"]
    register_pass(Blind)
    try:
        r = _replaying(Renderer(32, 24, **KW))
        for _ in range(3):  # until a frame is kept for replay
            if r.replay.last is not None:
                break
            _frame(r, scene, buffers)
        assert r.replay.last is not None and not r.replay.last.verified
        r.passes["blind_share"].source = "direct"
        with pytest.warns(WgpuIlWarning, match=r"added pass Blind says replayable = True, but two "
                                               r"frames of the same replay key recorded differently"):
            f, replayed = _frame(r, scene, buffers)
        assert not replayed and not replays(Blind)
        for _ in range(3):  # recorded every time: each frame the source it names
            f, replayed = _frame(r, scene, buffers)
            assert not replayed
            np.testing.assert_allclose(f.buffers["blind_share"][..., 0], example.numpy_share(
                f.buffers["direct"], f.buffers["hdr"]), rtol=1e-5, atol=1e-6)
    finally:
        unregister_pass(Blind)

    register_pass(Blind)  # trusted again; in check mode a change at any frame is found
    try:
        r = _replaying(Renderer(32, 24, **KW))
        r.replay.check = True
        for _ in range(4):
            _frame(r, scene, buffers)
        assert r.replay.checked >= 2
        r.passes["blind_share"].source = "direct"
        with pytest.raises(ReplayMismatch, match="command"):
            _frame(r, scene, buffers)
    finally:
        unregister_pass(Blind)


@replays
def test_registering_and_unregistering_a_pass_records_the_frame_again(example):
    """A pass added while frames replay is in the next frame (recorded, its buffer right), and
    one removed is gone from it (recorded: a replay of the old log would still run it); each
    then replays again."""
    from wgpu_il import Renderer
    from wgpu_il.frame.pass_list import register_pass, unregister_pass
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    buffers = "all"
    r = _replaying(Renderer(32, 24, **KW))
    done = [_frame(r, scene, buffers)[1] for _ in range(5)]
    assert done[-2:] == [True, True], done
    Sourced = _sourced(example)
    register_pass(Sourced)
    try:
        f, replayed = _frame(r, scene, buffers)
        assert not replayed
        np.testing.assert_allclose(f.buffers["sourced_share"][..., 0], f.buffers["indirect_share"][..., 0])
        done = [_frame(r, scene, buffers) for _ in range(4)]
        assert done[-1][1] and "sourced_share" in done[-1][0].buffers
        np.testing.assert_array_equal(done[-1][0].buffers["sourced_share"], f.buffers["sourced_share"])
    finally:
        unregister_pass(Sourced)
    f, replayed = _frame(r, scene, buffers)
    assert not replayed and "sourced_share" not in f.buffers
    assert "sourced_share" not in [p.name for p in r.active_passes()]
    done = [_frame(r, scene, buffers)[1] for _ in range(4)]
    assert done[-1], done


@replays
def test_only_a_pass_that_says_so_is_replayed(example):
    """The default is recorded every time: an added pass that does not say `replayable`, and a
    subclass of a replayable pass with its own record() that does not say so itself (its
    parent's word is about its parent's record); `replayable` must be a bool."""
    from wgpu_il import Renderer
    from wgpu_il.frame.pass_list import register_pass, replays, unregister_pass
    from wgpu_il.scenes.builtins import builtin_scene

    Sourced = _sourced(example)

    class Unsaid(example.IndirectSharePass):  # its own record(), inheriting the word
        name, outputs = "unsaid_share", (Output("unsaid_share", "r32float", "full"),)

        def record(self, encoder, ctx):
            super().record(encoder, ctx)

    class Keyless(Sourced):  # its own replay_key(), inheriting the word
        name, outputs = "keyless_share", (Output("keyless_share", "r32float", "full"),)

        def replay_key(self, ctx):
            return ()

    class Default(ComputePass):  # never said
        name, outputs = "default_share", (Output("default_share", "r32float", "full"),)
        shader, bindings = example.IndirectSharePass.shader, example.IndirectSharePass.bindings
        uses_frame = False
        record = example.IndirectSharePass.record

    class Inherits(example.IndirectSharePass):  # the same record(): the parent's word holds
        name, outputs = "inherits_share", (Output("inherits_share", "r32float", "full"),)

    scene = builtin_scene("cornell")
    for cls, replayed in ((Unsaid, False), (Keyless, False), (Default, False), (Inherits, True)):
        register_pass(cls)
        try:
            assert replays(cls) == replayed, cls.__name__
            r = _replaying(Renderer(24, 20, **KW))
            frames = [_frame(r, scene, [cls.name, "indirect", "hdr"]) for _ in range(5)]
            assert any(d for _, d in frames) == replayed, cls.__name__
            f = frames[-1][0]
            np.testing.assert_allclose(f.buffers[cls.name][..., 0], example.numpy_share(
                f.buffers["indirect"], f.buffers["hdr"]), rtol=1e-5, atol=1e-6)
        finally:
            unregister_pass(cls)
    Odd = type("Odd", (Sourced,), {"name": "odd", "outputs": (), "replayable": "yes"})
    with pytest.raises(SettingsError, match=r"Odd\.replayable must be True or False, got 'yes'"):
        register_pass(Odd)


@replays
def test_a_pass_that_says_replayable_false_after_registering_is_recorded(example):
    """The word is read where frames ask (pass_list.replays), not only at register_pass: a
    pass class set to replayable = False after it was registered (its record() now reads what
    its key does not hold) was still replayed, its frames stale."""
    from wgpu_il import Renderer
    from wgpu_il.frame.pass_list import register_pass, replays, unregister_pass
    from wgpu_il.scenes.builtins import builtin_scene

    scene = builtin_scene("cornell")
    Sourced = register_pass(_sourced(example))
    try:
        r = _replaying(Renderer(24, 20, **KW))
        buffers = ["sourced_share", "indirect", "hdr"]
        assert [_frame(r, scene, buffers)[1] for _ in range(5)][-1]  # replayed
        Sourced.replayable = False
        assert not any(_frame(r, scene, buffers)[1] for _ in range(3))
        assert not replays(Sourced)
    finally:
        unregister_pass(Sourced)


@replays
def test_an_unhashable_replay_key_is_refused_in_one_line(example):
    """A replay_key of a numpy array (a value the pass packs) raised numpy's "truth value of an
    array is ambiguous" from inside the replay's key comparison; a list could change in place
    after the key kept it. Refused with what to return instead."""
    from wgpu_il import Renderer
    from wgpu_il.frame.pass_list import register_pass, unregister_pass
    from wgpu_il.scenes.builtins import builtin_scene

    class Arrayed(_sourced(example)):
        name, outputs = "arrayed_share", (Output("arrayed_share", "r32float", "full"),)
        replayable = True

        def replay_key(self, ctx):
            return np.array([1.0, 2.0])

    register_pass(Arrayed)
    try:
        r, scene = _replaying(Renderer(24, 20, **KW)), builtin_scene("cornell")
        with pytest.raises(SettingsError, match=r"^Arrayed\.replay_key returned an unhashable "
                                                r"ndarray: return a tuple of numbers"):
            for _ in range(3):  # (a frame compares its key with the last one's)
                r.render(scene, buffers=())
    finally:
        unregister_pass(Arrayed)


def _shares_right(example, frame, source, name):
    """The pass's buffer is the share of `source` in this frame (not a stale recording's)."""
    want = example.numpy_share(frame.buffers[source], frame.buffers["hdr"])
    return bool(np.allclose(frame.buffers[name][..., 0], want, rtol=1e-5, atol=1e-6))


@replays
@pytest.mark.parametrize("n, late", [(6, 0), (6, 3), (None, 6)])
def test_an_input_the_key_misses_changed_after_verification_is_caught_within_n_frames(example, n, late):
    """A pass whose replay_key omits its `source`, changed only after the first comparison (so
    that comparison passed): the replays after the change are stale, but at most
    reverify_every − 1 of them (`late` replays into the window: fewer), then the frame
    recorded and compared again is right, the one warning fires, and every frame after it is
    recorded, right. n None: the default (REVERIFY_EVERY), the input changed at frame 10."""
    import warnings

    from wgpu_il import Renderer, WgpuIlWarning
    from wgpu_il.frame.pass_list import register_pass, replays, unregister_pass
    from wgpu_il.frame.replay import REVERIFY_EVERY
    from wgpu_il.scenes.builtins import builtin_scene

    class Blind(_sourced(example)):  # its source not in its replay key
        name, outputs = "blind_share", (Output("blind_share", "r32float", "full"),)
        replayable = True

        def replay_key(self, ctx):
            return ()

    scene = builtin_scene("cornell")
    buffers = ["blind_share", "indirect", "direct", "hdr"]
    register_pass(Blind)
    try:
        r = _replaying(Renderer(32, 24, **KW))
        if n is None:
            n = REVERIFY_EVERY
        r.replay.reverify_every = n
        done = [_frame(r, scene, buffers)[1] for _ in range(4 + late)]  # then replays
        assert done == [False, False, False] + [True] * (1 + late), done
        assert r.replay.verified == 1 and r.replay.reverified == 0
        r.passes["blind_share"].source = "direct"  # changes after the comparison it passed
        got = []
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for _ in range(n + 3):
                before = len(caught)
                f, replayed = _frame(r, scene, buffers)
                warned = [str(w.message) for w in caught[before:]
                          if issubclass(w.category, WgpuIlWarning)]
                got.append((_shares_right(example, f, "direct", "blind_share"), replayed, len(warned)))
                if warned:
                    assert warned[0].startswith("added pass Blind says replayable = True, but "
                                                "two frames of the same replay key recorded "
                                                "differently"), warned
        stale = n - 2 - late  # the replays left in the window when it changed
        assert got[:stale] == [(False, True, 0)] * stale, got  # stale, replayed
        assert got[stale] == (True, False, 1), got  # recorded, compared: right, one warning
        assert got[stale + 1:] == [(True, False, 0)] * (len(got) - stale - 1), got
        assert stale <= n - 1 and not replays(Blind) and r.replay.reverified == 1
    finally:
        unregister_pass(Blind)


@replays
def test_an_honest_pass_is_recorded_only_at_the_reverifications_and_never_warns(example):
    """The example's pass, whose key holds everything it reads: over 3·N frames of a still
    scene, the frames recorded are the first two, its first comparison and one comparison
    every N frames after it; nothing warns and every frame's share is right. A frame of
    built-in passes alone is never recorded again (tests/test_frame_replay.py)."""
    import warnings

    from wgpu_il import Renderer
    from wgpu_il.frame.pass_list import replays
    from wgpu_il.scenes.builtins import builtin_scene

    scene, n, frames = builtin_scene("cornell"), 5, 18
    buffers = ["indirect_share", "indirect", "hdr"]
    r = _replaying(Renderer(32, 24, **KW))
    r.replay.reverify_every = n
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        done = []
        for _ in range(frames):
            f, replayed = _frame(r, scene, buffers)
            _check_share(example, f)
            done.append(replayed)
    # R R (kept) V, then (N − 1 replays, V) ...: frame 2 + k·N compared
    want = [False, False] + [(i % n) != 0 for i in range(frames - 2)]
    assert done == want, done
    assert r.replay.verified == 1 and r.replay.reverified == (frames - 3) // n
    assert replays(example.IndirectSharePass)
