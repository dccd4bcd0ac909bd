"""Bindings declared once (wgpu_il/gpu/bindings.py): the WGSL lines, layout and bind group come from
one tuple of named declarations; generated WGSL constants equal the Python ones on the GPU."""

import numpy as np
import pytest
import wgpu

from wgpu_il.gpu.bindings import Group, Storage, StorageTexture, Texture, Uniform, merge
from wgpu_il.gpu.layouts import CAMERA, CONSTANTS


def test_wgsl_lines_follow_declaration_order():
    group = Group((Uniform("camera", CAMERA), Texture("depth", "depth"),
                   Storage("out", "array<u32>", rw=True), StorageTexture("img", "rgba8unorm")), "t")
    assert group.wgsl(1).splitlines() == [
        "@group(1) @binding(0) var<uniform> camera: CameraUniforms;",
        "@group(1) @binding(1) var depth: texture_depth_2d;",
        "@group(1) @binding(2) var<storage, read_write> out: array<u32>;",
        "@group(1) @binding(3) var img: texture_storage_2d<rgba8unorm, write>;"]


def test_declaration_mistakes_are_caught():
    with pytest.raises(ValueError, match="duplicate"):
        Group((Texture("a"), Texture("a")))
    with pytest.raises(ValueError, match="declared twice differently"):
        merge((Storage("a", "array<u32>"),), (Storage("a", "array<f32>"),))
    assert merge((Texture("a"),), (Texture("a"), Texture("b"))) == (Texture("a"), Texture("b"))


@pytest.mark.gpu
def test_bind_group_by_name_and_generated_constants(gpu):
    """A compute pipeline made from declarations alone (compute_pipelines) writes every constant
    of `#include <layouts>`; they equal gpu.layouts.CONSTANTS bit for bit. A missing resource is a
    KeyError naming it."""
    from wgpu_il.gpu import shaders
    from wgpu_il.gpu.bindings import compute_pipelines

    u32 = [(n, v) for n, t, v in CONSTANTS if t == "u32"]
    f32 = [(n, v) for n, t, v in CONSTANTS if t == "f32"]
    body = "\n".join([f"    out_u[{i}] = {n};" for i, (n, _) in enumerate(u32)]
                     + [f"    out_f[{i}] = {n};" for i, (n, _) in enumerate(f32)])
    source = ("#include <layouts>\n#include <bindings>\n@compute @workgroup_size(1)\n"
              f"fn main() {{\n{body}\n}}\n")
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "constants_test.wgsl"
        path.write_text(source)
        group = Group((Storage("out_u", "array<u32>", rw=True),
                       Storage("out_f", "array<f32>", rw=True)), "constants")
        assert "const IL_FULL: u32" in shaders.load(path, bindings=group.wgsl(0))
        pipeline = compute_pipelines(gpu.device, path, {0: group})["main"]
    d = gpu.device
    usage = wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC
    out_u = d.create_buffer(size=4 * len(u32), usage=usage)
    out_f = d.create_buffer(size=4 * len(f32), usage=usage)
    with pytest.raises(KeyError, match="out_f"):
        group.bind_group(d, {"out_u": out_u})
    bg = group.bind_group(d, {"out_u": out_u, "out_f": out_f, "unused": out_f})
    encoder = d.create_command_encoder()
    cp = encoder.begin_compute_pass()
    cp.set_pipeline(pipeline)
    cp.set_bind_group(0, bg)
    cp.dispatch_workgroups(1)
    cp.end()
    d.queue.submit([encoder.finish()])
    got_u = np.frombuffer(d.queue.read_buffer(out_u), np.uint32)
    got_f = np.frombuffer(d.queue.read_buffer(out_f), np.float32)
    np.testing.assert_array_equal(got_u, [v for _, v in u32])
    np.testing.assert_array_equal(got_f, [v for _, v in f32])
