"""The frame's passes in order: FRAME_PASSES, the built-in list of (pass class, enabled(settings))
that follows docs/PIPELINE.md's frame table and drives both texture allocation and recording,
and the passes added to it from outside the package (`register_pass`).

An added pass runs once per frame, after the light loop (with several light views, on their
sums), right after the built-in or added pass it names (`after`, the composite by default): a
post-process or analysis pass that reads the frame's textures by name and writes its own
outputs, which then are `Frame.buffers` keys like any pass's. `examples/add_pass.py` adds one
(docs/ARCHITECTURE.md "How to add a pass"; tested by tests/test_example_pass.py).

A frame with an added pass is replayed (frame/replay.py) only when the pass says its record()
reads nothing but what the replay's key holds (`replayable = True`) and what its
`replay_key(ctx)` returns, on the class that defines its record() (`replays`); then before its
first replay, and again after every 63 replays (frame.replay.REVERIFY_EVERY), the frame is
recorded once more and compared with the recording it would replay, and a pass whose two
recordings differ is recorded every time from then on, said in one warning (`distrust`): an
input its replay_key misses shows at most 63 stale frames in a row. Otherwise it is recorded
every time, as the built-in passes outside frame.replay.REPLAYABLE are.
"""

from __future__ import annotations

import weakref

from ..core.messages import warn
from ..errors import SettingsError
from ..passes.base import ComputePass, shadows_on, temporal_on
from ..passes.blocked import BlockedLightPass, StructureBuildPass
from ..passes.blocked_blur import BlockedBlurPass
from ..passes.bounce2 import BOUNCE2_PASSES, bounce2_on
from ..passes.composite import CompositePass
from ..passes.direct import DirectLightPass
from ..passes.direct_traced import DirectTracedPass, direct_map_on, direct_traced_on
from ..passes.far_field import FarFieldPass, FarUpsamplePass, FarVplMapPass, NearUpsamplePass, hybrid_on
from ..passes.gbuffer import GBufferPass
from ..passes.indirect import IndirectLightPass
from ..passes.rsm import RsmPass, RsmUnpackPass
from ..passes.shadow_map import ShadowMapPass
from ..passes.temporal import TemporalFilterPass, TemporalHistoryPass
from ..passes.tonemap import TonemapPass
from ..passes.upsample import BilateralUpsamplePass
from ..passes.vpl_map import VplMapPass, vpl_map_on
from .readback import known_buffer_names, package_pass_names


def _always(settings) -> bool:
    return True


def _il_on(settings) -> bool:
    return settings.gather.gathers


def _single_gather(settings) -> bool:
    """IL on, gathered by the indirect pass alone (not the hybrid's near + far)."""
    return settings.gather.single_pass


#: The frame, in docs/PIPELINE.md's order: (pass class, enabled(settings)). Passes that are on
#: get their textures allocated and are recorded in this order (docs/ARCHITECTURE.md).
FRAME_PASSES = (
    # the raster passes first, the G-buffer's (its unpack a compute pass) last: the compute
    # passes after it then share one WebGPU compute pass (frame/encoder.py), one fewer to begin
    (RsmPass, _always),                   # 2. RSM from the light (VPLs)
    (ShadowMapPass, direct_map_on),       # 2c. the direct light's shadow map (depth, own size)
    (GBufferPass, _always),               # 1. G-buffer from the camera (+ its unpack)
    (RsmUnpackPass, _always),             # 2. the RSM's packed texels → position, normal, flux
    (DirectLightPass, direct_map_on),     # direct light: G-buffer and shadow map only
    (DirectTracedPass, direct_traced_on), # or its shadows traced through the BVH (built here)
    (VplMapPass, vpl_map_on),             # 2b. RSM texels merged into the VPL map
    (IndirectLightPass, _il_on),          # 3. indirect light at low resolution (hybrid: near field)
    (BilateralUpsamplePass, _single_gather),  # 4. bilateral upsampling
    (NearUpsamplePass, hybrid_on),        # 4. hybrid: the near field's upsampling
    (FarVplMapPass, hybrid_on),           # 3b. hybrid: the coarse VPL map of the far field
    (FarFieldPass, hybrid_on),            # 3b. hybrid: the far field at ¼ res (or by pass 6)
    (StructureBuildPass, shadows_on),     # 5. the shadow structure's build (passes/structures)
    (BlockedLightPass, shadows_on),       # 6. blocked IL at low resolution (+ far field: fused)
    (FarUpsamplePass, hybrid_on),         # 4b. hybrid: near + upsampled far → il.upsampled
    (BlockedBlurPass, shadows_on),        # 7. its bilateral blur + upsampling
    *((cls, bounce2_on) for cls in BOUNCE2_PASSES),  # 7c. bounces=2: passes/bounce2.py
    (TemporalFilterPass, temporal_on),    # 7b. net IL blended with last frame's, reprojected
    (CompositePass, _always),             # 8. composite
    (TemporalHistoryPass, temporal_on),   # 7b. this frame becomes next frame's history
    (TonemapPass, _always),               # 9. tonemap
)

