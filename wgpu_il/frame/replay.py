"""A frame's passes recorded once and replayed while nothing they record from changed.

Recording a single-light frame runs every pass's Python (`Pass.record`: parameter keys, bind
group caches, descriptors, dispatch sizes) to make ~70 native calls that are the same from one
frame to the next (cornell's grid frame: 65, its compute passes in one shared compute pass).
Why: that Python alone (the passes recording into an encoder that does nothing) took 0.38 ms
of cornell's 64×64 grid frame on lavapipe, more than the ~0.3 ms its native calls and
wgpu-native's finish take; a replay of the same frame is its native calls, ~0.3 µs of Python
each, and the key (~35 µs); benchmarks/results/frame-cpu-lavapipe-2026-12-17b.md
has the loop's CPU ms before and after. FrameReplay logs what the passes record
(frame.encoder.FrameEncoder.log: every compute-pass, render-pass and encoder command, with the
objects it binds), the uniform slots they add (FrameUniforms.add, in order), the timer's pass
names and each blocked-IL trace's chunking; the next frame with the same `key` makes the same
native calls from that log instead of running the passes (a loop over prepared cffi
arguments, each run of compute-pass calls one inner loop; a bind group already set with the
same offsets in the same compute pass is not set again), adds the same uniform slots (each
must land at its recorded offset, else the frame is recorded) and sets the same timer and
trace state.

The key holds everything the replayable passes (REPLAYABLE: the frame of every `il` mode, with
or without indirect shadows, of one light view or several; no temporal filter, second bounce,
traced direct light, emissive view, light-space structures or light-view hooks) record from: the frame's settings
object, light kind and passes, the texture and uniform-buffer generations, the bind groups and
sizes of the FrameContext, how many uniform slots and bytes its camera and light views take
(not what they hold: those passes read the camera and the light through the slots' offsets
only, so a moving camera or light replays), the scene's geometry buffers and version, the
timer's query set, the frame's storage buffers, the per-frame state of the passes that keep some (the
blocked pass's VPL chunk and buffers, the indirect pass's partial sums) and the module switches
they read as they record (passes/far_field.py FUSE_FAR_FIELD and FAR_THIN, passes/direct_batch.py
ENABLED and LIGHTS_PER_DISPATCH, gpu/resources.py PASS_LABELS: each set from an environment
variable at import, and by tests on the module between two frames of one renderer, which then
replayed the other setting's recording; ENABLED the pass list held already, the batch's pass
being one of `passes` only where it lights). The structure's build
pass is never replayed: it runs at its place in the log every frame (StructureBuildPass.record,
so its keep-or-build decision and its `kept` count are the frame's own), and a frame is kept
for replay only when that pass recorded nothing (a kept build, or brute force); the key holds
the structure's build_key and whether it keeps, so a frame that must build records afresh. A
frame whose recording logged a command the log cannot repeat (a plain render pass, the encoder
taken directly, a uniform buffer grown mid-frame), or that changed its own key (a buffer a
pass made on its first frame), is recorded again next frame.

A pass added from outside the package (pass_list.register_pass) is replayed when it says its
record() reads nothing but what the key holds (`replayable = True`, on the class that defines
its record() and replay_key()) and what its `replay_key(ctx)` returns (in the key); any other
added pass records its frames every time. Its word is checked: a recording with added passes is
not replayed until the next frame of its key, recorded once more, recorded the same
(`Recording.verified`); where they differ, the added pass whose part of the log or uniform
slots differs (record_pass logs marks around each, Recording.at_fault) is recorded every time
from then on, said in one warning (pass_list.distrust). That finds an input the key misses
that changes from frame to frame (a time or a frame count it packs). One that changes only
after that first comparison (an attribute it picks a texture by, set later) is found by the
same comparison made again: a verified recording with added passes is replayed at most
REVERIFY_EVERY − 1 = 63 frames in a row (`Recording.left`), and the next frame of its key is
recorded and compared with it. The guarantee: frames are stale at most 63 in a row
(those replayed after such an input changed, before the next comparison); the compared frame
is recorded, so right, finds the difference, warns once, and from then on the pass's frames
are recorded every time, right. An input that changes and changes back between two
comparisons is not found (its frames in between were stale, at most 63); check mode (below)
finds it at the first frame. replay_key must return every such input: the net is a bound on
the damage, not a licence. A recording of built-in passes alone is never compared again (they
are tested to record the same for one key: tests/test_frame_replay.py). What it costs: a
compared frame is a recorded one plus the comparison (the logs as lists, ~70 tuples; the
recording kept is the compiled one already replayed), on cornell's 64×64 isolated frame with
examples/add_pass.py's pass ~0.9 ms against 0.41 replayed: ~0.008 ms a frame amortised over
64 (~2 %), ~0.09 ms (~6 %) with cornell4's nine light views
(benchmarks/results/added-pass-reverify-lavapipe-2026-12-18.md has the figures, and N = 32
and 128). Why replayed at all: one added pass made every frame run the whole frame's
Python: cornell's 64×64 frame with examples/add_pass.py's pass took 0.75 ms of CPU recorded,
0.42 replayed (isolated, lavapipe host; benchmarks/results/added-pass-replay-lavapipe-2026-12-18.md).

A frame of several light views (lights.loop.record_light_views: each view's passes, the light
sums between them) replays the same way: its key is the single frame's over every pass instance
it records (lights.loop.light_view_passes) plus each view's kind, uniform slot, budget flags,
trace thinning and VPL source (views_key). Why: cornell4's nine views recorded ~600 native
calls through ~110 passes' Python, 4.5 ms of a 6.3 ms isolated frame on the lavapipe host
(benchmarks/results/frame-cpu-lavapipe-2026-12-17d.md has before and after).

One recording is kept: the last frame's, replayed only by the frame right after it with the
same key (a frame of other settings in between records again), so the passes' own caches
(Packed params, bind groups, workgroup counts) already hold what that key records.

WGPU_IL_FRAME_REPLAY=0 records every frame (to compare). WGPU_IL_CHECK_REPLAY=1 (or
`FrameReplay.check`) records every frame and, where a replay would have been made, checks that
the recording equals the log replayed (ReplayMismatch otherwise): tests/test_frame_replay.py
runs frame sequences that way.
"""

