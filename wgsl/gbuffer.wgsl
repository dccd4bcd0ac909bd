// G-buffer: world position, world normal and albedo of the surface seen through each pixel.
#include <layouts>
#include "common/material.wgsl"

@group(0) @binding(0) var<uniform> camera: CameraUniforms;

struct GBufferOut {
    @location(0) position: vec4f,  // w = 1 where a surface was drawn (cleared to 0)
    @location(1) normal: vec4f,
    @location(2) albedo: vec4f,
}

@vertex
fn vs_main(v: VertexIn) -> Varyings {
    return make_varyings(v, camera.clip_from_world);
}

@fragment
fn fs_main(in: Varyings, @builtin(front_facing) front_facing: bool) -> GBufferOut {
    var out: GBufferOut;
    out.position = vec4f(in.world, 1.0);
    out.normal = vec4f(facing_normal(in.normal, front_facing), 0.0);
    out.albedo = vec4f(material_albedo(in.uv), 1.0);
    return out;
}
