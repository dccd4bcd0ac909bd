"""The frame's light plan, decided before anything is recorded: which lights the frame renders
(those passed, the scene's, or lights.emissive.UNLIT for a scene lit by its emitters alone), their
kinds, the light budget with the emissive meshes as its last member (lights/budget.py), the
flags each light view's context carries, and the light counts of Frame.stats.

Renderer.begin_frame records what the plan says, and Renderer.buffer_names reads the same plan
to list the emissive view's texture, so that the listing and the read-back agree."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from itertools import compress, repeat
from operator import is_, is_not, ne

from ..core.messages import warn
from ..errors import SceneError
from ..lights.budget import LightBudget, has_direct_light
from ..lights.emissive import EMISSIVE_MESHES, UNLIT, EmissiveLight, unlit_lights
from ..lights.kinds import light_kind, registry_version
from ..lights.trace_budget import view_thinning
from ..passes.base import shadows_on
from ..scene import light_list


def requested_lights(scene, settings, light=None, lights=None) -> list:
    """The punctual lights a frame of `scene` is asked for: `light` (one, or a list as
    `lights`), else `lights`, else the scene's; [UNLIT] for a scene without any that emits
    (its emitters light it: lights.emissive.unlit_lights, whose warning names the caller of render()
    or frames()); else [] (LightPlan.of's error)."""
    if isinstance(light, (list, tuple)):
        if lights is not None:
            raise SceneError("pass light= (one light) or lights=[...], not both")
        light, lights = None, list(light)
    if light is not None and lights is not None:
        raise SceneError("pass light= (one light) or lights=[...], not both")
    where = "lights="
    if lights is None:
        where = f"scene {scene.name!r}'s lights" if light is None else "light="
        lights = [light] if light is not None else list(scene.lights)
    else:
        lights = light_list(lights)
    if None in lights:  # dropped silently before: the frame rendered short of a light
        raise SceneError(f"{where} holds None at index {lights.index(None)}: pass lights, or "
                         "leave light= and lights= out for the scene's own")
    if not lights and where == "lights=" and not any(m.emits for m in scene.materials):
        # LightPlan's "scene 'cornell' has no light" was untrue of a scene with lights
        raise SceneError(f"lights=[] is empty and scene {scene.name!r} has no emitting meshes to "
                         "light it: pass lights=[SpotLight(...), ...], or leave lights= out for "
                         "the scene's own")
    return lights or unlit_lights(scene, settings)


@dataclass(frozen=True)
class LightPlan:
    lights: tuple        # the frame's punctual lights, in order (UNLIT: emitters alone)
    kinds: tuple         # their lights.kinds.LightKind
    budget: LightBudget  # the punctual lights and, last, the emissive meshes when wanted
    emissive: bool       # the emissive view is recorded: wanted and within max_il_lights
    #: the views' flags of the last set of views (_view_flags)
    _memo: dict = field(default_factory=dict, compare=False, repr=False)
    #: "last": the ViewContexts of the last frame's views (view_contexts)
    _contexts: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def of(cls, settings, scene, lights: list, emitters_have_area) -> LightPlan:
        """The plan of a frame of `scene` lit by `lights` (requested_lights) with `settings`;
        no light at all is an error naming the fix. `emitters_have_area(scene)` (the renderer's
        cached EmissiveLight.has_area): emitting materials on meshes of no area light nothing,
        so they are no member of the budget (no warning names them, the stats do not count
        them)."""
        if not lights:
            raise SceneError(f"scene {scene.name!r} has no light: pass light=SpotLight(...), "
                             "PointLight(...) or DirectionalLight(...) (CLI: --light "
                             "spot:PX,PY,PZ:TX,TY,TZ:CANDELA, point:PX,PY,PZ:CANDELA or "
                             "directional:DX,DY,DZ:LUX)")
        # the emissive meshes: the budget's last light (lights.emissive.EmissiveMeshes); UNLIT, the
        # zero light of an emitters-only scene, is no member (it lights nothing to budget)
        wanted = EmissiveLight.wanted(settings, scene) and emitters_have_area(scene)
        if len(lights) == 1 and lights[0] is UNLIT and EmissiveLight.wanted(settings, scene) \
                and not wanted:
            # lit by its emitters alone, which have no area: not a frame of the emitters' light
            # (as unlit_lights warns when il="off" or emissive_vpls=0 leave them dark)
            warn(f"scene {scene.name!r} has no light, and its emitting meshes have no "
                 "area: nothing lights it")
        budget = LightBudget.of(settings, [each for each in lights if each is not UNLIT],
                                EMISSIVE_MESHES if wanted else None)
        return cls(tuple(lights), tuple(light_kind(each) for each in lights), budget,
                   wanted and budget.casts_il(EMISSIVE_MESHES))

    @property
    def emissive_shadowed(self) -> bool:
        """The emissive view is within `max_shadowed_lights` (its trace recorded)."""
        return self.budget.is_shadowed(EMISSIVE_MESHES)

    def view_contexts(self, ctx, views, view_offsets) -> list:
        """The FrameContext of each light view (`views`: ViewUniforms.light_views), `ctx` the
        first's: each at its uniform slot, with what the budget records for its light. A new
        list of new contexts every frame (ViewContexts: those of the same views as the last
        frame's are made from its, which is quicker)."""
        if len(views) == 1:  # the single-light frame: its context alone
            return [ctx]
        flags = self._view_flags(views)
        made = self._contexts.get("last")
        if made is None or not (made.fits(views, view_offsets, flags, ctx.settings)
                                or made.follows(views, view_offsets, flags, ctx.settings)):
            made = self._contexts["last"] = ViewContexts(views, view_offsets, flags, ctx.settings)
        ctx.trace_thinning = made.thinning[0]
        return [ctx] + made.copies(ctx)

    def _view_flags(self, views) -> tuple:
        """Each view's (casts IL, is shadowed) lists, the first view's always true (LightBudget),
        kept for the views' faces: the plan's lights and budget never change, so neither do
        their views' flags while the views do not (a light's kind decides its views; a scene
        of 1,500 views spent ~3 ms of every frame here, benchmarks/many_lights.py)."""
        last = self._memo.get("views")  # (the last list of views and their flags)
        if last is not None and views is last[0]:
            # the same list (a still frame: ViewUniforms gives it again, never changed): not
            # the faces tuple of every view, ~0.05 ms of 1,500 twice a frame on lavapipe
            # (view_contexts, light_stats)
            return last[1]
        faces = tuple([view[2].face for view in views])  # (a list first: ~2× a generator's speed)
        flags = self._memo.get(faces)
        if flags is None:
            members = self.view_members(views)
            il = [m is not None and self.budget.casts_il_at(m) for m in members]
            shadowed = [m is not None and self.budget.is_shadowed_at(m) for m in members]
            il[0] = shadowed[0] = True  # the first light always gets everything (LightBudget)
            flags = (il, shadowed)
            self._memo.clear()  # one set of views at a time
            self._memo[faces] = flags
        self._memo["views"] = (views, flags)
        return flags

    def view_members(self, views) -> list:
        """Each view's light as its position among the budget's members (None: UNLIT, no
        member). The views follow `lights` in order, one per light and six for a point light
        (projection.face 0..5), so a light's first view (face −1 or 0) starts the next light:
        by position, not identity, as lights=[L, L] renders L twice (lights/budget.py)."""
        members, light, member = [], -1, -1
        for view in views:
            if view[2].face <= 0:
                light += 1
                if self.lights[light] is not UNLIT:
                    member += 1
            members.append(None if self.lights[light] is UNLIT else member)
        return members

    def light_stats(self, views, indirect_shadows: bool = True) -> tuple:
        """FrameContext.light_stats: lights, IL and shadowed lights count the budget's members
        (the emissive meshes one of them); of the views, those that gather an RSM: the first
        always. A member without direct light (the emissive meshes) is shadowed only by its
        traced indirect shadows, so without them (`indirect_shadows` False: shadows="off" or
        il="off") it is not counted as shadowed; a punctual light keeps its shadow map."""
        budget = self.budget
        shadowed = sum(indirect_shadows or has_direct_light(x) for x in budget.shadowed)
        il_views = sum(self._view_flags(views)[0]) if len(views) > 1 else 1
        return (len(budget.lights), len(views), len(budget.il_lights), il_views, shadowed)

    @cached_property
    def other_kinds(self) -> tuple:
        """The frame's light kinds after the first light's, each once, in order (by identity:
        the kinds are lights/kinds.py's; hashing a LightKind dataclass cost ~20 µs, each of a
        frame's 1,000 lights every frame)."""
        first, seen = self.kinds[0], {}
        for kind in self.kinds[1:]:
            if kind is not first:
                seen.setdefault(id(kind), kind)
        return tuple(seen.values())


#: the fields a later light view's context has of its own (ViewContexts.changes); every other
#: field is the frame's first context's
VIEW_FIELDS = ("light", "light_kind", "projection", "light_offset", "light_index", "light_il",
               "light_shadowed", "trace_thinning")


#: values whose equal copies are the same value (immutable, compared without numpy)
_PLAIN = frozenset({int, float, bool, str, bytes, type(None)})


def _same(value, old) -> bool:
    """`value` is `old`, or an equal plain value (a number, string, or a tuple of them: a frame
    makes `light_count` (1,500 is no cached int) and `vpls` anew every frame), which the kept
    contexts need not be given anew."""
    if value is old:
        return True
    kind = type(value)
    if kind is not type(old):
        return False
    if kind is tuple:
        return (len(value) == len(old)
                and all(type(v) in _PLAIN and type(v) is type(o) for v, o in zip(value, old))
                and value == old)
    return kind in _PLAIN and value == old


class ViewContexts:
    """The later views' contexts of a frame of `views` at `offsets` with the budget's `flags`
    (LightPlan._view_flags) and `settings` (read-only: the trace thinning is theirs): made as
    FrameContext.copies makes them, and from the second frame of the same views on kept as
    dicts (`templates`, never given out: a pass may change a context it is given), from which
    each next frame of the same views copies its own, the fields of the first context that
    changed since (a new scene's GpuScene ...; not a plain value made anew equal, _same) set
    in them first. Each context is then what FrameContext.copies would make, field for field
    and in the same order, and a new object (a frame in flight keeps its own). Why: copies'
    dict merge of ~30 fields and the changes' dicts cost ~3.6 ms of every frame of 1,500 views
    on lavapipe, a dict copy each ~1.2 ms (benchmarks/results/many-lights-lavapipe-2026-12-18b.md)."""

    __slots__ = ("views", "offsets", "flags", "settings", "traced", "thinning", "cls", "keys",
                 "base", "templates", "seen")

    def __init__(self, views, offsets, flags, settings):
        self.views, self.offsets, self.flags, self.settings = views, list(offsets), flags, settings
        il, shadowed = flags
        self.traced = [a and b for a, b in zip(il, shadowed)] if shadows_on(settings) else [
            False] * len(views)  # the views whose blocked IL is traced (view_thinning)
        self.thinning = view_thinning(settings, views, self.traced)
        self.cls = self.keys = self.base = self.templates = None
        self.seen = False  # a frame of these views was made (copies)

    def fits(self, views, offsets, flags, settings) -> bool:
        """The views' own fields are these: the same views (ViewUniforms gives the same list
        while no light changed), slots, flags and settings."""
        return (views is self.views and flags is self.flags and settings is self.settings
                and offsets == self.offsets)

    def follows(self, views, offsets, flags, settings) -> bool:
        """`views` are these views' lights and kinds in order, at the same slots with the same
        flags and settings, some of them with other values (a light moved, dimmed: a new list
        from ViewUniforms, the same light and kind objects, another projection or power): the
        kept templates take those views' own fields anew (`VIEW_FIELDS`: the light, its kind,
        its projection and the trace thinning, which the views' powers decide; the offset, index
        and flags are the same), and True. False for anything else (a light added, removed,
        reordered, of another kind): made anew. Why: a frame of 1,000 lights with one moving
        made every view's context anew, ~4 ms of ~15 on lavapipe
        (benchmarks/results/many-lights-lavapipe-2026-12-18c.md). The templates are kept from
        the second frame of these lights on (copies), moving or not."""
        old, templates = self.views, self.templates
        if (flags is not self.flags or settings is not self.settings or len(views) != len(old)
                or offsets != self.offsets):
            return False
        # the views that are not the last frame's tuples (ViewUniforms keeps a still light's:
        # a frame of one light moving has that light's alone), found in C: follows took
        # ~0.5-0.6 ms of 1,500 views with the walks over them all in Python, ~0.2 ms now
        # on lavapipe (benchmarks/results/many-lights-lavapipe-2026-12-18d.md)
        moved = list(compress(range(len(views)), map(is_not, views, old)))
        if any(views[i][0] is not old[i][0] or views[i][1] is not old[i][1] for i in moved):
            return False
        thinning = view_thinning(settings, views, self.traced)
        if templates is not None:  # (a power changed: only through the thinning, compared)
            if thinning != self.thinning:
                moved = sorted({*moved, *compress(range(len(views)),
                                                  map(ne, thinning, self.thinning))})
            for i in moved:
                if i and (views[i][2] is not old[i][2] or thinning[i] != self.thinning[i]):
                    template = templates[i - 1]
                    template["projection"], template["trace_thinning"] = views[i][2], thinning[i]
        self.views, self.thinning = views, thinning
        return True

    def changes(self) -> list:
        il, shadowed = self.flags
        offsets, thinning = self.offsets, self.thinning
        return [{"light": view[0], "light_kind": view[1], "projection": view[2],
                 "light_offset": offsets[i], "light_index": i, "light_il": il[i],
                 "light_shadowed": shadowed[i], "trace_thinning": thinning[i]}
                for i, view in enumerate(self.views) if i > 0]

    def copies(self, ctx) -> list:
        """The contexts of views 1.. of the frame of `ctx` (view 0's)."""
        base = ctx.__dict__
        if self.templates is None or type(ctx) is not self.cls or list(base) != self.keys:
            out = ctx.copies(self.changes())
            if self.seen:  # kept from the second frame of these views on: not for views that
                # change every frame (a light moving), which would pay for keeping them
                self.cls, self.keys, self.base = type(ctx), list(base), dict(base)
                self.templates = [c.__dict__.copy() for c in out]
            self.seen = True
            return out
        old = self.base
        changed = {k: v for k, v in base.items() if k not in VIEW_FIELDS and not _same(v, old[k])}
        if changed:
            old.update(changed)
            for template in self.templates:
                template.update(changed)
        new, cls, out = object.__new__, self.cls, []
        add = out.append
        for template in self.templates:
            c = new(cls)
            c.__dict__ = template.copy()
            add(c)
        return out


class LightPlans:
    """LightPlan.of, the last frame's plan again when its inputs are: the same settings object,
    the same lights (by identity, in order: a plan depends on their kinds and positions, never
    their values), the same light-kind registry and the same answer to whether the emissive
    meshes are wanted (their
    materials' emission and area, asked every frame). Why: the plan's budget and dataclasses
    took ~10 µs of every frame's preparation on lavapipe. A frame of UNLIT (its warning is the
    plan's own) is planned afresh."""

    def __init__(self):
        self._last = None  # (settings, lights, wanted, LightPlan)

    def __call__(self, settings, scene, lights: list, emitters_have_area) -> LightPlan:
        if not lights or any(map(is_, lights, repeat(UNLIT))):  # (in C: 1,000 lights a frame)
            return LightPlan.of(settings, scene, lights, emitters_have_area)
        wanted = (EmissiveLight.wanted(settings, scene) and emitters_have_area(scene),
                  registry_version())  # a kind (un)registered since: its lights looked up again
        last = self._last
        if (last is not None and last[0] is settings and last[2] == wanted
                and len(last[1]) == len(lights)
                and all(map(is_, last[1], lights))):
            return last[3]
        plan = LightPlan.of(settings, scene, lights, emitters_have_area)
        self._last = (settings, tuple(lights), wanted, plan)
        return plan


class BudgetWarning:
    """One warning per renderer and set of lights over the light budget, saying what was done
    to each (lights/budget.py): never dropped silently, never a warning every frame. The CLI
    prints it as one `wgpu-il: warning:` line (core.messages.cli_session)."""

    def __init__(self):
        self._warned = None  # LightBudget.key() of the last frame
        self._budget = None  # the last frame's budget (LightPlans gives the same again)

    def __call__(self, budget: LightBudget, settings):
        if budget is self._budget:  # the same key: said already, if at all
            return
        key = budget.key()
        if key != self._warned:  # (the message only then: every frame asks)
            message = budget.message(settings)
            if message is not None:
                warn(message)
        # after the warning: one a filter made an error ("error") refused the frame, and
        # remembered first, the next render() of the same lights went on without a word
        self._budget, self._warned = budget, key
