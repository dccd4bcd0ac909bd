"""CPU ms per frame with a pass added from outside the package (examples/add_pass.py's
IndirectSharePass), recorded every frame and replayed (wgpu_il/frame/replay.py), and without it.

    python benchmarks/added_pass_cpu.py [--size 64x64] [--scene cornell] [--shadows grid]
        [--il hybrid] [--frames 300] [--rounds 5] [--isolated] [--modes M,...] [--tree PATH]
        [--reverify N]

Modes, each its own Renderer at the defaults but the size, measured in turn within each round
(interleaved: a machine whose load drifts shifts all of a round's modes alike):
`recorded` (the example's pass registered, replay off: every frame runs every pass's Python,
what a frame with an added pass did before added passes could say `replayable = True`),
`replayed` (the pass registered, replay on) and `builtin` (the pass unregistered, replay on:
the built-in frame alone). Each round a mode runs `frames` frames through FrameLoop (3 in
flight, nothing read back but timestamps and counters, as benchmarks/frame_cpu.py) after
2×depth frames of warm-up; printed: the median Frame.cpu_ms of each round and its mean (the mean
counts the frames a replayed recording with the added pass is recorded and compared again,
frame/replay.py REVERIFY_EVERY, which the median does not see), and how many of the round's
frames were replayed; isolated, also the median CPU of the frames replayed and of those
recorded (a replayed mode's: its re-verifications).
`--reverify N`: FrameReplay.reverify_every (the package's default
otherwise; a tree without it ignores it); a mode `replayed/N` is `replayed` with
reverify_every N (`replayed/never`: never re-verified, the replay before re-verification), its
own renderer, interleaved with the others. `--isolated`: nothing is submitted or mapped (as
frame_cpu_parts.py's): the frame's CPU work alone, lavapipe's frames in flight not competing for
the cores. `--tree PATH` imports wgpu_il from another source tree (`git archive REV wgpu_il |
tar -x -C PATH`): there, `replayed` is what that revision does with the pass registered.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "add_pass.py"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--tree", default=None)
    ap.add_argument("--size", default="64x64")
    ap.add_argument("--scene", default="cornell")
    ap.add_argument("--shadows", default="grid")
    ap.add_argument("--il", default="hybrid")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--depth", type=int, default=3)
    ap.add_argument("--isolated", action="store_true")
    ap.add_argument("--modes", default="recorded,replayed,builtin")
    ap.add_argument("--reverify", type=int, default=None)
    a = ap.parse_args(argv)
    if a.tree:
        sys.path.insert(0, a.tree)
    import wgpu_il
    from wgpu_il import Renderer
    from wgpu_il.bench.options import resolve_scene_spec
    from wgpu_il.frame import loop as frameloop
    from wgpu_il.frame.pass_list import register_pass, unregister_pass
    from wgpu_il.scenes.load import load_scene

    spec = importlib.util.spec_from_file_location("add_pass", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)  # registers IndirectSharePass
    pass_cls = example.IndirectSharePass

    print(f"# wgpu_il from {wgpu_il.__file__}", flush=True)
    w, h = (int(v) for v in a.size.split("x"))
    scene = load_scene(resolve_scene_spec(a.scene))
    modes = a.modes.split(",")
    renderers = {}
    for mode in modes:
        r = Renderer(w, h, il=a.il, shadows=a.shadows)
        r.replay.enabled = mode != "recorded"
        r.replay.check = False
        base, _, every = mode.partition("/")
        if (base not in ("recorded", "replayed", "builtin") or (every and base != "replayed")
                or (every and every != "never" and not every.isdigit())):
            ap.error(f"unknown mode {mode!r} (recorded, replayed, replayed/N, replayed/never, "
                     f"builtin)")
        every = every or a.reverify
        if every is not None:  # "never": as many frames as a run makes, and more
            r.replay.reverify_every = 1 << 62 if every == "never" else int(every)
        renderers[mode] = r
    if a.isolated:
        for r in renderers.values():
            r.device.queue.submit = lambda command_buffers: None
        frameloop.map_for_reading = lambda buffer: None

    def run(mode, n, measured=True):
        r = renderers[mode]
        loop = frameloop.FrameLoop(r, depth=a.depth, read_image=False, recover="flag")
        if not a.isolated:
            return [f.cpu_ms for f in loop.run(scene, [None] * n)]
        cpu = []
        for _ in range(n):
            before = r.replay.replayed
            ms = loop.submit(scene).cpu_ms
            cpu.append(ms)
            if measured:
                (replayed if r.replay.replayed > before else recorded)[mode].append(ms)
            loop.pending.clear()
        return cpu

    results = {mode: [] for mode in modes}
    means = {mode: [] for mode in modes}
    replays = {mode: [] for mode in modes}
    # isolated: each measured frame's CPU by whether it was replayed
    replayed = {mode: [] for mode in modes}
    recorded = {mode: [] for mode in modes}
    for _ in range(a.rounds):
        for mode in modes:
            builtin = mode == "builtin"
            if builtin:
                unregister_pass(pass_cls)
            try:
                r = renderers[mode]
                run(mode, 2 * a.depth, measured=False)  # warm: the pass list's change, the ring's buffers
                before = r.replay.replayed
                cpu = run(mode, a.frames)
                results[mode].append(statistics.median(cpu))
                means[mode].append(statistics.fmean(cpu))
                replays[mode].append(r.replay.replayed - before)
            finally:
                if builtin:
                    register_pass(pass_cls)
    where = ", isolated" if a.isolated else ""
    for mode in modes:
        rounds = results[mode]
        print(f"{a.scene} {a.size} il={a.il} shadows={a.shadows}{where} {mode:>8}: CPU ms per "
              f"frame, median of {a.frames}, rounds: " + " ".join(f"{m:.3f}" for m in rounds)
              + f"; median {statistics.median(rounds):.3f}; means: "
              + " ".join(f"{m:.3f}" for m in means[mode])
              + f"; median of means {statistics.median(means[mode]):.3f}; frames replayed per round "
              + ",".join(map(str, replays[mode]))
              + "".join(f"; {len(v)} {what} frames' median {statistics.median(v):.3f}"
                        for what, v in (("replayed", replayed[mode]), ("recorded", recorded[mode]))
                        if v), flush=True)


if __name__ == "__main__":
    main()