from __future__ import annotations

import os

from ..errors import SettingsError
from ..gpu import resources as gpu_resources
from ..lights.view_structures import builds_per_view
from ..passes import direct_batch, far_field
from ..passes.blocked import BlockedLightPass, StructureBuildPass
from ..passes.blocked_blur import BlockedBlurPass
from ..passes.composite import CompositePass
from ..passes.direct import DirectLightPass, UnshadowedDirectPass
from ..passes.direct_batch import DirectBatchPass
from ..passes.far_field import FarFieldPass, FarUpsamplePass, FarVplMapPass, NearUpsamplePass
from ..passes.gbuffer import GBufferPass
from ..passes.indirect import IndirectLightPass
from ..passes.light_sum import LightSumPass
from ..passes.rsm import RsmPass, RsmUnpackPass
from ..passes.shadow_map import ShadowMapPass
from ..passes.tonemap import TonemapPass
from ..passes.upsample import BilateralUpsamplePass
from ..passes.vpl_map import VplMapPass
from . import encoder as fe
from . import pass_list
from .encoder import UNREPLAYABLE

#: the pass classes (exactly these, not subclasses) whose record() reads nothing but what the
#: key holds; a frame with any other pass is recorded every time, but for the added passes that
#: say theirs does (pass_list.replays: `replayable = True`, their replay_key(ctx) in the key)
REPLAYABLE = frozenset((
    GBufferPass, RsmPass, RsmUnpackPass, ShadowMapPass, DirectLightPass, VplMapPass, IndirectLightPass,
    BilateralUpsamplePass, NearUpsamplePass, FarVplMapPass, FarFieldPass, FarUpsamplePass,
    StructureBuildPass, BlockedLightPass, BlockedBlurPass, CompositePass, TonemapPass,
    # several light views (lights.loop.record_light_views): their sums, and the direct light of
    # a view over the shadow budget, and the batch of those over both budgets (its records are
    # the views' slots, which views_key holds: passes/direct_batch.py)
    LightSumPass, UnshadowedDirectPass, DirectBatchPass))
