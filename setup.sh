#!/usr/bin/env bash
# One-step setup for a fresh Debian/Ubuntu machine, then an action:
#   bash setup.sh render [ARGS...]   install, then `wgpu-il render ARGS` (default: cornell → cornell.png)
#   bash setup.sh test [PYTEST ARGS...]   install (with test extras and Xvfb), then `ruff check .` and the tests
# Installs lavapipe (mesa-vulkan-drivers) only when no Vulkan driver is present, so a machine
# with a real GPU keeps using it. Python packages go into ./.venv.
set -euo pipefail
cd "$(dirname "$0")"
action=${1:-render}
shift || true

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
  echo "setup.sh: need root (or sudo) to install: $*" >&2; return 1; fi; }

need_debs=()
has_vulkan_icd() {  # any Vulkan driver manifest in the standard places
  local f
  for f in /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json; do [ -e "$f" ] && return 0; done
  return 1
}
has_vulkan_icd || need_debs+=(mesa-vulkan-drivers)
ldconfig -p 2>/dev/null | grep -q libvulkan.so.1 || need_debs+=(libvulkan1)
python3 -c 'import venv, ensurepip' 2>/dev/null || need_debs+=(python3-venv)
if [ "$action" = test ]; then
  command -v Xvfb >/dev/null || need_debs+=(xvfb)
  # tests/test_backend_gl.py: wgpu's OpenGL/GLES backend on Mesa llvmpipe through EGL
  # (libglvnd's EGL and GLES loaders, Mesa's EGL vendor library and its swrast DRI driver)
  ldconfig -p 2>/dev/null | grep -q 'libEGL\.so\.1 ' || need_debs+=(libegl1)
  ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa\.so\.0 ' || need_debs+=(libegl-mesa0)
  ldconfig -p 2>/dev/null | grep -q 'libGLESv2\.so\.2 ' || need_debs+=(libgles2)
  ls /usr/lib/*/dri/swrast_dri.so >/dev/null 2>&1 || need_debs+=(libgl1-mesa-dri)
fi
if [ ${#need_debs[@]} -gt 0 ]; then
  echo "setup.sh: installing ${need_debs[*]}"
  as_root apt-get update -qq
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq --no-install-recommends "${need_debs[@]}" >/dev/null
fi

has_libllvm16() {  # libLLVM >= 16, named as wgpu_il/fidelity/mitsuba_scene.py looks for it
  local f
  for f in /usr/lib/*/libLLVM-1[6-9].so* /usr/lib/*/libLLVM-[2-9][0-9].so* \
           /usr/lib/*/libLLVM.so.1[6-9]* /usr/lib/*/libLLVM.so.[2-9][0-9]*; do
    [ -e "$f" ] && return 0
  done
  return 1
}
if [ "$action" = test ] && ! has_libllvm16; then
  # Mitsuba's llvm_ad_rgb variant (tests/test_fidelity.py: the path-traced reference's
  # conventions) needs libLLVM >= 16, and Debian 12's Mesa brings 15. Without it those tests skip.
  install_libllvm() {
    local v
    for v in 19 18 17 16; do
      DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq --no-install-recommends \
        "libllvm$v" >/dev/null 2>&1 && return 0
    done
    return 1
  }
  install_libllvm || { as_root apt-get update -qq >/dev/null 2>&1 && install_libllvm; } \
    || echo "setup.sh: no libLLVM >= 16 package found: the Mitsuba reference tests will skip"
fi

if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
# [view] adds the viewer's imgui panel (the window itself is a core dependency)
extras="[view]"
[ "$action" = test ] && extras="[test]"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".${extras}"
# The adapter's name tells at a glance whether this ran on a GPU or on lavapipe.
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}

case "$action" in
  render) exec .venv/bin/wgpu-il render "$@" ;;
  test)   .venv/bin/wgpu-il info | sed -n 1,3p  # sed reads it all: no broken pipe
          .venv/bin/ruff check .  # lint first ([tool.ruff] in pyproject.toml): a failure stops here
          exec .venv/bin/python -m pytest "$@" ;;
  *) echo "usage: bash setup.sh {render|test} [ARGS...]" >&2; exit 2 ;;
esac
