// G-buffer raster: depth plus one packed texel per pixel (ray distance, normal, albedo).
//
// Three rgba32float targets cost the H100/H200 ~1.8 ns a pixel in rasterisation, where these
// compute GPUs have few graphics units (benchmarks/raster_probe.py); one rgba32uint target and a
// compute pass that unpacks it (gbuffer_unpack.wgsl) write the same G-buffer for less.
#include <layouts>
#include <bindings>
#include "common/material.wgsl"
#include "common/gbuffer_packing.wgsl"
#include "common/emissive_texel.wgsl"


@vertex
fn vs_main(v: VertexIn) -> Varyings {
    return make_varyings(v, camera.clip_from_world);
}

@fragment
fn fs_main(in: Varyings, @builtin(front_facing) front_facing: bool) -> @location(0) vec4u {
    return pack_gbuffer(distance(in.world, camera.eye.xyz), facing_normal(in.normal, front_facing),
                        material_albedo(in.uv), material.flags.y);
}

struct EmissiveTargets {
    @location(0) packed: vec4u,
    // r32uint: the sampled linear texel, sRGB-encoded with 10 bits a channel
    // (common/emissive_texel.wgsl)
    @location(1) emissive_texel: u32,
}

// Scenes with an emissive texture: the packed texel plus the texture's sample (4 bytes a pixel
// more, so only those scenes draw with this entry point: gbuffer.py).
@fragment
fn fs_emissive(in: Varyings, @builtin(front_facing) front_facing: bool) -> EmissiveTargets {
    var out: EmissiveTargets;
    out.packed = pack_gbuffer(distance(in.world, camera.eye.xyz),
                              facing_normal(in.normal, front_facing), material_albedo(in.uv),
                              material.flags.y);
    out.emissive_texel = pack_emissive_texel(material_emissive_texel(in.uv));
    return out;
}
