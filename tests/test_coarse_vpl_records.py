"""The hybrid far field's coarse VPL records (gpu.layouts.COARSE_VPL_RECORD, passes/far_field.py
CoarseVplRecords): what FarVplMapPass writes there is the coarse map of its textures bit for
bit (which test_hybrid.py compares with the numpy split), and the far field and the blocked IL
read the same light whether they bind the records as a uniform array (C ≤ 16), as storage
(C ≥ 32 on a GPU; common/coarse_vpl_buffer.wgsl either way) or the map's textures instead
(C ≥ 32 on lavapipe: common/coarse_vpl_map.wgsl)."""

from __future__ import annotations

import numpy as np
import pytest
from test_indirect import random_scene, seeds, vpl_buffers

from wgpu_il.gpu.layouts import COARSE_VPL_HAS_B, COARSE_VPL_LIVE, COARSE_VPL_RECORD
from wgpu_il.passes import far_field

#: a 64² RSM merged once (32² VPL map), C = 8 (4×4 texels per cluster), a 5-wide kernel
SMALL = dict(il="hybrid", rsm_size=64, vpl_level=1, far_vpls=8, kernel=5, poison=True)


def _records(renderer) -> np.ndarray:
    """The frame's records (C = SMALL's far_vpls), as numpy structured records."""
    from wgpu_il.gpu import resources as g

    count = far_field.coarse_vpl_count(renderer.settings.far_size)
    buffer = renderer.textures.buffers[far_field.COARSE_VPLS]
    raw = g.read_buffer(renderer.device, buffer, np.uint8)[:count * COARSE_VPL_RECORD.size]
    return raw.view(COARSE_VPL_RECORD.dtype)


def test_records_hold_the_coarse_map():
    """Record cy·2C + cx = texel (cx, cy) of vplfar.*: position, normal, flux and area bit for
    bit; LIVE where the texel's position.w marks a group, HAS_B where its cluster's B does."""
    from wgpu_il import Renderer

    for seed in seeds(1):
        renderer = Renderer(24, 20, **SMALL)
        frame = renderer.render(random_scene(seed))
        position, normal, flux = vpl_buffers(frame, "vplfar")
        c = renderer.settings.far_size
        records = _records(renderer).reshape(c, 2 * c)
        live = position[..., 3] != 0
        assert live.any() and (~live).any(), f"seed={seed}: nothing to tell apart"
        has_b = np.tile(live[:, c:], (1, 2))
        for name, want in (("position", position[..., :3]), ("normal", normal[..., :3]),
                           ("flux", flux[..., :3]), ("area", flux[..., 3])):
            np.testing.assert_array_equal(records[name], want, err_msg=f"{name} seed={seed}")
        np.testing.assert_array_equal((records["flags"] & COARSE_VPL_LIVE) != 0, live)
        np.testing.assert_array_equal((records["flags"] & COARSE_VPL_HAS_B) != 0, has_b)
        print(f"seed={seed}: {int(live[:, :c].sum())} clusters lit, {int(live[:, c:].sum())} split")


def test_every_records_binding_gives_the_same_light(monkeypatch):
    """The far field and the blocked IL (brute force, far_shadow_stride 4: the weak far VPLs'
    mean reads the records too) from uniform records, storage records and the map's textures:
    the same texels, bit for bit."""
    from wgpu_il import Renderer

    names = ("il.far_lowres", "shadow.blocked_lowres")
    for seed in seeds(1):
        scene = random_scene(seed)
        out = {}
        for binding in ("uniform", "storage", "map"):
            monkeypatch.setattr(far_field, "records_binding",
                                lambda far_size, cpu, binding=binding: binding)
            renderer = Renderer(24, 20, **SMALL, shadows="brute", far_shadow_stride=4)
            assert renderer.passes["far_field"].records.binding == binding
            assert renderer.passes["blocked"].records.binding == binding
            out[binding] = renderer.render(scene, buffers=list(names)).buffers
        for name in names:
            want = out["uniform"][name]
            assert np.any(want[..., :3] != 0), f"{name} seed={seed}: nothing to compare"
            for binding in ("storage", "map"):
                np.testing.assert_array_equal(out[binding][name], want,
                                              err_msg=f"{name} from {binding} seed={seed}")


@pytest.mark.parametrize("far_vpls, cpu, binding", [(16, False, "uniform"), (16, True, "uniform"),
                                                    (32, False, "storage"), (32, True, "map")])
def test_records_binding_by_size_and_adapter(far_vpls, cpu, binding):
    """2C² records of 48 B: C = 16 (24 KiB) fits a uniform binding (64 KiB), C = 32 does not:
    storage on a GPU, the map's textures on lavapipe."""
    assert COARSE_VPL_RECORD.size == 48
    assert far_field.records_binding(far_vpls, cpu) == binding
    group = far_field.CoarseVplRecords(far_vpls, cpu).group
    first = {"uniform": "var<uniform> coarse_vpls", "storage": "var<storage, read> coarse_vpls",
             "map": "var far_position: texture_2d<f32>"}[binding]
    assert group.wgsl(2).startswith(f"@group(2) @binding(0) {first}")


@pytest.mark.parametrize("far_vpls, cpu, binding", [(16, False, "storage"), (16, True, "uniform"),
                                                    (32, False, "storage"), (32, True, "map")])
def test_storage_records_for_a_gpu_s_a_b(monkeypatch, far_vpls, cpu, binding):
    """WGPU_IL_STORAGE_RECORDS=1 binds the records as storage on a GPU where a uniform array
    fits (the A/B of the blocked IL's divergent record reads); lavapipe keeps its choice."""
    monkeypatch.setattr(far_field, "STORAGE_RECORDS", True)
    assert far_field.records_binding(far_vpls, cpu) == binding
