"""The packed G-buffer texel (common/gbuffer_packing.wgsl) against a numpy reference: the GPU's
pack → unpack round trip equals numpy's, and its error against the input is what the packing
promises (octahedral normal ≤ 1e-4 rad, 16-bit albedo within one step, distance and emissive
code exact, the "drawn" flag set for every code)."""

import numpy as np

from wgpu_il.gpu import shaders

from conftest import run_kernel

KERNEL = """
@group(0) @binding(0) var<storage, read> inputs: array<vec4f>;   // normal xyz, distance; albedo, code
@group(0) @binding(1) var<storage, read_write> outputs: array<vec4f>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let i = id.x;
    if (i >= arrayLength(&inputs) / 2u) {
        return;
    }
    let a = inputs[2u * i];
    let b = inputs[2u * i + 1u];
    let t = pack_gbuffer(a.w, a.xyz, b.xyz, u32(b.w));
    outputs[2u * i] = vec4f(gbuffer_normal(t), gbuffer_ray_distance(t));
    // the code (≤ 0xffff: exact in f32), negative when the "drawn" flag is not set
    outputs[2u * i + 1u] = vec4f(gbuffer_albedo(t),
                                 select(-1.0, f32(gbuffer_emissive_code(t)), gbuffer_drawn(t)));
}
"""


def np_octahedral_encode(n):
    p = n[:, :2] / np.abs(n).sum(1, keepdims=True)
    folded = (1 - np.abs(p[:, ::-1])) * np.where(p >= 0, 1.0, -1.0)
    return np.where(n[:, 2:] >= 0, p, folded)


def np_octahedral_decode(e):
    n = np.concatenate([e, 1 - np.abs(e).sum(1, keepdims=True)], 1)
    fold = np.maximum(-n[:, 2], 0)
    n[:, 0] += np.where(n[:, 0] >= 0, -fold, fold)
    n[:, 1] += np.where(n[:, 1] >= 0, -fold, fold)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def np_round_trip(normal, albedo):
    snorm = np.round(np.clip(np_octahedral_encode(normal), -1, 1) * 32767)  # pack2x16snorm
    unorm = np.round(np.clip(albedo, 0, 1) * 65535)                         # pack2x16unorm
    return np_octahedral_decode(np.maximum(snorm / 32767, -1)), unorm / 65535


def gpu_round_trip(normal, distance, albedo, code):
    from wgpu_il.gpu.device import get_gpu

    source = shaders.load("common/gbuffer_packing.wgsl") + KERNEL
    data = np.zeros((len(normal), 2, 4), np.float32)
    data[:, 0, :3], data[:, 0, 3], data[:, 1, :3], data[:, 1, 3] = normal, distance, albedo, code
    out = run_kernel(get_gpu().device, source, data, data.nbytes, len(normal))
    result = np.frombuffer(out, np.float32).reshape(-1, 2, 4)
    return result[:, 0, :3], result[:, 0, 3], result[:, 1, :3], result[:, 1, 3]


def test_packing_round_trip_matches_numpy_and_its_error_bounds():
    rng = np.random.default_rng()
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    diagonals = np.array([[1, 1, -1], [-1, 1, -1], [1, -1, -1], [-1, -1, -1]]) / np.sqrt(3)
    random = rng.normal(size=(4000, 3))
    normal = np.concatenate([axes, diagonals, random / np.linalg.norm(random, axis=1, keepdims=True)])
    normal = normal.astype(np.float32).astype(np.float64)
    distance = rng.uniform(0.01, 500, len(normal)).astype(np.float32)
    albedo = np.concatenate([rng.uniform(0, 1, (len(normal) - 3, 3)),
                             [[0, 0, 0], [1, 1, 1], [0.5, 0.725, 0.05]]]).astype(np.float32)

    # the emissive code: EMISSIVE_NONE (0xffff) or 1 + a material index, never 0
    code = rng.integers(1, 0xFFFF, len(normal), endpoint=True)
    code[:2] = 1, 0xFFFF
    n_gpu, t_gpu, a_gpu, code_gpu = gpu_round_trip(normal, distance, albedo, code)
    n_ref, a_ref = np_round_trip(normal, albedo.astype(np.float64))

    np.testing.assert_array_equal(code_gpu, code)  # and ≥ 1: the "drawn" flag is set
    np.testing.assert_array_equal(t_gpu, distance)  # the distance travels as its f32 bits
    # f32 on the GPU, f64 here: a value within rounding of a quantisation tie may land one
    # 16-bit step (≤ 1e-4 in the normal) the other way; anything else must agree
    off = np.abs(n_gpu - n_ref).max(1)
    assert off.max() <= 1e-4 and np.mean(off > 2e-6) < 0.01
    assert np.abs(a_gpu - a_ref).max() <= 1 / 65535 + 1e-7 and np.mean(np.abs(a_gpu - a_ref) > 1e-6) < 0.01
    n64 = n_gpu.astype(np.float64)  # atan2 of |a×b| and a·b: arccos loses small angles to f32
    angle = np.arctan2(np.linalg.norm(np.cross(n64, normal), axis=1), (n64 * normal).sum(1))
    print(f"normal error: max {angle.max():.2e} rad, mean {angle.mean():.2e} rad")
    assert angle.max() <= 1e-4
    np.testing.assert_allclose(n_gpu[:6], axes, atol=1e-7)  # axis-aligned normals stay exact
    assert np.abs(a_gpu - albedo).max() <= 1 / 65535 + 1e-7
