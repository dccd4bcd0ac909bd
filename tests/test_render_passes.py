"""gpu/render_passes.py: a render pass begun from a cached C descriptor is the pass its descriptor
names: another view, load op, clear value or timestamp index is another descriptor, never the
one built before (a stale entry would draw into a texture the frame no longer reads)."""

import numpy as np
import pytest


@pytest.mark.gpu
def test_cached_descriptors_follow_their_attachments(gpu):
    from wgpu_il.frame.encoder import FrameEncoder
    from wgpu_il.gpu import resources as g
    from wgpu_il.gpu.render_passes import CACHED, RenderPassDescriptors

    d = gpu.device
    a, b = (g.texture(d, name, (4, 2), "rgba32float", g.TARGET_RW) for name in ("a", "b"))
    views = {"a": a.create_view(), "b": b.create_view()}
    descriptors = RenderPassDescriptors()

    def held(n):  # descriptors kept: none when every pass is begun by wgpu-py's own method
        return n if CACHED else 0

    def clear(name, value, load_op="clear"):
        # through a FrameEncoder, as the frame's passes begin theirs
        encoder = FrameEncoder(d.create_command_encoder(), merge=True)
        rp = descriptors.begin(encoder, color_attachments=[
            {"view": views[name], "load_op": load_op, "store_op": "store",
             "clear_value": value}])
        rp.end()
        d.queue.submit([encoder.finish()])

    def texels():
        return {n: v[..., :4] for n, v in g.read_textures(d, {"a": a, "b": b}).items()}

    clear("a", (1, 2, 3, 4))
    clear("b", (5, 6, 7, 8))  # another view: not a's pass again
    clear("a", (1, 2, 3, 4))  # the same descriptor: built once
    got = texels()
    assert np.all(got["a"] == [1, 2, 3, 4]) and np.all(got["b"] == [5, 6, 7, 8])
    assert len(descriptors) == held(2)
    clear("a", (0, 0, 0, 9))  # another clear value
    clear("b", (9, 9, 9, 9), load_op="load")  # loaded: b keeps what it holds
    got = texels()
    assert np.all(got["a"] == [0, 0, 0, 9]) and np.all(got["b"] == [5, 6, 7, 8])
    assert len(descriptors) == held(4)

    descriptors.limit = 4  # full: starts over, and still begins the pass asked for
    clear("b", (3, 3, 3, 3))
    assert np.all(texels()["b"] == [3, 3, 3, 3]) and len(descriptors) == held(1)