#: passes run at their place in every replay (they decide per frame, and record nothing then)
LIVE = frozenset((StructureBuildPass,))

ENABLED = os.environ.get("WGPU_IL_FRAME_REPLAY", "") != "0"
CHECK = os.environ.get("WGPU_IL_CHECK_REPLAY", "") not in ("", "0")
#: a verified recording with added passes is replayed at most REVERIFY_EVERY − 1 frames in a
#: row: the next frame of its key is recorded once more and compared, as its first
#: verification was (FrameReplay.reverify_every; the module docstring says why and what it
#: costs). A recording of built-in passes alone is replayed for as long as its key holds
REVERIFY_EVERY = 64
#: `Recording.left` of a recording of built-in passes alone: never re-verified
_TRUSTED = 1 << 62


class ReplayError(RuntimeError):
    """A replay found the frame not to be what was recorded (never silently used)."""


class ReplayMismatch(ReplayError):
    """Check mode: a frame's recording differs from the log its key would have replayed."""


class _Tripwire:
    """What a LIVE pass records into during a replay: its frame token, and nothing else."""

    __slots__ = ("frame",)

    def __init__(self, frame):
        self.frame = frame

    def __getattr__(self, name):
        raise ReplayError(f"a replayed frame's live pass recorded a command ({name}): its "
                          "recording recorded none")


