"""The smoke subset on wgpu's OpenGL/GLES backend (Mesa llvmpipe through EGL in CI).

The GL device is probed for what the passes need (wgpu_il/backend_probe.py). Where it has all of
it, cornell at 64² (il=kernel; shadows off and grid) must match the Vulkan render; where it does
not, the CLI must refuse in one line naming each missing capability and write nothing. On Mesa
llvmpipe 15 (Debian 12) the probe finds rgba32float render targets and textureLoad from depth
textures missing, so the refusal tests run and the render comparison skips with that reason.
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
#: Relative RMSE allowed between the GL and Vulkan renders of one scene. NOT MEASURED: no GL
#: driver on the CI machine passes the probe. The two backends run the same WGSL through
#: different compilers (naga → GLSL vs SPIR-V), so rounding differs per pixel; 2% is a guess to
#: revisit when a GL driver that passes the probe is at hand.
GL_VS_VULKAN_RMSE = 0.02

_GL_ADAPTER = """
import json, wgpu
from wgpu_il.environment import prepare_environment
from wgpu_il.backend_probe import missing_capabilities
prepare_environment()
gl = [a for a in wgpu.gpu.enumerate_adapters_sync() if a.info.get("backend_type") == "OpenGL"]
print(json.dumps(None if not gl else
                 {"device": gl[0].info["device"], "missing": missing_capabilities(gl[0].request_device_sync())}))
"""


def _env(**extra):
    env = dict(os.environ)
    env.pop("XDG_RUNTIME_DIR", None)
    env.pop("WGPU_IL_TRACEBACK", None)
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def gl_adapter():
    """The GL adapter's name and missing capabilities (in a subprocess: EGL state stays out of
    the test process); skips only where no GL adapter exists at all."""
    proc = subprocess.run([sys.executable, "-c", _GL_ADAPTER], env=_env(), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    if found is None:
        pytest.skip("no OpenGL/GLES adapter: EGL/Mesa GL is not installed (setup.sh test installs "
                    "libegl1, libegl-mesa0, libgles2)")
    return found


def _render(tmp_path, backend, shadows, name):
    out = tmp_path / f"{name}.npy"
    proc = subprocess.run([*CLI, "render", "cornell", "-o", str(out), *SIZE, "--shadows", shadows],
                          env=_env(WGPU_IL_BACKEND=backend), capture_output=True, text=True, timeout=300)
    return proc, out


@pytest.mark.parametrize("shadows", ["off", "grid"])
def test_gl_render_matches_vulkan(tmp_path, gl_adapter, shadows):
    if gl_adapter["missing"]:
        pytest.skip(f"{gl_adapter['device']} (OpenGL) lacks {'; '.join(gl_adapter['missing'])}")
    gl, gl_out = _render(tmp_path, "opengl", shadows, "gl")
    assert gl.returncode == 0 and gl.stderr == "", gl.stderr
    vk, vk_out = _render(tmp_path, "vulkan", shadows, "vk")
    assert vk.returncode == 0, vk.stderr
    a, b = np.load(gl_out)[..., :3], np.load(vk_out)[..., :3]
    rmse = np.sqrt(np.mean((a - b) ** 2)) / max(np.sqrt(np.mean(b ** 2)), 1e-12)
    assert rmse < GL_VS_VULKAN_RMSE, rmse


def test_gl_refusal_is_one_line_naming_each_missing_capability(tmp_path, gl_adapter):
    if not gl_adapter["missing"]:
        pytest.skip(f"{gl_adapter['device']} (OpenGL) has every probed capability")
    proc, out = _render(tmp_path, "opengl", "off", "gl")
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1 and len(lines) == 1 and ERROR_LINE.match(lines[0]), proc.stderr
    for missing in gl_adapter["missing"]:
        assert missing.split(" (")[0] in lines[0]
    assert "WGPU_IL_BACKEND=vulkan" in lines[0]
    assert not out.exists()


def test_the_probes_pass_on_vulkan(gpu):
    """The probe objects are valid WebGPU: on the Vulkan device every probe succeeds, so a GL
    refusal is the GL driver's, not a broken probe."""
    from wgpu_il.backend_probe import PROBES, missing_capabilities

    assert len(PROBES) >= 3
    assert missing_capabilities(gpu.device) == []


def test_a_failing_probe_is_one_line_and_leaves_wgpu_logging_alone():
    import logging

    from wgpu_il.backend_probe import PROBES, missing_capabilities

    class RefusingDevice:
        def create_shader_module(self, code):
            return code

        def create_compute_pipeline(self, **kw):
            logging.getLogger("wgpu").error("Shader translation error\nPlease report it")
            raise RuntimeError("Validation Error\n\nCaused by:\n  translation failed")

        def create_render_pipeline(self, **kw):
            raise RuntimeError("Color state [0] is invalid\nFormat Rgba32Float is not renderable")

    logger = logging.getLogger("wgpu")
    seen = []
    handler = logging.Handler()
    handler.emit = seen.append
    logger.addHandler(handler)
    try:
        missing = missing_capabilities(RefusingDevice())
    finally:
        logger.removeHandler(handler)
    assert len(missing) == len(PROBES) and all("\n" not in m for m in missing)
    assert seen == [] and not logger.disabled
