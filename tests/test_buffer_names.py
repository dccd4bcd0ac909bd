"""Renderer.buffer_names(scene) lists exactly what a frame of that scene reads back: every listed
name is in Frame.buffers of render(buffers="all") and of frames(buffers="all") (frames() but
the structure's debug view, which only render() reads), and nothing is read back unlisted. The
emissive view's own texture (emissive.blocked_lowres) is the case that used to differ: it is
listed when the light plan has the view traced, and not when the budget leaves it untraced or
unrecorded."""

import pytest
from test_emissive_vpls import lamp_scene


def cornell():
    import wgpu_il

    return wgpu_il.load_scene("cornell")


def flat_lamp():
    """The lamp scaled to nothing: its material emits, but no emitting triangle has area, so no
    VPL is placed and the frame records no emissive view."""
    import numpy as np

    scene = lamp_scene(light=True, blocker=True)
    scene.meshes[1].transform = np.diag([0.0, 0.0, 0.0, 1.0])
    return scene


SMALL = dict(rsm_size=32, kernel=3, vpl_level=0, emissive_vpls=16, grid=8)

CASES = {
    # (scene, settings, emissive.blocked_lowres listed)
    "emitters and a spot, traced": (lambda: lamp_scene(light=True, blocker=True),
                                    dict(shadows="grid"), True),
    "emitters alone": (lambda: lamp_scene(light=False, blocker=True), dict(shadows="brute"), True),
    "emitters beyond max_shadowed_lights": (lambda: lamp_scene(light=True, blocker=True),
                                            dict(shadows="brute", max_shadowed_lights=1), False),
    "emitters beyond max_il_lights": (lambda: lamp_scene(light=True, blocker=True),
                                      dict(shadows="brute", max_il_lights=1), False),
    "emitters without area": (flat_lamp, dict(shadows="brute"), False),
    "bounces=2": (cornell, dict(shadows="grid", bounces=2), False),
}