class Recording:
    """One frame's log (FrameEncoder.log) and what else its passes set: the uniform slots added
    (bytes and offsets, in order), the timer's names and wanted count, each trace's layout."""

    __slots__ = ("key", "keep", "log", "slots", "timer", "layouts", "ops", "added", "verified",
                 "mark", "left")

    def __init__(self, key, keep, log, slots, timer, layouts, added=(), mark=0):
        self.key, self.keep, self.log, self.slots = key, keep, log, slots
        self.mark = mark  # the uniform slots before the recording's first (`slots` follow)
        self.timer, self.layouts = timer, layouts
        self.ops = None  # compile(): the native calls a replay makes
        #: the added passes it recorded (register_pass); until a frame of the same key recorded
        #: the same (`verified`), it is not replayed: their word is checked, and checked again
        #: every REVERIFY_EVERY frames
        self.added = added
        self.verified = not added
        #: replays left before a frame of its key is recorded and compared instead (0: the
        #: next one is; FrameReplay sets it when a comparison finds the recording the same)
        self.left = 0 if added else _TRUSTED

    def same(self, other) -> str | None:
        """None when `other` recorded what this did, else what differs first."""
        if self.slots != other.slots:
            return "uniform slots"
        if self.timer != other.timer:
            return "timer names"
        if self.layouts != other.layouts:
            return "trace layouts"
        if len(self.log) != len(other.log):
            return f"{len(self.log)} commands recorded, {len(other.log)} replayed"
        try:  # the logs equal as lists (~70 tuples compared in C, not _same_command's Python)
            if self.log == other.log:
                return None
        except Exception:  # a value that does not compare as a whole (a numpy array's
            pass  # ValueError, or a warning made an error): the command-by-command answer
        for i, (a, b) in enumerate(zip(self.log, other.log)):
            if not _same_command(a, b):
                return f"command {i}: {a!r} recorded, {b!r} replayed"
        return None

    def spans(self) -> list:
        """(pass, log slice, uniform slots) of each added pass's part of the recording, from
        the marks record_pass logged around it."""
        out, start = [], None
        for i, op in enumerate(self.log):
            if op[0] == "added":
                if op[1] is not None:
                    start = (op[1], i, op[2])
                else:
                    p, i0, m0 = start
                    out.append((p, slice(i0, i + 1), self.slots[m0 - self.mark:op[2] - self.mark]))
        return out

    def at_fault(self, other) -> tuple:
        """The added pass classes whose part of the log or uniform slots differs from other's
        (same() found a difference); all of them where it lies outside their parts (no
        built-in pass records differently for one key: tests/test_frame_replay.py)."""
        mine, theirs = self.spans(), other.spans()
        if len(mine) == len(theirs):
            found = {type(p): None for (p, a, slots), (q, b, other_slots) in zip(mine, theirs)
                     if p is not q or slots != other_slots or len(self.log[a]) != len(other.log[b])
                     or not all(map(_same_command, self.log[a], other.log[b]))}
            if found:
                return tuple(found)
        return self.added

    @property
    def raw_calls(self) -> int:
        """wgpu-native calls a replay makes without wgpu-py's wrapper (benchmarks count them)."""
        return sum(len(op[1]) if op[0] == 1 else {6: 1, 8: 2}.get(op[0], 0)
                   for op in self.ops or ())

    def compile(self):
        """The log as (code, ...) tuples of the native calls and their prepared arguments. The
        compute-pass commands call wgpu-native without wgpu-py's error capture (`lib`, not
        `libf`): wgpu-native validates them when the encoder is finished, and reports what it
        finds there (wgpuCommandEncoderFinish, through `libf`: raised as GPUValidationError);
        the capture's Python (a thread-local stack pushed and popped) was ~1 µs of each call."""
        L, ops = fe.LIB, []
        bound = {}  # index → (group, offsets) set last in the open compute pass
        for op in self.log:
            tag = op[0]
            if tag == "pipe":
                ops.append((1, L.wgpuComputePassEncoderSetPipeline, (op[1]._internal,)))
            elif tag == "bind":
                last = bound.get(op[1])
                if last is not None and last[0] is op[2] and last[1] == op[3]:
                    # set already in this pass (the FRAME group of consecutive passes): a bind
                    # group stays set across set_pipeline (WebGPU; wgpu-core binds it again
                    # itself where a new pipeline layout disturbs it)
                    continue
                bound[op[1]] = op[2:]
                ops.append((1, L.wgpuComputePassEncoderSetBindGroup,
                            (op[1], op[2]._internal, len(op[3]), fe.c_offsets(op[3]))))
            elif tag == "disp":
                ops.append((1, L.wgpuComputePassEncoderDispatchWorkgroups, op[1:]))
            elif tag == "dispi":
                ops.append((1, L.wgpuComputePassEncoderDispatchWorkgroupsIndirect,
                            (op[1]._internal, op[2])))
            elif tag == "ts":
                ops.append((1, L.wgpuComputePassEncoderWriteTimestamp,
                            (op[1]._internal, op[2])))
            elif tag == "cbegin":
                bound = {}
                ops.append((0, op[1]))
            elif tag == "cend":
                ops.append((2,))
            elif tag in ("push", "pop"):
                ops.append((3, f"{tag}_debug_group", op[1:]))
            elif tag == "enc":
                ops.append((4, op[1], op[2], op[3]))
            elif tag == "rbegin":
                ops.append((5, op[3]))
            elif tag == "r" and op[1] == "execute_bundles" and not op[3]:
                bundles = op[2][0]
                ops.append((6, L.wgpuRenderPassEncoderExecuteBundles, (len(bundles), fe.FFI.new(
                    "WGPURenderBundle[]", [b._internal for b in bundles]))))
            elif tag == "r" and op[1] == "set_viewport" and not op[3]:
                ops.append((6, L.wgpuRenderPassEncoderSetViewport, tuple(map(float, op[2]))))
            elif tag == "r" and op[1] == "end" and not op[2] and not op[3]:
                ops.append((8,))
            elif tag == "live":
                ops.append((7, op[1]))
            elif tag == "added":  # record_pass's marks around an added pass: no call
                continue
            else:  # another render-pass command, or UNREPLAYABLE: recorded every frame
                return None
        # consecutive compute-pass calls as one op of (function, arguments) pairs: the replay
        # loops over them without testing each one's code
        grouped = []
        for op in ops:
            if op[0] != 1:
                grouped.append(op)
            elif grouped and grouped[-1][0] == 1:
                grouped[-1][1].append(op[1:])
            else:
                grouped.append((1, [op[1:]]))
        self.ops = grouped
        return grouped