#: the built-in passes recorded once per frame after the light loop, on the light views' sums
#: (lights/loop.py): where an added pass may go
AFTER_LIGHTS = (*BOUNCE2_PASSES, TemporalFilterPass, CompositePass, TemporalHistoryPass, TonemapPass)

#: passes added by register_pass: class → (enabled, the class it follows)
_added: dict[type, tuple] = {}
#: the added passes whose frames are replayed (register_pass: `replays`), less those whose
#: recording a frame found not to repeat (`distrust`)
_replayable: set = set()
#: passes unregistered (and not registered again): what renderers drop from their caches
_removed: weakref.WeakSet = weakref.WeakSet()
_version = 0
_ordered: tuple[int, tuple] | None = None


def register_pass(cls: type, enabled=_always, after: type = CompositePass) -> type:
    """Add `cls` (a ComputePass subclass with a `name`, `shader`, `bindings` and `outputs`) to
    every renderer's frame, once per frame after the light loop, right after the pass `after`
    (a built-in pass recorded after the lights, `AFTER_LIGHTS`, or an added one), where
    `enabled(settings)` holds. Renderers pick it up at their next frame. Returns `cls`, so it
    can decorate the class. Refuses a class already in the frame, an `after` that is not
    recorded after the lights and a name that another pass has."""
    if not (isinstance(cls, type) and issubclass(cls, ComputePass)):
        raise SettingsError(f"register_pass takes a ComputePass subclass, got {cls!r}")
    if cls in _added or any(cls is c for c, _ in FRAME_PASSES):
        raise SettingsError(f"{cls.__name__} is already one of the frame's passes "
                            f"(unregister_pass({cls.__name__}) first)")
    if after not in AFTER_LIGHTS and after not in _added:
        raise SettingsError(
            f"an added pass runs once per frame after the light loop: after= must be one of "
            f"{[c.__name__ for c in AFTER_LIGHTS]} or an added pass, got {getattr(after, '__name__', after)!r}")
    if not callable(enabled):
        raise SettingsError(f"register_pass's enabled must be a function of the settings, got {enabled!r}")
    if not isinstance(cls.replayable, bool):
        raise SettingsError(f"{cls.__name__}.replayable must be True or False, got {cls.replayable!r}")
    # the package's own pass names (the light sum's too: Frame.timings keys) and those added
    names = package_pass_names() | {c.name for c, _ in FRAME_PASSES} | {c.name for c in _added}
    # every texture the package's passes may write, not only the frame list's: a light sum's
    # (lights.sum0.direct), the emissive view's, a scratch one. Two passes writing one
    # texture of that name made a silently wrong frame (the clash check knew FRAME_PASSES only)
    outputs = ({o.name for c, _ in frame_passes() for o in c.outputs}
               | known_buffer_names(package_only=True))
    clash = ([cls.name] if cls.name in names else []) + [o.name for o in cls.outputs if o.name in outputs]
    if clash:
        raise SettingsError(f"{cls.__name__}'s names {clash} are another pass's: a pass's name "
                            f"times it and its outputs are Frame.buffers keys, so each is one pass's")
    _changed()
    _added[cls] = (enabled, after)
    _removed.discard(cls)
    if _opted_in(cls):
        _replayable.add(cls)
    return cls


