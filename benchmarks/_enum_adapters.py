import os, wgpu
print("CUDA_VISIBLE_DEVICES =", os.environ.get("CUDA_VISIBLE_DEVICES"), "->",
      [(i, a.info["device"], a.info["adapter_type"], a.info["backend_type"]) for i, a in enumerate(wgpu.gpu.enumerate_adapters_sync())])
