"""The smoke subset on wgpu's OpenGL/GLES backend (Mesa llvmpipe through EGL in CI).

The GL device is probed for what the passes need (wgpu_il/gpu/backend_probe.py). On Mesa llvmpipe 15
(Debian 12) rgba32float is not renderable, which no pass needs (the raster passes write packed
integer targets); everything runs unchanged. Cornell at 64² (il=kernel; shadows off and grid) must
then match the Vulkan render; a capability the probe finds missing must end the CLI with one line
naming it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

CLI = [sys.executable, "-m", "wgpu_il"]
SIZE = ["--width", "64", "--height", "64", "--il", "kernel"]
ERROR_LINE = re.compile(r"^wgpu-il: error: \S.*$")
#: Relative RMSE allowed between the GL and Vulkan renders of cornell at 64². Measured on
#: llvmpipe 15: 2.6e-6 with shadows off and grid alike, since the RSM's raster writes packed
#: integer targets on both (passes/rsm.py). Before, GL rendered the RSM into rgba16float
#: (rgba32float is not renderable there) and measured 1.28e-4, all of it the half floats. The
#: bound leaves ~40× headroom.
GL_VS_VULKAN_RMSE = 1e-4

_GL_ADAPTER = """
import json, wgpu
from wgpu_il.gpu.environment import prepare_environment
from wgpu_il.gpu.backend_probe import probe
prepare_environment()
gl = [a for a in wgpu.gpu.enumerate_adapters_sync() if a.info.get("backend_type") == "OpenGL"]
found = probe(gl[0].request_device_sync()) if gl else None
print(json.dumps(found and {"device": gl[0].info["device"], "missing": found.missing}))
"""

# The CLI with one more required capability, one the GL backend lacks (shader-f16 is not among
# its features): the refusal path on a real driver, without a driver that lacks the others.
_CLI_NEEDING_F16 = """
import sys
from wgpu_il.gpu import backend_probe
backend_probe.REQUIRED += (("16-bit floats in shaders", "this test",
    "enable f16;\\n@group(0) @binding(0) var<storage, read_write> o: array<f32>;\\n"
    "@compute @workgroup_size(1) fn main() { o[0] = f32(f16(1.5)); }\\n"),)
from wgpu_il.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _env(**extra):
    env = dict(os.environ)
    env.pop("XDG_RUNTIME_DIR", None)
    env.pop("WGPU_IL_TRACEBACK", None)
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def gl_adapter():
    """The GL adapter's probe (in a subprocess: EGL state stays out of the test process); skips
    only where no GL adapter exists at all."""
    proc = subprocess.run([sys.executable, "-c", _GL_ADAPTER], env=_env(), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    if found is None:
        pytest.skip("no OpenGL/GLES adapter: EGL/Mesa GL is not installed (setup.sh test installs "
                    "libegl1, libegl-mesa0, libgles2, libgl1-mesa-dri)")
    return found


def _render(tmp_path, backend, shadows, name, cli=CLI):
    out = tmp_path / f"{name}.npy"
    proc = subprocess.run([*cli, "render", "cornell", "-o", str(out), *SIZE, "--shadows", shadows],
                          env=_env(WGPU_IL_BACKEND=backend), capture_output=True, text=True, timeout=300)
    return proc, out


@pytest.mark.parametrize("shadows", ["off", "grid"])
def test_gl_render_matches_vulkan(tmp_path, gl_adapter, gpu, capsys, shadows):
    if gl_adapter["missing"]:
        pytest.skip(f"{gl_adapter['device']} (OpenGL) lacks {'; '.join(gl_adapter['missing'])}")
    gl, gl_out = _render(tmp_path, "opengl", shadows, "gl")
    assert gl.returncode == 0 and gl.stderr == "", gl.stderr  # no driver report on stderr
    assert "(OpenGL)" in gl.stdout
    if str(gpu.info.get("backend_type", "")).lower() == "vulkan":
        # the Vulkan render through main() in this process, whose device is Vulkan already (a
        # subprocess paid wgpu's start and the pipelines' compilation: ~3 s, 10 s under load)
        from wgpu_il.cli import main

        vk_out = tmp_path / "vk.npy"
        code = main(["render", "cornell", "-o", str(vk_out), *SIZE, "--shadows", shadows])
        assert code == 0, capsys.readouterr().err
    else:
        vk, vk_out = _render(tmp_path, "vulkan", shadows, "vk")
        assert vk.returncode == 0, vk.stderr
    a, b = np.load(gl_out)[..., :3].astype(np.float64), np.load(vk_out)[..., :3].astype(np.float64)
    rmse = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2))
    assert np.all(np.isfinite(a)) and b.mean() > 0.05
    assert rmse < GL_VS_VULKAN_RMSE, rmse


def test_gl_refusal_is_one_line_naming_the_missing_capability(tmp_path, gl_adapter):
    proc, out = _render(tmp_path, "opengl", "off", "gl", cli=[sys.executable, "-c", _CLI_NEEDING_F16])
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1 and len(lines) == 1 and ERROR_LINE.match(lines[0]), proc.stderr
    assert "lacks 16-bit floats in shaders (needed by this test)" in lines[0]
    for missing in gl_adapter["missing"]:
        assert missing in lines[0]
    assert "WGPU_IL_BACKEND=vulkan" in lines[0]
    assert not out.exists()


def test_the_probes_pass_on_vulkan(gpu):
    """The probe pipelines are valid WebGPU: on the Vulkan device every one succeeds, so what GL
    lacks is the GL driver's, not a broken probe."""
    from wgpu_il.gpu.backend_probe import RENDER_TARGETS, REQUIRED, probe

    found = probe(gpu.device)
    assert len(REQUIRED) >= 3 and len(RENDER_TARGETS) == 2 and found.missing == []


class _RefusingDevice:
    """Every pipeline fails with a multi-line report, the way wgpu's GL backend words them;
    `renders` lists the render-target formats that do work."""

    def __init__(self, renders=()):
        self.renders = renders

    def create_shader_module(self, code):
        return code

    def create_compute_pipeline(self, **kw):
        import logging

        logging.getLogger("wgpu").error("Shader translation error\nPlease report it")
        raise RuntimeError("Validation Error\n\nCaused by:\n  translation failed")

    def create_render_pipeline(self, fragment, **kw):
        if fragment["targets"][0]["format"] not in self.renders:
            raise RuntimeError("Color state [0] is invalid\nFormat is not renderable")


def test_probe_work_arounds_and_refusals_are_one_line_and_quiet():
    import logging

    from wgpu_il.gpu.backend_probe import REQUIRED, probe

    logger = logging.getLogger("wgpu")
    seen = []
    handler = logging.Handler()
    handler.emit = seen.append
    logger.addHandler(handler)
    try:
        some = probe(_RefusingDevice(renders=("rgba32uint",)))
        neither = probe(_RefusingDevice())
    finally:
        logger.removeHandler(handler)
    assert some.missing[0] == "rg32uint render targets (needed by the RSM)"
    assert len(some.missing) == len(REQUIRED) + 1
    assert len(neither.missing) == len(REQUIRED) + 2
    assert neither.missing[0] == "rgba32uint render targets (needed by the G-buffer and the RSM)"
    assert all("\n" not in m for m in neither.missing)
    assert seen == [] and not logger.disabled  # the driver's report is not printed, logging restored