def _replay_key(p, ctx):
    """An added pass's replay_key(ctx), refused unless hashable: the key is compared with `==`,
    and a numpy array in it (a value the pass packs) raised numpy's "truth value of an array is
    ambiguous" from inside the replay, and a list could change in place after it was kept."""
    extra = p.replay_key(ctx)
    try:
        hash(extra)
    except TypeError:
        raise SettingsError(f"{type(p).__name__}.replay_key returned an unhashable "
                            f"{type(extra).__name__}: return a tuple of numbers, strings or objects "
                            f"(a numpy array as tuple(a.tolist()) or a.tobytes())") from None
    return extra


def _same_command(a, b) -> bool:
    if a[0] == "rbegin":  # the descriptor struct by what it was built from
        a, b = a[:3], b[:3]
    return len(a) == len(b) and all(x is y or x == y for x, y in zip(a, b))


def replayable_encoder(encoder) -> bool:
    """The frame's encoder merges compute passes and calls wgpu-native directly (the calls the
    replay makes)."""
    return (isinstance(encoder, fe.FrameEncoder) and encoder.merge and fe.NATIVE_CALLS
            and isinstance(encoder.encoder, fe.NATIVE_ENCODER))


def record_pass(encoder, p, ctx):
    """`p.record(encoder, ctx)`; while a recording logs (encoder.log), a LIVE pass is logged as
    itself, to run at its place in every replay, and as UNREPLAYABLE if it recorded anything;
    an added pass between two marks ("added", pass or None, uniform slots so far), so that a
    frame that records differently for one key names the pass whose part differs
    (Recording.at_fault)."""
    log = getattr(encoder, "log", None)
    if log is None or type(p) not in LIVE:
        if log is None or type(p) in REPLAYABLE:
            p.record(encoder, ctx)
            return
        log.append(("added", p, ctx.uniforms.mark()))
        p.record(encoder, ctx)
        log.append(("added", None, ctx.uniforms.mark()))
        return
    log.append(("live", p))
    n = len(log)
    p.record(encoder, ctx)
    if len(log) != n:  # it recorded something (a build): not repeatable
        log.append(UNREPLAYABLE)


