import gc
import json
import math
import os
import signal

import numpy as np
import pytest

os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")

# A test process started as a background job of a non-interactive shell (`pytest ... &`, as a
# CI launcher may) inherits SIGINT ignored (POSIX), and Python then installs no
# KeyboardInterrupt handler: the tests of the CLI's interrupt handling (test_hardening's
# finalizer re-delivery, through _thread.interrupt_main, which does nothing for an ignored
# signal) need what an interactive `wgpu-il` has. Reproduced: that test alone failed when
# pytest was started with `&`, and passed in the foreground; no test changes SIGINT.
if signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, signal.SIG_DFL):
    signal.signal(signal.SIGINT, signal.default_int_handler)

#: signals whose Python handlers every test must leave as it found them
WATCHED_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


@pytest.fixture(autouse=True)
def _signal_handlers_left_as_found():
    """A handler a test leaves behind (ray.init's SIGTERM handler, a restore that misses) changes
    what every later test of interrupts sees, and only in full runs: fail that test instead."""
    watched = [getattr(signal, name) for name in WATCHED_SIGNALS if hasattr(signal, name)]
    before = {sig: signal.getsignal(sig) for sig in watched}
    yield
    changed = [f"{sig.name}: {before[sig]!r} -> {signal.getsignal(sig)!r}" for sig in watched
               if signal.getsignal(sig) != before[sig]]
    if changed:
        for sig in watched:  # the next test starts from the handlers this one found
            if before[sig] is not None:
                signal.signal(sig, before[sig])
        pytest.fail(f"the test left signal handlers changed ({'; '.join(changed)}); restore "
                    "them", pytrace=False)


def pytest_collection_finish(session):
    """Freeze what collection made (pytest, the test modules, wgpu's import: ~120k objects) and,
    where a collected test uses the GPU, the session's GPU made here first (the device, cffi's
    prefilled types): every full gc.collect() after (one ends each in-process CLI command,
    cli/safety.py; the tests' own) walked them all, 40-100 ms each, collecting none of them.
    Nothing a test makes is frozen (no test has run yet), so the tests that count what gc frees
    (weakref, object_counts, gc.get_objects(), which skips frozen objects) see all of theirs."""
    if session.config.option.collectonly:
        return
    if any("gpu" in getattr(item, "fixturenames", ()) for item in session.items):
        from wgpu_il.gpu.device import get_gpu

        try:
            get_gpu()
        except Exception:  # noqa: BLE001 - not cached: the gpu fixture says it, test by test
            pass
    gc.collect()
    gc.freeze()


def pytest_addoption(parser):
    parser.addoption("--regenerate-goldens", action="store_true",
                     help="rewrite tests/goldens/*.png from the current renderer")


@pytest.fixture(scope="session")
def gpu():
    from wgpu_il.gpu.device import get_gpu

    return get_gpu()


def build_once(gpu, structure):
    """Record a shadow structure's build (`structure.record`, untimed) alone and submit it; its
    results are read back afterwards (read_state, check, occupancy...)."""
    from wgpu_il.gpu.resources import NoTimer

    encoder = gpu.device.create_command_encoder()
    structure.record(encoder, NoTimer())
    gpu.device.queue.submit([encoder.finish()])


