"""The KHR_lights_punctual lights of a glTF file, and the one warning that lists every light of
the file that is not rendered in full, by name and index, with why.

Never a light dropped silently (issue 15): a file from another tool may hold lights this
renderer cannot render as written. What each case does:

- spot, point and directional lights; colour, intensity, range (the glTF smooth cutoff) and
  the spot cones: rendered as written;
- a spot's `outerConeAngle` above 85° (glTF allows up to 90°): clamped to 85°, listed (one
  perspective shadow map and RSM cannot hold a wider cone);
- a spot's `innerConeAngle` wider than its outer one (not valid glTF): just inside the outer (a
  hard edge), listed; equal angles are glTF's own hard edge, rendered as such and not listed;
- an unknown or missing `type` (an `area` light, say): not rendered, listed;
- extensions on the light itself: rendered without them, listed;
- a light that no node of the rendered scene carries (on no node, or only on nodes outside
  the file's `scene`): not rendered (it has no place), listed.

Numbers that cannot be rendered at all (NaN, negative intensity or range, a cone below 0)
remain errors: the file is malformed, and core.numeric.check_scene says so in one line. The light
budget (`max_il_lights`, `max_shadowed_lights`) is the renderer's, which warns on its own: it
depends on the render's settings, not on the file.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.messages import warn
from ..errors import SceneError
from ..scene import MAX_SPOT_OUTER_CONE, DirectionalLight, PointLight, SpotLight
from .transforms import decompose, posed, quat_matrix, rigid

#: the KHR_lights_punctual types this renderer renders
KINDS = ("spot", "directional", "point")


#: what the warning says of each kind of light not rendered in full (its detail per light)
NOT_RENDERED = "not rendered"
CLAMPED = (f"outer cone clamped to {math.degrees(MAX_SPOT_OUTER_CONE):.4g}° (one perspective "
           "shadow map holds no wider cone)")
HARD = "inner cone wider than the outer (not glTF): a hard edge at the outer cone"
NO_EXTENSIONS = "rendered without the light's own extensions"
#: lights named per kind at most, and characters of a name: the warning stays one line
#: (core.messages.MAX_LINE) however many lights a file holds and however long their names are
NAMED_PER_KIND, NAME_CHARS = 6, 40


def _degrees(radians: float) -> str:
    return f"{math.degrees(radians):.4g}°"


class GltfLights:
    """The file's light definitions; `node_light` makes the scene light a node carries, and
    `warn_unrendered` (after every node) the one warning naming what is not rendered in full."""

    def __init__(self, reader):
        self.reader = reader
        punctual = reader.doc.get("extensions", {}).get("KHR_lights_punctual", {})
        defs = punctual.get("lights", []) if isinstance(punctual, dict) else None
        if not isinstance(defs, list):
            raise reader.error("extensions.KHR_lights_punctual.lights must be an array")
        for i, light in enumerate(defs):
            if not isinstance(light, dict):
                raise reader.error(f"KHR_lights_punctual light {i} must be a JSON object")
        self.defs = defs
        #: light index → [(kind of note, its detail)]: why it is not rendered in full
        self.notes: dict[int, list[tuple[str, str]]] = {}
        self.instanced: set[int] = set()

    def name(self, index: int) -> str:
        return str(self.defs[index].get("name") or f"light{index}")

    def _note(self, index: int, kind: str, detail: str):
        notes = self.notes.setdefault(index, [])
        if (kind, detail) not in notes:  # a light on two nodes is listed once
            notes.append((kind, detail))

    def node_light(self, node_index: int, node: dict, world):
        """The scene light on `node` (None: no light, or one that cannot be rendered: noted)."""
        extension = node.get("extensions", {}).get("KHR_lights_punctual", {})
        ref = extension.get("light") if isinstance(extension, dict) else None
        if ref is None:
            return None
        if not isinstance(ref, int) or isinstance(ref, bool) or not 0 <= ref < len(self.defs):
            raise self.reader.error(f"nodes[{node_index}] refers to KHR_lights_punctual light "
                                    f"{ref!r}, but the file defines {len(self.defs)}")
        self.instanced.add(ref)
        return self.light(ref, world, node_index)

    def light(self, index: int, world, node_index: int | None = None):
        """SpotLight / DirectionalLight / PointLight of light `index` placed by `world`, the
        world matrix of walked node `node_index`."""
        d = self.defs[index]
        kind = d.get("type")
        if kind not in KINDS:
            self._note(index, NOT_RENDERED, f"type {kind!r}" if kind is not None else "no type")
            return None
        if d.get("extensions"):
            names = ", ".join(map(str, d["extensions"])) if isinstance(d["extensions"], dict) \
                else repr(d["extensions"])
            self._note(index, NO_EXTENSIONS, names)
        pose = rigid(world) if node_index is None else \
            posed(world, lambda: node_rotation(self.reader, node_index))
        direction = -pose[:3, 2]  # a light shines down its local −Z
        common = dict(color=d.get("color", [1.0, 1.0, 1.0]),
                      intensity=float(d.get("intensity", 1.0)), name=self.name(index))
        try:
            if kind == "directional":
                return DirectionalLight(direction, **common)
            if kind == "point":
                return PointLight(pose[:3, 3], range=d.get("range"), **common)
            inner, outer = self._cone(index, d.get("spot", {}))
            return SpotLight(pose[:3, 3], direction, range=d.get("range"),
                             inner_cone_angle=inner, outer_cone_angle=outer, **common)
        except (SceneError, TypeError, ValueError) as e:
            raise self.reader.error(f"KHR_lights_punctual light {index}: {e}") from e

    def _cone(self, index: int, spot) -> tuple[float, float]:
        """(inner, outer) cone angles, clamped where a valid number cannot be rendered as is;
        NaN and negative angles are left for SpotLight to refuse."""
        if not isinstance(spot, dict):
            raise TypeError(f"'spot' must be a JSON object, got {type(spot).__name__}")
        inner = float(spot.get("innerConeAngle", 0.0))
        outer = written = float(spot.get("outerConeAngle", math.pi / 4))
        if outer > MAX_SPOT_OUTER_CONE and math.isfinite(outer):
            # a float32 90° (Blender's, 1.5707964) is glTF's limit itself, not beyond it
            beyond = ", beyond glTF's 90°" if outer > math.pi / 2 * (1 + 2**-23) else ""
            self._note(index, CLAMPED, f"{_degrees(outer)}{beyond}")
            outer = MAX_SPOT_OUTER_CONE
        if inner >= outer > 0 and math.isfinite(inner):
            if inner > written:  # not valid glTF (within a clamped cone: the clamp says it)
                self._note(index, HARD, f"{_degrees(inner)} > {_degrees(written)}")
            inner = outer  # equal angles: a hard-edged spot (SpotLight takes inner = outer)
        return inner, outer

    def warn_unrendered(self, scene_nodes: set[int], nodes: list):
        """After every node of the scene: the lights no node of it carried are noted, then every
        note goes out as ONE warning (core.messages.cli_session prints it as one line)."""
        if not self.defs:  # no light to place or note (a file of 50,000 nodes: 0.1 s)
            return
        carriers: dict[int, list[int]] = {}
        for k, node in enumerate(nodes):
            ext = node.get("extensions", {}) if isinstance(node, dict) else {}
            ref = ext.get("KHR_lights_punctual", {}) if isinstance(ext, dict) else {}
            ref = ref.get("light") if isinstance(ref, dict) else None
            if isinstance(ref, int) and not isinstance(ref, bool):
                carriers.setdefault(ref, []).append(k)
        for index in range(len(self.defs)):
            if index in self.instanced:
                continue
            outside = [k for k in carriers.get(index, []) if k not in scene_nodes]
            if outside:
                where = ", ".join(f"nodes[{k}]" for k in outside[:4])
                self._note(index, NOT_RENDERED, f"only on {where}, outside the scene")
            else:
                self._note(index, NOT_RENDERED, "on no node")
        if self.notes:
            warn(self.message())

    def message(self) -> str:
        """`FILE: K of its N lights are not rendered in full: KIND: 'name' (lights[i]: detail),
        ...; KIND: ...`, grouped by kind of note in a fixed order."""
        by_kind: dict[str, list[str]] = {k: [] for k in (NOT_RENDERED, CLAMPED, HARD,
                                                         NO_EXTENSIONS)}
        for index, notes in sorted(self.notes.items()):
            name = self.name(index)
            if len(name) > NAME_CHARS:
                name = name[:NAME_CHARS - 1] + "…"
            for kind, detail in notes:
                by_kind[kind].append(f"{name!r} (lights[{index}]: {detail})")
        parts = []
        for kind, items in by_kind.items():
            if items:
                more = len(items) - NAMED_PER_KIND
                shown = ", ".join(items[:NAMED_PER_KIND]) + (f" and {more} more" if more > 0 else "")
                parts.append(f"{kind}: {shown}")
        return (f"{self.reader.path.name}: {len(self.notes)} of the file's {len(self.defs)} "
                f"lights are not rendered in full. " + "; ".join(parts))


def node_rotation(reader, index: int) -> np.ndarray:
    """The 3×3 world rotation of `reader`'s walked node `index`: its and its ancestors' rotations
    alone, scales left out. A zero-scale node's world matrix has lost it (all zeros), yet
    a light on such a node still shines where its rotation points (GltfLights.light)."""
    r = np.eye(3)
    while index is not None:
        node = reader.entries("nodes")[index]
        if "matrix" in node:
            local = quat_matrix(decompose(reader.local_matrix(node, index))[1])
        else:
            q = np.asarray(node.get("rotation", [0, 0, 0, 1]), np.float64)
            local = quat_matrix(q / np.linalg.norm(q))  # local_matrix checked it
        r = local @ r
        index = reader.parents[index]
    return r