class FrameReplay:
    """The renderer's replay of its single-light frames (see the module docstring)."""

    def __init__(self):
        self.enabled = ENABLED
        self.check = CHECK
        self.last: Recording | None = None
        self.replayed = 0  # frames replayed (tests, benchmarks)
        self.recorded = 0  # frames recorded
        self.checked = 0  # check mode: recordings compared with the log they would replay
        #: frames with added passes recorded once more and compared before their first replay
        self.verified = 0
        #: ... and after every reverify_every − 1 replays of a verified recording
        self.reverified = 0
        #: a verified recording with added passes is replayed this many frames in a row at most
        #: (REVERIFY_EVERY; 1: recorded and compared every frame)
        self.reverify_every = REVERIFY_EVERY

    def key(self, encoder, ctx, passes, hooks):
        """(key, objects it names by id), or (None, None): this frame is recorded."""
        if (not self.enabled or hooks or len(ctx.light_views) > 1 or ctx.direct_bvh is not None
                or ctx.emissive_view or not replayable_encoder(encoder)):
            return None, None
        return self._key(ctx, passes)

    def views_key(self, encoder, ctx, contexts, passes, hooks):
        """key() of a frame of several light views (`contexts`, ctx first; `passes`: every pass
        instance it records, lights.loop.light_view_passes): the single frame's key of those
        passes, and each view's kind, uniform slot, index, budget flags, trace thinning and
        VPL source. Not with the emissive view (its own recording path), traced direct light,
        light-space structures (one per view, built in the loop) or light-view hooks."""
        if (not self.enabled or hooks or ctx.direct_bvh is not None or builds_per_view(ctx)
                or contexts[-1].emissive_view or not replayable_encoder(encoder)):
            return None, None
        key, keep = self._key(ctx, passes)
        if key is None:
            return None, None
        # (a list first: 0.36 -> 0.25 ms of 1,500 views on lavapipe, every frame of them)
        views = tuple([(c.light_kind.key, c.light_offset, c.light_index, c.light_il,
                        c.light_shadowed, c.trace_thinning, c.vpls) for c in contexts])
        # the batch's module switches, read where it records (passes/direct_batch.py): whether
        # it lights the direct-only views (the pass list holds that too: its instance is in
        # `passes` only when it does) and how many lights a dispatch sums (tests lower it)
        return (key, views, direct_batch.ENABLED, direct_batch.LIGHTS_PER_DISPATCH), keep

    def _key(self, ctx, passes):
        keep = [ctx.settings, ctx.light_kind, ctx.frame_group, ctx.camera_view, ctx.light_view,
                ctx.sizes, *passes]
        state = []
        for p in passes:
            cls = type(p)
            if cls not in REPLAYABLE:
                if not pass_list.replays(cls):
                    return None, None
                state.append(_replay_key(p, ctx))  # an added pass's own (it said so)
            elif cls is BlockedLightPass:
                keep += (p.partial, p.stats)
                state.append((p.chunk, id(p.partial), id(p.stats)))
            elif cls is IndirectLightPass:
                keep.append(p.partial_sum)
                state.append(id(p.partial_sum))
        structure = ctx.structure
        if structure is not None:
            build, kept = structure.build_key(), structure.keeps(ctx)
            resources = tuple(structure.trace_resources().values())
            keep += (structure, *resources)
            state.append((id(structure), build, kept, tuple(map(id, resources))))
        gs, timer, u = ctx.gpu_scene, ctx.timer, ctx.uniforms
        mark = ctx.uniform_mark  # the camera's and light views' slots, then the passes'
        scene = (gs, gs.positions, gs.normals, gs.uvs, gs.indices, gs.draws, gs.materials,
                 gs.emission, timer.query_set, *ctx.textures.buffers.values())
        keep += scene
        # and the module switches the passes read where they record (each from an environment
        # variable at import, which a test or a notebook may set on the module between two
        # frames of one renderer): the far field fused into the blocked IL's trace, a thinned
        # view's far field at half its C (passes/far_field.py), the passes' debug labels
        key = (tuple(map(id, keep)), tuple(state), ctx.generation, ctx.vpls, ctx.camera_offset,
               ctx.light_offset, ctx.light_index, ctx.light_count, ctx.light_il,
               ctx.light_shadowed, gs.version, gs.emissive_textured, timer.enabled,
               timer.max_passes, len(ctx.textures.buffers), mark,
               u.end_of(mark), far_field.FUSE_FAR_FIELD, far_field.FAR_THIN,
               gpu_resources.PASS_LABELS)
        return key, keep

    def record(self, encoder, ctx, passes, hooks=()):
        """Record `passes` (then `hooks`) of the frame of `ctx` into `encoder`, or replay the
        last frame's recording when its key is this frame's."""
        def body():
            for p in passes:
                record_pass(encoder, p, ctx)
            for hook in hooks:
                hook(encoder, ctx)

        self._record_or_replay(encoder, ctx, passes,
                               lambda: self.key(encoder, ctx, passes, hooks), body)

    def record_views(self, encoder, ctx, contexts, passes, body, hooks=()):
        """The same for a frame of several light views: `body()` records them
        (lights.loop.record_light_views), `passes` every pass instance it records."""
        self._record_or_replay(encoder, ctx, passes, lambda: self.views_key(
            encoder, ctx, contexts, passes, hooks), body)

    def _record_or_replay(self, encoder, ctx, passes, key_of, body):
        key, keep = key_of()
        last = self.last
        hit = key is not None and last is not None and last.key == key
        if hit and not self.check and last.left and self._replay(last, encoder, ctx):
            last.left -= 1
            self.replayed += 1
            return
        # a recording with added passes due to be compared (below) is not compiled: the same,
        # `last` is kept (compiled already); else it is dropped
        due = hit and not self.check and not last.left
        recording = self._record(encoder, ctx, passes, key, keep, key_of, body, compiled=not due)
        if hit and self.check:
            self.checked += 1
            what = recording.same(last) if recording is not None else "not replayable"
            if what is not None:
                raise ReplayMismatch(f"a frame of the same replay key recorded differently: "
                                     f"{what}")
        elif due and recording is not None:
            # a recording with added passes, due to be compared: its first replay (recorded
            # once more instead: a pass that packs or binds by something its replay_key misses
            # records differently, mostly from one frame to the next), or the frame after
            # reverify_every − 1 replays of it (an input the key misses that changed after the
            # first comparison: those replays were stale, this frame is recorded, so right).
            # The same: replayed again from the next frame on; else its frames are recorded
            # every time from now on (one warning)
            if last.verified:
                self.reverified += 1
            else:
                self.verified += 1
            what = recording.same(last)
            if what is None:  # `last` recorded all of this (the same objects: the same key)
                recording, last.verified = last, True
                last.left = max(0, self.reverify_every - 1)
            else:
                pass_list.distrust(recording.at_fault(last), what)
                recording = None
        self.last = recording
        self.recorded += 1

    def _record(self, encoder, ctx, passes, key, keep, key_of, body, compiled=True):
        u, timer = ctx.uniforms, ctx.timer
        mark, generation = u.mark(), u.generation
        log = encoder.log = [] if key is not None else None
        try:
            body()
        finally:
            encoder.log = None
        if log is None or UNREPLAYABLE in log or u.generation != generation or u.outgrown:
            return None
        # kept only when the recording changed nothing of its own key (a buffer a pass made on
        # its first frame, a bind group's generation): the next frame then records from what
        # this one recorded from
        if key_of()[0] != key:
            return None
        slots = u.slots_since(mark)
        layouts = [(p, p.recorded) for p in passes if type(p) is BlockedLightPass]
        added = tuple({type(p): None for p in passes if type(p) not in REPLAYABLE})
        rec = Recording(key, keep, log, slots, timer.frame_state(), layouts, added, mark)
        return rec if not compiled or rec.compile() is not None else None

    def _replay(self, rec: Recording, encoder, ctx) -> bool:
        """Replay `rec`; False (nothing recorded) when a uniform slot would not be where the
        recording had it (a pass's params equal to this frame's camera or light-view bytes
        share their slot): the frame is recorded then."""
        u, timer = ctx.uniforms, ctx.timer
        if not u.add_slots(rec.slots):  # all at once, each at its offset, or none
            return False
        timer.restore_frame_state(rec.timer)
        for p, layout in rec.layouts:
            p.recorded = layout
        lib, shared, cur, rp = fe.LIB, None, None, None
        raw = encoder.encoder._internal
        for op in rec.ops:
            code = op[0]
            if code == 1:  # a run of compute-pass calls
                for call, args in op[1]:
                    call(cur, *args)
            elif code == 0:
                shared = encoder.begin_shared_pass(op[1])
                cur = shared._internal
            elif code == 2:
                encoder.end_compute()
                cur = None
            elif code == 3:
                getattr(shared, op[1])(*op[2])
            elif code == 4:
                getattr(encoder.encoder, op[1])(*op[2], **op[3])
            elif code == 6:
                op[1](rp, *op[2])
            elif code == 5:
                encoder.end_compute()
                rp = fe.LIBF.wgpuCommandEncoderBeginRenderPass(raw, op[1])
            elif code == 8:
                lib.wgpuRenderPassEncoderEnd(rp)
                lib.wgpuRenderPassEncoderRelease(rp)  # what wgpu-py's pass object does once gone
                rp = None
            else:
                op[1].record(_Tripwire(encoder.frame), ctx)
        return True