def _opted_in(cls) -> bool:
    """`cls.replayable` is True where the class that says so defines record() and
    replay_key() or inherits them: a subclass that records otherwise (its own record(), or a
    replay_key() holding less) is not replayed on its parent's word, it says so itself."""
    def owner(name):
        return next(c for c in cls.__mro__ if name in c.__dict__)

    said = owner("replayable")
    return said.replayable is True and all(issubclass(said, owner(m)) for m in ("record", "replay_key"))


def replays(cls) -> bool:
    """Frames with this added pass may be replayed (frame/replay.py's key asks): registered
    opted in, and saying so still (`replayable` read here too: a class set to False after
    register_pass, its record() now reading what its key does not hold, was replayed stale)."""
    return cls in _replayable and cls.replayable is True


def distrust(classes, what: str) -> None:
    """The frame of these added passes recorded differently from the recording its key would
    have replayed (`what` differs; frame/replay.py compares them before a first replay and
    every REVERIFY_EVERY frames after it): the built-in passes are tested to repeat, so one of
    these read something its replay_key does not hold. Their frames are recorded every time
    from now on, said in one warning."""
    names = sorted(c.__name__ for c in classes if c in _replayable)
    if names:  # before they are dropped: a warning made an error says so again next frame
        which = (f"added pass {names[0]} says" if len(names) == 1
                 else f"added passes {', '.join(names)} say")
        warn(f"{which} replayable = True, but two frames of the same replay key recorded "
             f"differently ({what.split(':')[0]}): such frames are recorded every time from now "
             f"on (return what record() reads from replay_key(ctx), or set replayable = False)")
    _replayable.difference_update(classes)


def unregister_pass(cls: type) -> None:
    """Remove an added pass (and the passes added after it) from the frame."""
    if cls not in _added:
        raise SettingsError(f"{getattr(cls, '__name__', cls)!r} is not an added pass")
    _changed()
    for follower in [c for c, (_, after) in _added.items() if after is cls]:
        unregister_pass(follower)
    del _added[cls]
    _replayable.discard(cls)
    _removed.add(cls)


def _changed():
    global _version
    _version += 1


def version() -> int:
    """Changes whenever a pass is added or removed: what a renderer's active passes are keyed by."""
    return _version


def drop_removed(pass_cache: dict, textures) -> bool:
    """Take the instances of unregistered passes out of a renderer's pass cache (keys
    (class, ...)) and their outputs out of its textures: each renderer kept the pipeline, bind
    groups and full-size textures of every pass ever added (a notebook re-running its cell made
    a new one each time). Frames in flight keep what they recorded (wgpu frees it once they
    are done). True if anything was dropped."""
    gone = [key for key in pass_cache if key[0] in _removed]
    for key in gone:
        for out in pass_cache.pop(key).outputs:
            for table in (textures.textures, textures.specs, textures.views):
                table.pop(out.name, None)
    return bool(gone)


def after_lights() -> tuple[type, ...]:
    """The passes recorded once after the light loop (lights/loop.py): AFTER_LIGHTS and every
    added pass."""
    return AFTER_LIGHTS + tuple(_added)


def added_passes() -> tuple[type, ...]:
    """The added pass classes (recorded once per frame, after the lights: lights/loop.py)."""
    return tuple(_added)


def frame_passes() -> tuple:
    """FRAME_PASSES with the added passes each right after the pass it follows (in the order
    they were added among those following the same one)."""
    global _ordered
    if _ordered is not None and _ordered[0] == _version:
        return _ordered[1]
    order = list(FRAME_PASSES)
    for cls, (enabled, after) in _added.items():
        at = max(i for i, (c, _) in enumerate(order) if c is after or _follows(c, after))
        order.insert(at + 1, (cls, enabled))
    _ordered = (_version, tuple(order))
    return _ordered[1]


def _follows(cls, anchor) -> bool:
    """`cls` was added after `anchor`, directly or through other added passes."""
    while cls in _added:
        cls = _added[cls][1]
        if cls is anchor:
            return True
    return False
