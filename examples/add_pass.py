"""Adding a pass to the frame: one Python module (this file), one WGSL file (indirect_share.wgsl,
next to it) and one registry line (`register_pass(IndirectSharePass)` below), nothing in wgpu_il.

The pass, "indirect_share", writes the indirect light's share of each pixel's radiance,
luminance(indirect) / luminance(hdr) (Rec. 709 weights; 0 where the frame is black), into a
new buffer of the frame, `Frame.buffers["indirect_share"]` (H×W×1 float32). It reads the
composite's `indirect` and `hdr` by name, so it runs right after the composite (register_pass's
default place); with several lights it runs once, on their sum, as every pass added so does.
How much of the image the bounce carries is the question this renderer exists for (the kernel
alone leaves a Cornell box's ceiling black: docs/FIDELITY.md's energy shares).

    python examples/add_pass.py [WIDTH HEIGHT]

renders the Cornell box with the default hybrid gather and with the kernel alone and prints
the mean indirect share of each third of the image, and how far the pass is from the same
share computed in numpy from the frame's `indirect` and `hdr` buffers.

How it is tested: tests/test_example_pass.py imports this file, renders with the pass on
lavapipe (one light, several lights, the pipelined frames() loop) against the numpy share of
the same frame's buffers, checks enabled(), unregister_pass and the registry's refusals, and
that frames with the pass are replayed (`replayable = True`) bit for bit as recorded ones,
recorded again only at the comparisons that check its word (one frame in 64), never warned
about.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wgpu_il.frame.pass_list import register_pass
from wgpu_il.gpu.bindings import StorageTexture, Texture
from wgpu_il.passes.base import ComputePass, Output

#: Rec. 709 luminance weights, as indirect_share.wgsl's LUMA
LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)


class IndirectSharePass(ComputePass):
    name = "indirect_share"                     # its timestamp's name in Frame.timings
    shader = Path(__file__).resolve().with_name("indirect_share.wgsl")
    uses_frame = False                          # it reads no camera, light or G-buffer
    bindings = (Texture("indirect"), Texture("hdr"), StorageTexture("share_out", "r32float"))
    outputs = (Output("indirect_share", "r32float", "full"),)
    # its record() reads the frame's textures (by name), their generation, the full size and
    # the timer: what a replay's key holds (wgpu_il/frame/replay.py), so its frames may be
    # replayed; a pass that binds or packs by anything else returns that from replay_key(ctx).
    # The word is checked: the frame after a recording is recorded once more and compared
    # before it is replayed, and again every 64 frames (frame.replay.REVERIFY_EVERY); a pass
    # whose recordings differ gets one warning and is recorded every frame from then on. An
    # input replay_key misses thus shows at most 63 stale frames in a row before it is caught
    # (WGPU_IL_CHECK_REPLAY=1 compares every frame: the way to test a pass's word)
    replayable = True

    def record(self, encoder, ctx):
        t = ctx.textures
        bg = self.bind(ctx.generation, {"indirect": t["indirect"], "hdr": t["hdr"],
                                        "share_out": t[self.outputs[0].name]})
        self.dispatch(encoder, ctx, bg, *ctx.full)


register_pass(IndirectSharePass)  # the one registry line: every renderer's frame now has it


def numpy_share(indirect: np.ndarray, hdr: np.ndarray) -> np.ndarray:
    """The pass's share, from the frame's `indirect` and `hdr` buffers (H×W×4)."""
    total = hdr[..., :3] @ LUMA
    bounced = indirect[..., :3] @ LUMA
    return np.where(total > 0, bounced / np.where(total > 0, total, 1), 0).astype(np.float32)


def main(width: int = 96, height: int = 80):
    from wgpu_il import Renderer, load_scene

    scene = load_scene("cornell")
    out = {}
    for il in ("hybrid", "kernel"):
        frame = Renderer(width, height, il=il).render(
            scene, buffers=["indirect_share", "indirect", "hdr"])
        share = frame.buffers["indirect_share"][..., 0]
        thirds = [float(part.mean()) for part in np.array_split(share, 3, axis=0)]
        error = float(np.abs(share - numpy_share(frame.buffers["indirect"], frame.buffers["hdr"])).max())
        print(f"il={il}: mean indirect share by thirds (top, middle, bottom) "
              f"{', '.join(f'{v:.1%}' for v in thirds)}; max |pass − numpy| = {error:.2g}")
        out[il] = frame
    return out


if __name__ == "__main__":
    from wgpu_il.cli.script import run_with_arguments, whole

    run_with_arguments(main, whole(1), whole(1))  # bad input: one line, exit status 1
