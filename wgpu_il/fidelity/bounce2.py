"""The second indirect bounce against the path tracer (issue 13, item 5).

`render_two_bounce` traces, with Mitsuba 3's `path` integrator and our own pixel-centre camera
rays (reference.py's conventions), the light that reaches the camera after exactly TWO diffuse
bounces: camera → x1 → x2 → x3 → light. It is the difference of two traces of the same samples,
`max_depth` 4 minus `max_depth` 3: the integrator draws the same sampler dimensions for the
first three vertices whatever max_depth is (emitter sample, BSDF sample and Russian-roulette
draw every depth), so the two traces follow the same paths and differ only by the emitter
sample at the fourth vertex. Russian roulette starts at depth 5 and never cuts these paths.
The same trace minus the (deterministic) direct light also gives a fresh one-bounce estimate,
`indirect1`, from the same samples (the committed one-bounce references are more converged).

The estimate is the mean of two independent halves (even and odd wavefronts); `noise` is the
relative RMSE of the full-spp estimate, ‖A − B‖ / (2‖(A + B)/2‖), as in reference.py.

Stored as NAME_bounce2.npz (float16 `indirect2`, `indirect1`) + NAME_bounce2.json beside the
one-bounce references (references/), with the scene fingerprint checked as theirs.
"""

from __future__ import annotations

import datetime
import json
import time
from importlib import resources
from pathlib import Path

import numpy as np

from ..output.files import atomic_path
from ..scene import Scene
from .reference import (
    DEFAULT_SEED,
    MIN_REFERENCE_SIDE,
    SCHEMA,
    ReferenceDataError,
    edge_free,
    primary_hits,
    relative_difference,
    scene_fingerprint,
    trace_paths,
    wavefront_spp,
)

#: samples per pixel of the committed two-bounce references (256²): 1024 took ~10 minutes
#: a scene on the shared 2-core development machine (references/*_bounce2.json: seconds)
DEFAULT_SPP = 1024


