// G-buffer raster: depth plus one packed texel per pixel (ray distance, normal, albedo).
//
// Three rgba32float targets cost the H100/H200 ~1.8 ns a pixel in rasterisation, where these
// compute GPUs have few graphics units (benchmarks/raster_probe.py); one rgba32uint target and a
// compute pass that unpacks it (gbuffer_unpack.wgsl) write the same G-buffer for less.
#include <layouts>
#include <bindings>
#include "common/material.wgsl"
#include "common/gbuffer_packing.wgsl"


@vertex
fn vs_main(v: VertexIn) -> Varyings {
    return make_varyings(v, camera.clip_from_world);
}

@fragment
fn fs_main(in: Varyings, @builtin(front_facing) front_facing: bool) -> @location(0) vec4u {
    return pack_gbuffer(distance(in.world, camera.eye.xyz), facing_normal(in.normal, front_facing),
                        material_albedo(in.uv));
}
