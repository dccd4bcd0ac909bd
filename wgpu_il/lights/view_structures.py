"""Light-space shadow structures with several light views (issue 15): the light map is built in
one view's projection, so a frame of several lights (or a point light's six cube faces) builds
one map per view; a world-space structure (grid, BVH, ...) is built once and traced for every
view. See docs/ARCHITECTURE.md "Several lights per frame".

Each view after the first that casts IL gets its own instance (`ShadowStructure.for_another_view`:
its own lists, pool, state block and uniform buffers, since every queue write of a frame lands
before its encoder runs; the pipelines are shared), prepared with that view's projection. The
renderer records each view's build in the light loop right before that view's blocked IL, and
checks every instance after the frame (render() and the pipelined loop alike)."""

from __future__ import annotations

import weakref


def traces_shadows(view) -> bool:
    """Light view `view` (a FrameContext) records the blocked IL, and so needs its own map: it
    casts indirect light (within `max_il_lights`) and is shadowed (within
    `max_shadowed_lights`). The one place that decides it here."""
    return view.light_il and view.light_shadowed


class ViewStructures:
    """The renderer's light-space structure instances of views 1, 2, ... (view 0's is the
    renderer's own `structure_for(mode)`), made on first use and kept."""

    def __init__(self, structure_for):
        # held weakly when it is a method (the renderer's): a bound method held here made a
        # cycle (renderer → view_structures → method → renderer), so `del renderer` freed
        # none of its GPU memory until Python's cyclic collector ran (gc.disable(): 4
        # renderers of 256² held 72 MB after their del)
        self._structure_for = (weakref.WeakMethod(structure_for)
                               if hasattr(structure_for, "__self__") else lambda: structure_for)
        self._instances: dict[tuple, object] = {}  # (shadows mode, view index ≥ 1) → instance

    def instance(self, mode: str, index: int):
        """Light view `index`'s instance of light-space structure `mode`."""
        structure_for = self._structure_for()
        if index == 0:
            return structure_for(mode)
        key = (mode, index)
        if key not in self._instances:
            self._instances[key] = structure_for(mode).for_another_view()
        return self._instances[key]

    def prepare(self, contexts: list):
        """The frame's view contexts (view 0 first, already holding the frame's structure):
        with a light-space structure, every later view casting IL gets its own instance,
        prepared with its own projection, in place in `contexts` (view 0's is prepared by
        begin_frame)."""
        structure = contexts[0].structure
        if structure is None or not structure.light_space:
            return
        for i, c in enumerate(contexts):
            if i > 0 and traces_shadows(c):
                contexts[i] = c.replace(structure=self.instance(c.settings.shadows, i))
                contexts[i].structure.prepare_frame(contexts[i])


def frame_structures(ctx) -> list:
    """The structure instances frame `ctx` builds and traces, view 0's first: one per light view
    casting IL for a light-space structure, else ctx.structure alone."""
    if not builds_per_view(ctx):  # one structure every view traces (the views' copies of ctx's)
        return [] if ctx.structure is None else [ctx.structure]
    views = ctx.light_views or (ctx,)
    return list({id(c.structure): c.structure for c in views
                 if c.structure is not None and (c is views[0] or traces_shadows(c))}.values())


def builds_per_view(ctx) -> bool:
    """The frame's structure is light-space: its build is recorded per light view, in the light
    loop, not once before it."""
    return ctx.structure is not None and ctx.structure.light_space