@pytest.mark.gpu
@pytest.mark.parametrize("case", list(CASES))
def test_listed_buffers_are_exactly_the_readable_ones(case):
    import warnings

    from wgpu_il import Renderer

    make_scene, settings, emissive_traced = CASES[case]
    scene = make_scene()
    r = Renderer(24, 16, **SMALL, **settings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the budget's warning: what it says is tested elsewhere
        listed = r.buffer_names(scene)
        rendered = set(r.render(scene, buffers="all").buffers)
        piped = set(next(iter(r.frames(scene, [None], depth=2, buffers="all"))).buffers)
    debug = r.structure.debug_buffer if r.structure is not None else None
    assert len(listed) == len(set(listed))
    assert set(listed) == rendered, (sorted(set(listed) - rendered), sorted(rendered - set(listed)))
    assert set(listed) - {debug} == piped
    assert ("emissive.blocked_lowres" in listed) == emissive_traced
    if case == "bounces=2":
        assert {"bounce2.position", "bounce2.normal", "bounce2.flux", "bounce2.lowres"} <= rendered
    # a list of every listed name reads back too (render() checks a list against the same names)
    assert set(r.render(scene, buffers=listed).buffers) >= set(listed)


#: settings (and scene) under which each of frame.readback.MADE_WITH's entries' names is made, as its
#: text says: (a name of the entry, the settings its text names, the scene)
MADE_WITH_CASES = [
    ("il.far_lowres", dict(il="hybrid"), "cornell"),
    ("vpl.position", dict(il="kernel", vpl_level=1), "cornell"),
    ("il.temporal", dict(temporal=0.5), "cornell"),
    ("il.lowres", dict(il="full"), "cornell"),
    ("shadow.blocked", dict(shadows="auto"), "cornell"),
    ("bounce2.lowres", dict(bounces=2), "cornell"),
    ("emissive.il_lowres", dict(shadows="brute"), "cornell_lamp"),
    ("grid.occupancy", dict(shadows="grid"), "cornell"),
    ("lightmap.occupancy", dict(shadows="lightmap"), "cornell"),
    ("shadow_map.depth", dict(direct_shadows="map", shadows="bvh"), "cornell"),
]


@pytest.mark.gpu
def test_a_buffer_these_settings_do_not_make_is_refused_naming_the_settings_that_do():
    """`render --il off --buffer il.lowres` said "unknown buffer(s) ['il.lowres']", as of a
    typo: a newcomer could not tell a misspelt name from one another mode makes. Now the
    message names the settings that make it (frame.readback.MADE_WITH), which do; a typo gets the
    near name; and every name some frame lacks has an entry."""
    import warnings

    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.errors import SceneError
    from wgpu_il.frame.readback import MADE_WITH, known_buffer_names

    bare = Renderer(16, 12, il="off", shadows="off", rsm_size=32, kernel=3)
    # the package's own names: a pass class a test defined (test_example_pass's, alive once it
    # ran: this failed after it) is no name of the package's, MADE_WITH or not
    sometimes = ((known_buffer_names() & known_buffer_names(package_only=True))
                 - set(bare.buffer_names(wgpu_il.load_scene("cornell"))))
    assert [n for n in sorted(sometimes) if not any(n.startswith(p) for p, _ in MADE_WITH)] == []
    assert all(any(n.startswith(p) for n, *_ in MADE_WITH_CASES) for p, _ in MADE_WITH)  # each tried
    for name, settings, scene_name in MADE_WITH_CASES:
        scene = wgpu_il.load_scene(scene_name)
        off = dict(il="off") if name != "shadow_map.depth" else dict(shadows="bvh")
        with pytest.raises(SceneError) as refused, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cornell_lamp with il="off": its emitters' warning
            Renderer(16, 12, rsm_size=32, kernel=3, **off).render(scene, buffers=[name])
        text = str(refused.value)
        needs = next(t for prefixes, t in MADE_WITH if name.startswith(prefixes))
        assert text.startswith(f"buffer {name!r} is not produced with these settings: it needs {needs};")
        made = Renderer(16, 12, rsm_size=32, kernel=3, **settings).buffer_names(scene)
        assert name in made, (name, settings)
    with pytest.raises(SceneError, match=r"^unknown buffer 'gbuffer\.normals' \(did you mean "
                                         r"'gbuffer\.normal'\?\); a frame of these settings can "
                                         r"have \["):
        bare.render(wgpu_il.load_scene("cornell"), buffers=["gbuffer.normals"])


# -- a name checked at the call (API audit 14): 'indirekt' was reported at the first frame
# (frames(): when the caller pulled it), after the upload, the recording and the GPU's work


@pytest.mark.gpu
@pytest.mark.parametrize("call", ["frames", "render", "FrameLoop"])
def test_an_unknown_buffer_is_refused_at_the_call_naming_the_nearest(call):
    from wgpu_il import Renderer
    from wgpu_il.errors import SceneError
    from wgpu_il.frame.loop import FrameLoop, FrameRequest

    r = Renderer(24, 16, **SMALL, shadows="off")
    scene = cornell()
    prepared = []
    request = FrameRequest(prepare=lambda s: prepared.append(s))
    start = {"frames": lambda: r.frames(scene, [request], buffers=["rsm.flux", "indirekt"]),
             "render": lambda: r.render(scene, buffers=["rsm.flux", "indirekt"]),
             "FrameLoop": lambda: FrameLoop(r, buffers=["rsm.flux", "indirekt"])}[call]
    with pytest.raises(SceneError, match=r"^unknown buffer 'indirekt' \(did you mean 'indirect'\?\); "
                                         r"a frame of these settings can have \['rsm\.depth'.*'rsm\.flux'"):
        start()  # frames(): the call itself, not the first next()
    assert prepared == [] and r.gpu_scene is None  # no frame was begun: nothing uploaded


@pytest.mark.gpu
def test_a_debug_view_asked_of_frames_is_refused_at_the_call():
    from wgpu_il import Renderer
    from wgpu_il.errors import SceneError

    r = Renderer(24, 16, **SMALL, shadows="grid")
    with pytest.raises(SceneError, match=r"^buffer 'grid\.occupancy' is read from the structure "
                                         r"after the frame: use render\(\)"):
        r.frames(cornell(), [None], buffers=["grid.occupancy"])
    with pytest.raises(SceneError, match=r"^buffers 'hdr' and 'display' are the image itself"):
        r.frames(cornell(), [None], buffers=["hdr"], read_image=False)
    assert r.gpu_scene is None


@pytest.mark.gpu
def test_a_name_only_some_requests_have_passes_the_call_and_is_checked_per_frame():
    """emissive.blocked_lowres: the emitters' traced view, within max_shadowed_lights=1 when they
    light the frame alone (lights=[]), beyond it beside the spot: the call lets the name through
    (some request of the sequence has it), the frame without it says so at that frame."""
    import warnings

    from wgpu_il import Renderer
    from wgpu_il.errors import SceneError
    from wgpu_il.frame.loop import FrameRequest

    r = Renderer(24, 16, **SMALL, shadows="brute", max_shadowed_lights=1)
    scene = lamp_scene(light=True, blocker=True)
    frames = r.frames(scene, [FrameRequest(lights=[]), FrameRequest()], depth=1,
                      buffers=["emissive.blocked_lowres"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the budget's warning of the second frame
        first = next(frames)
        assert set(first.buffers) == {"emissive.blocked_lowres"}
        with pytest.raises(SceneError, match=r"^buffer\(s\) \['emissive\.blocked_lowres'\] are "
                                             r"not in this frame, which its lights and scene "
                                             r"decide .*max_shadowed_lights.*; it has \['rsm"):
            next(frames)


def cornell_with_hidden_detail():
    """The Cornell box with a 16,562-triangle sheet under its floor: past AUTO_BVH_MIN_TRIANGLES
    and _CPU, so shadows="auto" picks the BVH (and, with it, traced direct shadows)."""
    import numpy as np

    from wgpu_il import Mesh

    scene = cornell()
    n = 91
    xs = np.linspace(-0.25, 0.25, n + 1)
    grid = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)
    positions = np.column_stack([grid[:, 0], np.full(len(grid), -0.05), grid[:, 1]])
    corner = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).reshape(-1)
    quads = np.stack([corner, corner + 1, corner + n + 2, corner, corner + n + 2, corner + n + 1], 1)
    scene.meshes.append(Mesh("sheet", positions.astype(np.float32),
                             quads.reshape(-1, 3).astype(np.uint32)))
    return scene


@pytest.mark.gpu
def test_buffer_names_of_a_scene_follow_the_auto_shadows_pick_for_that_scene():
    """shadows="auto" picks grid or BVH by each frame's blocker triangles, but buffer_names(scene)
    answered with the renderer's last pick: a fresh renderer listed a big scene's frame
    grid.occupancy and shadow_map.depth, which its BVH frame (direct shadows traced) lacks, so
    render(big, buffers=r.buffer_names(big)) was refused; after that frame, the small scene's
    list lacked its grid.occupancy."""
    from wgpu_il import Renderer

    small, big = cornell(), cornell_with_hidden_detail()
    r = Renderer(16, 12, rsm_size=32, kernel=3)
    listed = r.buffer_names(big)
    assert "grid.occupancy" not in listed and "shadow_map.depth" not in listed
    frame = r.render(big, buffers=listed)
    assert frame.stats["shadow_structure"] == "bvh" and set(frame.buffers) == set(listed)
    assert "grid.occupancy" in r.buffer_names(small)
    assert r.frame_settings.shadows == "bvh"  # listing another scene leaves the frame's pick
