"""The light budget (docs/ARCHITECTURE.md "The light budget"): which of a frame's lights cast
indirect light (`max_il_lights`) and which are shadowed (`max_shadowed_lights`: a direct shadow
map or traced direct shadows, and indirect shadows), in scene order, a point light counting
once for its six faces, the emissive meshes (lights.emissive.EMISSIVE_MESHES: one light view of every
emitter's VPLs) once, last; and the one message that says what was done to the others.

A member may say what the budgets take from it (`over_il_budget`, `over_shadow_budget`: a few
words after its name in the message) where the punctual lights' words do not fit: the emissive
meshes have no direct light to keep, only the IL they cast."""

from __future__ import annotations

from dataclasses import dataclass


def among(light, lights) -> bool:
    """`light` is one of `lights` (by identity: two equal lights are still two lights)."""
    return any(light is each for each in lights)


#: lights named at most, and characters of a name, per budget sentence (as the glTF loader's
#: warning: scenes/gltf_lights.py): the message stays one line within messages.MAX_LINE however
#: many lights a frame has. 996 lights named made a 10 kB warning, and the CLI's line, cut at
#: MAX_LINE, lost the max_shadowed_lights sentence after it.
NAMED, NAME_CHARS = 6, 40


def light_names(lights, note: str | None = None) -> str:
    """The lights by name, the first NAMED of them and any later one with its own words (the
    emissive meshes), then how many more; with `note`, each one's own words for it (an
    attribute) in brackets."""
    def words(each):
        return getattr(each, note, None) if note else None

    def name(each):
        text = getattr(each, "name", "") or type(each).__name__
        if len(text) > NAME_CHARS:
            text = text[:NAME_CHARS - 1] + "…"
        return f"{text} ({words(each)})" if words(each) else text

    shown = [each for i, each in enumerate(lights) if i < NAMED or words(each)]
    more = len(lights) - len(shown)
    return ", ".join(map(name, shown)) + (f" and {more} more" if more > 0 else "")


def has_direct_light(light) -> bool:
    """A punctual light has direct light to shadow; a member saying `direct_light = False`
    (lights.emissive.EmissiveMeshes) has only the IL it casts."""
    return getattr(light, "direct_light", True)


@dataclass(frozen=True)
class LightBudget:
    lights: tuple        # every light of the frame, in order (the emissive meshes last)
    il_lights: tuple     # the first max_il_lights of them
    shadowed: tuple      # the first max_shadowed_lights of them (those with something to shadow)

    @classmethod
    def of(cls, settings, lights, emissive=None) -> LightBudget:
        """The budget of the punctual `lights` and, when the frame has them, the `emissive`
        meshes (one member, after the lights: a light budget of the scene's lights keeps the
        same lights whether or not the scene also emits)."""
        lights = tuple(lights) + ((emissive,) if emissive is not None else ())
        il, shadowed = settings.max_il_lights, settings.max_shadowed_lights
        il_lights = lights if il is None else lights[:il]
        shadowed = lights if shadowed is None else lights[:shadowed]
        # a member without direct light (the emissive meshes, last) beyond max_il_lights
        # lights nothing: it has nothing to shadow, so it is neither shadowed nor unshadowed
        return cls(lights, il_lights, tuple(
            x for i, x in enumerate(shadowed) if i < len(il_lights) or has_direct_light(x)))

    def casts_il(self, light) -> bool:
        """`light` (by identity: a member the frame has once, as the emissive meshes) casts IL;
        a light view's member is decided by position (`casts_il_at`)."""
        return among(light, self.il_lights)

    def is_shadowed(self, light) -> bool:
        return among(light, self.shadowed)

    def casts_il_at(self, position: int) -> bool:
        """Member `position` (of `lights`) casts IL. By position, not identity: lights=[L, L]
        renders L twice, and the second is over max_il_lights=1 as an equal copy would be."""
        return position < len(self.il_lights)

    def is_shadowed_at(self, position: int) -> bool:
        return position < len(self.shadowed)

    def key(self) -> tuple:
        """Which lights are over which budget (a new warning when this changes)."""
        return (tuple(id(x) for i, x in enumerate(self.lights) if not self.casts_il_at(i)),
                tuple(id(x) for i, x in enumerate(self.lights) if not self.is_shadowed_at(i)))

    def message(self, settings) -> str | None:
        """What was done to the lights over the budget, one sentence per budget; None when
        every light is rendered in full."""
        direct_only = [x for i, x in enumerate(self.lights) if not self.casts_il_at(i)]
        unshadowed = [x for i, x in enumerate(self.lights) if not self.is_shadowed_at(i)
                      and (self.casts_il_at(i) or has_direct_light(x))]
        n, parts = len(self.lights), []
        if direct_only:
            parts.append(f"max_il_lights={settings.max_il_lights}: {len(direct_only)} of {n} "
                         f"lights are lit directly only (no indirect light): "
                         f"{light_names(direct_only, 'over_il_budget')}")
        if unshadowed:
            parts.append(f"max_shadowed_lights={settings.max_shadowed_lights}: "
                         f"{len(unshadowed)} of {n} lights are lit without shadows (no shadow "
                         f"map, no indirect shadows): "
                         f"{light_names(unshadowed, 'over_shadow_budget')}")
        return "; ".join(parts) or None
