"""GPU timestamps → milliseconds: wgpu-native resolves raw ticks, not the nanoseconds WebGPU
promises, so the ticks are scaled by the queue's timestamp period (1.0 on NVIDIA's Vulkan
driver and on lavapipe; 52.08 ns a tick on Intel GPUs, for example)."""

import numpy as np
import pytest

from wgpu_il.gpu import resources as g


def raw(pairs):
    return np.asarray(pairs, np.uint64).tobytes()


def test_ticks_scaled_by_the_timestamp_period():
    ticks = raw([[1000, 5000], [6000, 7000], [7000, 9000]])
    ns = g.timings_ms(["a", "b", "a"], ticks)
    assert ns == {"a": pytest.approx(6e-3), "b": pytest.approx(1e-3), "frame": pytest.approx(8e-3)}
    intel = g.timings_ms(["a", "b", "a"], ticks, period_ns=52.08)
    assert intel["a"] == pytest.approx(6e-3 * 52.08) and intel["frame"] == pytest.approx(8e-3 * 52.08)


def test_timer_reads_the_queue_period(gpu, monkeypatch):
    """The timer takes the device's period; a frame's timings follow it (frame loop included)."""
    assert g.timestamp_period_ns(gpu.device) == pytest.approx(1.0)  # lavapipe: ns ticks
    monkeypatch.setattr(g, "timestamp_period_ns", lambda device: 40.0)
    timer = g.GpuTimer(gpu)
    if not timer.enabled:
        pytest.skip("no timestamp queries on this adapter")
    assert timer.period_ns == 40.0
    from wgpu_il import Renderer
    from wgpu_il.scenes.builtins import make_cornell

    monkeypatch.undo()
    renderer = Renderer(8, 8, il="off", rsm_size=16)
    renderer.timer.period_ns = 1e-6  # a femtosecond a tick: every figure a millionth
    scene = make_cornell()
    single = renderer.render(scene, buffers=()).timings
    (piped,) = [f.timings for f in renderer.frames(scene, [None], read_image=False)]
    for timings in (single, piped):
        # a lavapipe frame of 1 ms to 10 s reads 1e-6 … 1e-2 ms: unscaled it would read ≥ 1
        assert timings and 0 < timings["frame"] < 1e-2
