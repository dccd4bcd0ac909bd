"""Which Vulkan adapters a process sees under different CUDA_VISIBLE_DEVICES values, and which
one each WGPU_IL_ADAPTER_INDEX picks (docs/BATCH.md: why batch workers choose by index).

    python benchmarks/vulkan_adapters.py        # on a multi-GPU machine
"""

import json
import os
import subprocess
import sys

PROBE = """
import json, os, wgpu
from wgpu_il.gpu.device import candidate_adapters
print(json.dumps({"all": [a.info["device"] + " / " + a.info["adapter_type"] + " / " + a.info["backend_type"]
                          for a in wgpu.gpu.enumerate_adapters_sync()],
                  "wgpu_il candidates": [a.info["device"] for a in candidate_adapters()]}))
"""


def probe(**env_changes) -> dict:
    env = {**os.environ, **env_changes}
    for key, value in env_changes.items():
        if value is None:
            env.pop(key)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=False,
                         timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1]) if out.returncode == 0 else {"error": out.stderr[-300:]}


if __name__ == "__main__":
    for value in (None, "", "0", "1", "7"):
        print(f"CUDA_VISIBLE_DEVICES={value!r}:", probe(CUDA_VISIBLE_DEVICES=value))