def run_kernel(device, source: str, inputs: np.ndarray, out_bytes: int, invocations: int) -> bytes:
    """Run a test kernel's `main` (@workgroup_size(64), at least `invocations` of it) on `inputs`,
    the read-only storage buffer at binding 0, into a fresh `out_bytes` one at binding 1, poisoned
    with NaN first so that a word the kernel leaves unwritten shows; the output's bytes."""
    import wgpu

    pipeline = device.create_compute_pipeline(layout="auto", compute={
        "module": device.create_shader_module(code=source), "entry_point": "main"})
    src = device.create_buffer_with_data(data=inputs.tobytes(), usage=wgpu.BufferUsage.STORAGE)
    out = device.create_buffer(size=out_bytes, usage=wgpu.BufferUsage.STORAGE
                               | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST)
    device.queue.write_buffer(out, 0, np.full(out_bytes // 4, np.nan, np.float32).tobytes())
    bg = device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": {"buffer": src}}, {"binding": 1, "resource": {"buffer": out}}])
    encoder = device.create_command_encoder()
    cp = encoder.begin_compute_pass()
    cp.set_pipeline(pipeline)
    cp.set_bind_group(0, bg)
    cp.dispatch_workgroups(-(-invocations // 64))
    cp.end()
    device.queue.submit([encoder.finish()])
    return device.queue.read_buffer(out)


def plane_mesh(half=10.0, y=0.0, name="plane"):
    from wgpu_il import Mesh

    p = [[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]]
    return Mesh(name, positions=p, indices=[[0, 2, 1], [0, 3, 2]])  # counter-clockwise from +Y


#: the 12 outward (counter-clockwise) triangles of a box's 8 corners, corner i at (x, y, z) of
#: (lo, hi) with x varying slowest and z fastest; flat, as a glTF index buffer
BOX_FACES = [0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1,
             2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4, 1, 5, 7, 1, 7, 3]


def box_mesh(lo, hi, name="box", material=0):
    """Closed axis-aligned box with outward-facing (counter-clockwise) triangles."""
    from wgpu_il import Mesh

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return Mesh(name, positions=c, indices=np.reshape(BOX_FACES, (-1, 3)), material=material)


class GltfDoc:
    """A glTF document built by hand with one base64 buffer: `accessor` appends an array as a
    buffer view of its own, `write` saves the .gltf."""

    def __init__(self, materials: list):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}],
                    "nodes": [], "meshes": [], "accessors": [], "bufferViews": [],
                    "materials": materials}

    def accessor(self, values: np.ndarray, ctype: int, atype: str) -> int:
        """The accessor of `values` (count: rows, or elements of a flat array), 4-byte aligned
        in the buffer; a float VEC3 one carries its min and max, as glTF's POSITION must."""
        data = values.tobytes()
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob),
                                        "byteLength": len(data)})
        self.blob += data
        count = len(values) if values.ndim > 1 else values.size
        acc = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": ctype,
               "count": count, "type": atype}
        if atype == "VEC3" and ctype == 5126:
            acc["min"], acc["max"] = values.min(0).tolist(), values.max(0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def write(self, path):
        import base64

        self.doc["buffers"] = [{"byteLength": len(self.blob), "uri": "data:application/"
                                "octet-stream;base64," + base64.b64encode(self.blob).decode()}]
        path.write_text(json.dumps(self.doc))
        return path


@pytest.fixture
def spot_over_plane():
    """A spot light 2 m above a large plane of albedo 0.5, looked at from straight above."""
    from wgpu_il import Camera, Material, Scene, SpotLight

    light = SpotLight(position=[0, 2, 0], direction=[0, -1, 0], intensity=10.0,
                      color=[1.0, 0.8, 0.6], inner_cone_angle=math.radians(20),
                      outer_cone_angle=math.radians(40))
    camera = Camera.look_at((0, 4, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=60)
    return Scene([plane_mesh()], [Material("grey", [0.5, 0.5, 0.5, 1])], [camera], [light], name="plane")


def spot_radiance(light, albedo, x, n):
    """ρ/π · c·I · f(α) · max(0, n·l) / r² with the glTF cone falloff, as PIPELINE.md states it
    (computed here, independently of the shaders)."""
    v = light.position - x
    r2 = np.sum(v * v, -1)
    to_light = v / np.sqrt(r2)[..., None]
    cos_alpha = np.sum(-to_light * light.direction, -1)
    ci, co = math.cos(light.inner_cone_angle), math.cos(light.outer_cone_angle)
    scale = 1 / max(1e-3, ci - co)
    f = np.clip(cos_alpha * scale - co * scale, 0, 1) ** 2
    cos_theta = np.maximum(np.sum(n * to_light, -1), 0)
    return np.asarray(albedo) / math.pi * light.radiant_color * (f * cos_theta / r2)[..., None]


def triangle_soup(rng, count, sizes=(0.05, 0.2, 0.6), scale=(3.0, 1.5, 2.0)):
    """count random triangles in the box [0, scale] (non-cubic), of mixed sizes (half-extents
    drawn from `sizes`), a fifth of them axis-aligned (flat in one axis at a 0.1 m step)."""
    scale = np.asarray(scale)
    tris = []
    for _ in range(count):
        c = rng.uniform(0, 1, 3) * scale
        size = rng.choice(list(sizes))
        t = c + rng.uniform(-size, size, (3, 3))
        if rng.uniform() < 0.2:  # axis-aligned
            axis = rng.integers(0, 3)
            t[:, axis] = np.round(c[axis], 1)
        tris.append(t)
    return np.array(tris)


def grazing_segments(rng, tris, count, lo, hi, axis_parallel=True):
    """(p0, p1, on_purpose): `count` (≥ 1700) random float32 segments in the box [lo, hi]: long
    ones, 500 short ones, 300 ending on an edge midpoint, 600 grazing through an edge midpoint or
    a vertex at mid-span (marked `on_purpose`) and, with `axis_parallel`, 300 parallel to an axis
    (zero direction components: a box test's 1/d)."""
    p0 = rng.uniform(lo, hi, (count, 3)).astype(np.float32)
    p1 = rng.uniform(lo, hi, (count, 3)).astype(np.float32)
    p1[:500] = p0[:500] + rng.normal(0, 0.1, (500, 3)).astype(np.float32)
    pick = tris[rng.integers(0, len(tris), 300)]
    p1[500:800] = pick[:, 0] + 0.5 * (pick[:, 1] - pick[:, 0])
    pick = tris[rng.integers(0, len(tris), 600)]
    through = np.concatenate([pick[:300, 1] + 0.5 * (pick[:300, 2] - pick[:300, 1]), pick[300:, 2]])
    p1[800:1400] = 2 * through - p0[800:1400]
    if axis_parallel:
        p1[1400:1700] = p0[1400:1700]
        axis = rng.integers(0, 3, 300)
        p1[1400 + np.arange(300), axis] += rng.uniform(-1.5, 1.5, 300).astype(np.float32)
    on_purpose = np.zeros(count, bool)
    on_purpose[800:1400] = True
    return p0, p1, on_purpose


def move_blocker(scene, dx=0.8):
    """Move the occluder scene's blocker dx metres along +x (a transform change only)."""
    blocker = next(m for m in scene.meshes if m.name == "blocker")
    moved = blocker.transform.copy()
    moved[0, 3] += dx
    blocker.transform = moved
