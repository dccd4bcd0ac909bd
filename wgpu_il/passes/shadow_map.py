"""Pass 2c, the direct light's shadow map: depth only, rasterised from the light with the RSM's
projection but at its own size (`shadow_map_size`), so that direct shadows are sharp while the
RSM stays at the 256² the gather wants. With the RSM depth as the shadow map (256²) the Cornell
box's direct light was 0.108 rel. RMSE from the path tracer; a 1024² RSM gave 0.031.

Cost: one 4-byte depth write per covered texel and no fragment shader. The H100's raster output
costs ~0.05 ms per byte per pixel at 1.3 MP, i.e. ~0.04 ms/MB: a 2048² map (4.2 MP × 4 B ≈
17 MB if every texel is drawn once) is ~0.15 ms at worst, less where the light sees background.
"""

from __future__ import annotations

from .. import gpu as g
from ..gpu_scene import VERTEX_BUFFERS
from .base import Output
from .rsm import SLOPE_BIAS

#: default side S of the shadow map: 2048 on a GPU, 1024 on a CPU adapter (lavapipe)
DEFAULT_SIZE_GPU, DEFAULT_SIZE_CPU = 2048, 1024
#: PCF filter radius in world units at the receiver: one texel side of a map of this size (for a
#: spot, proportional to the receiver's distance along the light's axis, as a texel is), so the
#: penumbra is the same whatever `shadow_map_size` is: ~0.4 mm on the Cornell box's floor. The
#: point light casts hard shadows, so PCF only anti-aliases: Cornell 128² direct rel. RMSE
#: against exact ray casting (benchmarks/fidelity_measure.py) at S = 2048 is 0.014 without PCF,
#: 0.032 with a 1024-texel radius, 0.017 with this one. (A fraction of the scene's size fails on
#: scenes with a large ground plane: 4 cm on a 20 m plane.) A map coarser than this widens the
#: radius to half of one of its own texels (direct.wgsl): S = 1024 gives 0.030.
PCF_REFERENCE_SIZE = 4096


def pcf_radius(texel_side: float, rsm_size: int) -> float:
    """The PCF radius in the units of LightUniforms.rsm.z (texel_side of an rsm_size map)."""
    return texel_side * rsm_size / PCF_REFERENCE_SIZE


class ShadowMapPass:
    name = "shadow_map"
    outputs = (Output("shadow_map.depth", "depth32float", "shadow_map", render_target=True),)

    def __init__(self, gpu, frame_bgl, material_bgl):
        self.device = d = gpu.device
        module = g.shader_module(d, "shadow_map.wgsl")
        layout = d.create_pipeline_layout(bind_group_layouts=[frame_bgl, material_bgl])
        # The rasteriser's slope-scaled bias, in depth slopes per texel as the RSM's (rsm.py):
        # PCF taps in the receiver's tangent plane compare against texels up to ~1 texel off
        # their own (2×2 bilinear), where a sloped surface's depth differs by up to ~1 slope.
        # A fragment biased past the far plane is dropped and leaves depth 1 (lit): harmless
        # here, since only the farthest surface can be pushed there and nothing lies behind it.
        self.pipelines = {
            double_sided: d.create_render_pipeline(
                label=f"shadow map ({'double' if double_sided else 'single'}-sided)",
                layout=layout,
                vertex={"module": module, "entry_point": "vs_main", "buffers": VERTEX_BUFFERS},
                primitive={"topology": "triangle-list", "front_face": "ccw",
                           "cull_mode": "none" if double_sided else "back"},
                depth_stencil={"format": "depth32float", "depth_write_enabled": True,
                               "depth_compare": "less", "depth_bias_slope_scale": SLOPE_BIAS},
                fragment=None)
            for double_sided in (False, True)}

    def record(self, encoder, timer, textures, light_bind_group, gpu_scene):
        rp = encoder.begin_render_pass(
            label=self.name, color_attachments=[],
            depth_stencil_attachment={"view": textures["shadow_map.depth"],
                                      "depth_clear_value": 1.0, "depth_load_op": "clear",
                                      "depth_store_op": "store"},
            timestamp_writes=timer.writes(self.name))
        rp.set_bind_group(0, light_bind_group)
        gpu_scene.draw(rp, self.pipelines)
        rp.end()
