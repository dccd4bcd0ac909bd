"""Our renderer against a path-traced reference (`reference.py`): how far the direct light and
the one-bounce indirect light are from the ground truth, and how much of the indirect light's
energy reaches each part of the image.

Measures, over the reference's valid pixels (a surface, no geometric edge in the pixel's 3×3
neighbourhood: `reference.edge_free`), RGB summed:

- direct rel. RMSE = ‖d − d_ref‖ / ‖d_ref‖, d our "direct" buffer;
- indirect rel. RMSE = ‖i − i_ref‖ / ‖i_ref‖, i our "indirect" buffer, the composite's
  ρ/π·max(E − E_blocked, 0) (passes/composite.py): direct + indirect is the frame (against an
  emitters-only reference, `"emitters": true` in its JSON, "indirect" is the emitters' light
  one bounce, our emissive view's, and "direct" the emission seen: the frame less indirect);
- indirect energy share of a region = Σ i / Σ i_ref over the region's valid pixels: 100 % is
  all of the bounced light, 19 % means four fifths are missing; above 100 %, light arrives that
  should not (e.g. no indirect shadow behind a blocker). Regions: the whole image, its thirds
  (rows: top, middle, bottom) and named regions of the built-in scenes (SCENE_REGIONS).

The reference's own noise (its JSON's `indirect_noise_rel_rmse`) adds in quadrature to the
indirect rel. RMSE: ours = √(true² + noise²). Against a direct-only reference
(`Reference.has_indirect` false) the indirect figures are None. With several lights,
`compare_lights` also measures each light's direct light rendered alone against that light's
reference image (`Reference.direct_lights`).
"""

from __future__ import annotations

import numpy as np

from ..scene import Scene
from ..scenes.builtins import OCCLUDER_CLEAR_REGION, OCCLUDER_SHADOW_REGION
from .reference import Reference, ReferenceDataError

THIRDS = ("top", "middle", "bottom")
#: named regions of the built-in scenes: ("mesh", name) = pixels that see that mesh;
#: ("floor", (xmin, xmax, zmin, zmax)) = pixels that see the floor mesh inside that box
SCENE_REGIONS = {
    # the kernel gathers VPLs around the receiver's projection into the light's view, which
    # the ceiling (behind the spot) never lies in: its indirect light is the first thing missing
    "cornell": {"ceiling": ("mesh", "ceiling")},
    # floor behind the blocker (the indirect shadow) and the same distance off to the side
    "occluder": {"shadow": ("floor", OCCLUDER_SHADOW_REGION),
                 "clear": ("floor", OCCLUDER_CLEAR_REGION)},
}


