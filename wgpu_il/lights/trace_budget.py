"""One trace budget for a frame's light views (the `trace_budget` setting; docs/PIPELINE.md
"One trace budget for several lights").

With il="hybrid" and indirect shadows, each light view's blocked-IL trace thins its weak far
VPLs (one in far_shadow_stride traced) and, by near_shadows, its kernel's units; the untraced
ones are blocked in the ratio of the traced ones. Traced alone, every view would trace what a
single light traces, so a frame's segments grow with its views: on the H100 (rev 2bc4562) an
extra spot cost 1.86× the single light's frame above the G-buffer and cornell4's nine views
29.7 ms, most of it the traces.

"shared" (the default) gives each view a share of one light's trace instead: a view that
carries the fraction f of the frame's traced light power multiplies its far stride and its
kernel units' stride by m = 1/f (a power of two, 1…MAX_THINNING), and from m = 8 on also traces
one in m/4 of its strong far VPLs, blocking the others in the traced strong ones' ratio
(passes/blocked.py STRONG_SHARE; BlockedLightPass.thinned caps each stride at what its
interleave can spread). A spot or directional light alone traces as before; a point light
alone shares one view's budget among its six faces. The power is the kind's estimate of the
flux it sends into the view (LightKind.view_power): thinning changes which segments estimate
each view's blocked ratio, never what is summed, so a poor estimate costs noise, not light.

Lavapipe, 128², il="hybrid", grid, against every VPL traced (per-light, far_shadow_stride 1,
near_shadows "all"): segments, indirect rel. RMSE, energy (benchmarks/trace_budget_fidelity.py,
benchmarks/results/trace-budget-lavapipe-2026-12-17.md; rev b2ecfdd: with the packed RSM since,
the counts are 0.2–2 % lower at the same ratios and errors).

light_cost.py's lights: per-light → shared (its thinning)
- spot: 60,692 segments, 0.0095, 99.85 % → the same (1)
- spot + spot: 137,116, 0.0090, 99.77 % → 102,144 (0.74×), 0.0146, 99.71 % (1 and 4: the
  corner spot's 40° cone carries a fifth of the power)
- point: 89,536, 0.0028, 100.02 % → 40,887 (0.46×), 0.0128, 99.88 % (8 each face)
- cornell4 (nine views): 313,616, 0.0073, 99.82 % → 114,793 (0.37×), 0.0205, 100.01 % (2, then
  16)

The strong far VPLs are a view's nearby bright ones, which block unlike the weak ones: counted
among the weak instead (the importance threshold raised m times), cornell4 traced 86,552
segments (0.28×) at 0.0449 and lost 2 % of its indirect light to false shadow; their own ratio
keeps the energy within 0.1 %. The strides alone (strong ones all traced): 176,627 (0.56×) at
0.0181; one in m/2 strong ones: 104,461 (0.33×) at 0.0255.
"""

from __future__ import annotations

import math

#: the most a view's thinning multiplies its strides by: a view with 1/16 of the frame's power or
#: less still traces one in 4 of its strong far VPLs and, within the caps, one in 16 of the rest
MAX_THINNING = 16
#: the `trace_budget` setting's choices
TRACE_BUDGETS = ("shared", "per-light")


def thinning_for(powers) -> list[int]:
    """The thinning of each traced view of power `powers[i]`: 2^round(log2(Σ/p)) clamped to
    1…MAX_THINNING; a view with no power (nothing of it to block) the most; all 1 when no
    view has power."""
    total = float(sum(p for p in powers if p > 0))
    if not total > 0 or not math.isfinite(total):
        return [1] * len(powers)
    out = []
    for p in powers:
        if not p > 0:
            out.append(MAX_THINNING)
            continue
        exponent = round(math.log2(total / p))
        out.append(int(min(MAX_THINNING, max(1, 2 ** exponent))))
    return out


def view_thinning(settings, views, traced) -> list[int]:
    """Each of `views` ((light, kind, projection, uniforms, power): ViewUniforms.light_views,
    whose power is computed when the light's view is packed) its trace thinning:
    1 for every view unless trace_budget="shared" with il="hybrid" and more than one view
    whose blocked IL is traced (`traced[i]`); an untraced view 1 (it traces nothing)."""
    ones = [1] * len(views)
    if settings.trace_budget != "shared" or not settings.gather.far_field or sum(traced) < 2:
        return ones
    powers = [view[4] for view, t in zip(views, traced) if t]
    shares = iter(thinning_for(powers))
    return [next(shares) if t else 1 for t in traced]