def render_two_bounce(scene: Scene, width: int = 256, height: int = 256,
                      spp: int = DEFAULT_SPP, seed: int = DEFAULT_SEED, variant=None,
                      progress=None) -> dict:
    """{"indirect2": H×W×3 (exactly two diffuse bounces), "indirect1": H×W×3 (exactly one),
    "info": {...}} for `scene` (its camera, its one light: one delta light keeps the direct
    light deterministic)."""
    from .mitsuba_scene import import_mitsuba, mitsuba_scene

    if spp < 2:
        raise ReferenceDataError(f"spp must be ≥ 2 (two halves estimate the noise), got {spp}")
    if min(width, height) < MIN_REFERENCE_SIDE:  # as render_reference: below it no pixel is
        # edge-free (measure_two_bounce scores those), and --size 3 wrote an empty reference
        raise ReferenceDataError(f"reference size must be at least {MIN_REFERENCE_SIDE}×"
                                 f"{MIN_REFERENCE_SIDE}, got {width}×{height}")
    camera, lights = scene.camera, list(scene.lights)
    if camera is None or len(lights) != 1 or any(m.emits for m in scene.materials):
        raise ReferenceDataError(f"scene {scene.name!r}: the two-bounce reference needs a camera, "
                                 "exactly one light and no emissive material")
    mi = import_mitsuba(variant)
    import drjit as dr  # after import_mitsuba, whose ImportError names the extra
    t0 = time.perf_counter()
    scene_mi = mitsuba_scene(mi, scene, lights[0])
    mesh, normal, position, _ = primary_hits(mi, scene_mi, scene, camera, width, height)
    direct = trace_paths(mi, dr, scene_mi, camera, width, height, 2, 1, seed)
    chunk = wavefront_spp(spp, width * height)
    per_half = -(-spp // (2 * chunk))
    spp = 2 * per_half * chunk
    second = [np.zeros((height, width, 3)), np.zeros((height, width, 3))]
    first = [np.zeros((height, width, 3)), np.zeros((height, width, 3))]
    most_negative = 0.0
    for k in range(2 * per_half):
        wave_seed = seed * 2_000_003 + 17 + k  # not the one-bounce references' seeds
        up_to_two = trace_paths(mi, dr, scene_mi, camera, width, height, 4, chunk, wave_seed)
        up_to_one = trace_paths(mi, dr, scene_mi, camera, width, height, 3, chunk, wave_seed)
        difference = up_to_two - up_to_one
        # the same samples: every pixel's sum of two-bounce paths is ≥ 0 up to float rounding
        most_negative = min(most_negative, float(difference.min()))
        second[k % 2] += difference
        first[k % 2] += up_to_one - chunk * direct
        if progress is not None:
            progress((k + 1) * chunk, spp, time.perf_counter() - t0)
    count = per_half * chunk
    a2, b2 = second[0] / count, second[1] / count
    a1, b1 = first[0] / count, first[1] / count
    indirect2, indirect1 = (a2 + b2) / 2, (a1 + b1) / 2
    scale = max(float(indirect2.max()), 1e-30)
    if most_negative < -1e-3 * scale * chunk:
        raise ReferenceDataError(f"max_depth 4 minus 3 went negative ({most_negative:.3g}): the "
                                 "two traces did not follow the same paths")
    valid = edge_free(mesh, normal, position, camera.position)
    info = {
        "schema": SCHEMA, "scene": scene.name, "fingerprint": scene_fingerprint(scene),
        "width": width, "height": height, "spp": spp, "seed": seed,
        "variant": mi.variant(), "mitsuba": mi.__version__, "drjit": dr.__version__,
        "integrator": "path: indirect2 = max_depth 4 minus max_depth 3 on the same samples; "
                      "indirect1 = max_depth 3 minus direct (max_depth 2)",
        "wavefront_spp": chunk, "seconds": round(time.perf_counter() - t0, 1),
        "indirect2_noise_rel_rmse": round(relative_difference(a2 - b2, indirect2, valid) / 2, 5),
        "indirect1_noise_rel_rmse": round(relative_difference(a1 - b1, indirect1, valid) / 2, 5),
        "most_negative_wavefront_sum": most_negative,
        "created": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    return {"indirect2": indirect2.astype(np.float32), "indirect1": indirect1.astype(np.float32),
            "info": info}


def save_two_bounce(result: dict, folder, name: str) -> tuple[Path, Path]:
    """folder/NAME_bounce2.npz and .json, each written whole or not at all."""
    folder = Path(folder)
    npz, meta = folder / f"{name}_bounce2.npz", folder / f"{name}_bounce2.json"
    # staged together, the .npz renamed last: as fidelity.reference.save_reference
    with atomic_path(npz) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, indirect2=result["indirect2"].astype(np.float16),
                                indirect1=result["indirect1"].astype(np.float16))
        with atomic_path(meta) as tmp_meta:
            tmp_meta.write_text(json.dumps(result["info"], indent=1) + "\n")
    return npz, meta


def load_two_bounce(name: str, scene: Scene | None = None) -> dict:
    """The committed two-bounce reference of built-in scene `name` (checked against `scene`'s
    fingerprint when given)."""
    folder = resources.files("wgpu_il.fidelity") / "references"
    npz, meta = folder / f"{name}_bounce2.npz", folder / f"{name}_bounce2.json"
    if not npz.is_file() or not meta.is_file():
        raise ReferenceDataError(f"no two-bounce reference {name!r}: make one with "
                                 f"`python -m wgpu_il.fidelity.bounce2 {name}`")
    with npz.open("rb") as f, np.load(f) as data:
        out = {k: np.asarray(data[k], np.float32) for k in ("indirect2", "indirect1")}
    out["info"] = json.loads(meta.read_text())
    if scene is not None and out["info"].get("fingerprint") != scene_fingerprint(scene):
        raise ReferenceDataError(f"two-bounce reference {name!r} was made of another version "
                                 f"of the scene: regenerate it")
    return out


def measure_two_bounce(scene: Scene, name: str | None = None, renderer=None,
                       two_bounce: dict | None = None, **settings) -> dict:
    """Our render of `scene` (with `settings`, e.g. bounces=1 or 2) against the references:
    the indirect light (first + second bounce, the "indirect" buffer) against the one-bounce
    reference + the two-bounce one, the whole image (direct + indirect) against direct + both,
    and the second bounce alone (ours: the render minus the same settings at bounces=1)
    against the two-bounce reference. Each: rel. RMSE and energy share per image third, over
    the reference's valid pixels (compare.py)."""
    from .compare import energy_share, regions, relative_rmse, render_buffers
    from .reference import check_reference_matches, load_reference

    name = name or scene.name
    ref = load_reference(name)
    check_reference_matches(ref, scene)
    two = two_bounce if two_bounce is not None else load_two_bounce(name, scene)
    direct, indirect, _ = render_buffers(scene, ref, renderer, **settings)
    masks = {k: m for k, m in regions(ref, scene).items()
             if k in ("whole", "top", "middle", "bottom")}
    reference_12 = ref.indirect + two["indirect2"]

    def figures(ours, truth):
        return {"rel_rmse": relative_rmse(ours, truth, masks["whole"]),
                "share": {k: energy_share(ours, truth, m) for k, m in masks.items()}}

    out = {"indirect": figures(indirect, reference_12),
           "image": figures(direct + indirect, ref.direct + reference_12),
           "reference_noise": {"indirect1": ref.info.get("indirect_noise_rel_rmse"),
                               "indirect2": two["info"].get("indirect2_noise_rel_rmse")},
           "reference_bounce2_fraction": float(
               two["indirect2"][masks["whole"]].sum() / reference_12[masks["whole"]].sum())}
    if settings.get("bounces", 1) == 2:
        one = dict(settings, bounces=1)
        _, first, _ = render_buffers(scene, ref, renderer, **one)
        out["bounce2"] = figures(indirect - first, two["indirect2"])
    return out


def check_replacing(folder: Path, name: str, spp: int, force: bool) -> None:
    """Refuse, before any tracing, to replace folder/NAME_bounce2 made with more samples per
    pixel than `spp`: the default folder is the package's committed reference (1452 spp for
    Cornell), which a trial run at --spp 4 replaced without a word (audit 11)."""
    meta = folder / f"{name}_bounce2.json"
    if force or not meta.is_file():
        return
    try:
        made = int(json.loads(meta.read_text())["spp"])
    except (OSError, ValueError, KeyError, TypeError):
        return  # unreadable: nothing worth keeping
    if made > spp:
        raise ReferenceDataError(f"{meta} was made with {made} spp: --spp {spp} would replace "
                                 "it with a noisier one; pass --force, or -o DIR for another "
                                 "folder")


def main(argv=None):
    """python -m wgpu_il.fidelity.bounce2 SCENE [--spp N] [-o DIR]: trace and save."""
    import argparse
    import sys

    from ..scenes import builtins

    p = argparse.ArgumentParser(prog="python -m wgpu_il.fidelity.bounce2")
    p.add_argument("scene", choices=("cornell", "occluder"))
    p.add_argument("--spp", type=int, default=DEFAULT_SPP)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("-o", "--output", default=str(Path(__file__).parent / "references"))
    p.add_argument("--force", action="store_true",
                   help="replace a reference of more samples per pixel than --spp")
    args = p.parse_args(argv)
    scene = builtins.builtin_scene(args.scene)
    from ..errors import WgpuIlError

    try:
        check_replacing(Path(args.output), args.scene, args.spp, args.force)
    except WgpuIlError as e:
        print(f"wgpu-il: error: {e}", file=sys.stderr)
        raise SystemExit(1) from None

    def progress(done, spp, seconds):
        print(f"\r{args.scene}: {done}/{spp} spp, {seconds:.0f} s", end="", file=sys.stderr,
              flush=True)

    try:
        result = render_two_bounce(scene, args.size, args.size, args.spp, progress=progress)
        npz, meta = save_two_bounce(result, args.output, args.scene)
    except WgpuIlError as e:
        print(f"\nwgpu-il: error: {e}", file=sys.stderr)
        raise SystemExit(1) from None
    print(f"\nwrote {npz}, {meta}: {json.dumps(result['info'])}")


if __name__ == "__main__":
    main()