def regions(ref: Reference, scene: Scene | None = None) -> dict[str, np.ndarray]:
    """Region name → H×W bool mask (already restricted to the valid pixels)."""
    h = ref.valid.shape[0]
    rows = np.arange(h)[:, None]
    out = {"whole": ref.valid.copy()}
    for k, name in enumerate(THIRDS):
        out[name] = ref.valid & (rows * 3 // h == k)
    name = scene.name if scene is not None else ref.info.get("scene")
    for region, (kind, what) in SCENE_REGIONS.get(name, {}).items():
        if scene is None or not any(m.name == (what if kind == "mesh" else "floor")
                                    for m in scene.meshes):
            continue
        if kind == "mesh":
            out[region] = ref.valid & (ref.mesh == _mesh_index(scene, what))
        else:
            x, z = ref.position[..., 0], ref.position[..., 2]
            xmin, xmax, zmin, zmax = what
            out[region] = (ref.valid & (ref.mesh == _mesh_index(scene, "floor"))
                           & (x >= xmin) & (x <= xmax) & (z >= zmin) & (z <= zmax))
    return out


def _mesh_index(scene: Scene, name: str) -> int:
    return next(i for i, m in enumerate(scene.meshes) if m.name == name)


def relative_rmse(ours: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """‖ours − reference‖ / ‖reference‖ over the masked pixels (RGB); 0 if the reference is 0
    there and ours too, inf if only the reference is."""
    diff = float(np.sqrt(np.sum((ours[mask] - reference[mask]) ** 2, dtype=np.float64)))
    norm = float(np.sqrt(np.sum(reference[mask].astype(np.float64) ** 2)))
    if norm == 0:
        return 0.0 if diff == 0 else float("inf")
    return diff / norm


def energy_share(ours: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Σ ours / Σ reference over the masked pixels (RGB); nan where the reference has none."""
    total = float(np.sum(reference[mask], dtype=np.float64))
    return float(np.sum(ours[mask], dtype=np.float64)) / total if total > 0 else float("nan")


def measure(direct: np.ndarray, indirect: np.ndarray, ref: Reference,
            scene: Scene | None = None) -> dict:
    """The fidelity figures of our direct and indirect radiance (H×W×3, the reference's size)."""
    direct, indirect = (np.asarray(a, np.float32)[..., :3] for a in (direct, indirect))
    if direct.shape != ref.direct.shape or indirect.shape != ref.indirect.shape:
        raise ReferenceDataError(f"images of {direct.shape[1]}×{direct.shape[0]} cannot be compared "
                             f"with a reference of {ref.size[0]}×{ref.size[1]}")
    masks = regions(ref, scene)
    valid = masks["whole"]
    traced = ref.has_indirect
    return {
        "direct_rel_rmse": relative_rmse(direct, ref.direct, valid),
        "indirect_rel_rmse": relative_rmse(indirect, ref.indirect, valid) if traced else None,
        "indirect_share": ({name: energy_share(indirect, ref.indirect, m)
                            for name, m in masks.items()} if traced else {}),
        "valid_pixels": int(valid.sum()),
        "reference_noise": ref.info.get("indirect_noise_rel_rmse"),
    }


def render_buffers(scene: Scene, ref: Reference, renderer=None, **settings):
    """Our direct and indirect radiance at the reference's size: (direct, indirect, frame)."""
    from ..renderer import Renderer

    width, height = ref.size
    if renderer is None:
        renderer = Renderer(width, height, **settings)
    else:
        renderer.configure(width=width, height=height, **settings)
    frame = renderer.render(scene, buffers=["direct", "indirect"])
    indirect = frame.buffers["indirect"][..., :3]
    if ref.info.get("emitters"):
        # an emitters-only reference (reference.render_emitter_reference): its direct part is
        # the emission the camera sees, which the composite adds beside `direct` (zero here:
        # no punctual light), so ours is the frame less its indirect part
        return frame.color - indirect, indirect, frame
    return frame.buffers["direct"][..., :3], indirect, frame


def refuse_two_bounces(renderer, settings: dict):
    """The references compare() and compare_lights() use hold one indirect bounce: a render
    with bounces=2 would read as too bright (Cornell: 135 % of the energy), so it is refused
    and pointed at the two-bounce reference (fidelity/bounce2.py measure_two_bounce)."""
    bounces = settings.get("bounces", renderer.settings.bounces if renderer is not None else 1)
    if bounces != 1:
        raise ReferenceDataError(
            "compare-reference measures one bounce against the one-bounce reference: drop "
            "--bounces 2, or measure the second bounce against the two-bounce reference "
            "(python examples/bounce2_fidelity_table.py; docs/FIDELITY.md 'Two bounces')")


def compare(scene: Scene, ref: Reference, renderer=None, **settings) -> dict:
    """Render `scene` with `settings` and measure it against `ref` (which must have been made
    of this scene: `reference.check_reference_matches`)."""
    from .reference import check_reference_matches

    refuse_two_bounces(renderer, settings)
    check_reference_matches(ref, scene)
    direct, indirect, _ = render_buffers(scene, ref, renderer, **settings)
    return measure(direct, indirect, ref, scene)


def compare_lights(scene: Scene, ref: Reference, renderer=None, **settings) -> dict:
    """`compare` of all of the scene's lights together, plus `per_light`: for each light
    (scene.lights order) its name, kind and the rel. RMSE of its direct light rendered alone
    against its own reference image."""
    from ..renderer import Renderer
    from .reference import check_reference_matches

    refuse_two_bounces(renderer, settings)
    check_reference_matches(ref, scene)
    per_light_ref = ref.per_light_direct
    if len(per_light_ref) != len(scene.lights):
        raise ReferenceDataError(f"the reference has {len(per_light_ref)} light image(s), the "
                                 f"scene {len(scene.lights)} light(s)")
    if renderer is None:
        renderer = Renderer(*ref.size, **settings)
        settings = {}
    direct, indirect, _ = render_buffers(scene, ref, renderer, **settings)
    result = measure(direct, indirect, ref, scene)
    result["per_light"] = []
    for light, light_ref in zip(scene.lights, per_light_ref):
        frame = renderer.render(scene, lights=[light], buffers=["direct"])
        result["per_light"].append({
            "name": getattr(light, "name", ""), "kind": type(light).__name__,
            "direct_rel_rmse": relative_rmse(frame.buffers["direct"][..., :3], light_ref,
                                             ref.valid)})
    return result


def format_result(result: dict) -> str:
    """The figures as a few aligned lines (what `wgpu-il compare-reference` prints)."""
    share = result["indirect_share"]
    lines = [f"direct   rel. RMSE {result['direct_rel_rmse']:.4f}"]
    lines += [f"  {each['kind']} {each['name']!r} alone: direct rel. RMSE "
              f"{each['direct_rel_rmse']:.4f}" for each in result.get("per_light", ())]
    if result["indirect_rel_rmse"] is None:
        lines.append("indirect: not in the reference (direct only)")
    else:
        lines += [f"indirect rel. RMSE {result['indirect_rel_rmse']:.4f}"
                  + (f"  (reference noise {result['reference_noise']:.4f})"
                     if result.get("reference_noise") is not None else ""),
                  "indirect energy share " + ", ".join(f"{k} {_percent(v)}"
                                                      for k, v in share.items())]
    lines.append(f"over {result['valid_pixels']} pixels (edges and background masked)")
    return "\n".join(lines)


def _percent(v: float) -> str:
    return "n/a" if v != v else f"{100 * v:.1f} %"
