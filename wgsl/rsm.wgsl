// Reflective shadow map, rasterised from the light: per texel the surface's world position, normal,
// albedo and whether it reflects, packed into 24 bytes (common/rsm_packing.wgsl), and the
// biased depth the lightmap and the drawn test read. rsm_unpack.wgsl turns them into the
// position, normal and reflected flux Φ every later pass reads (passes/rsm.py says why two steps).
#include <layouts>
#include <bindings>
#include <light>
#include "common/material.wgsl"
#include "common/rsm_packing.wgsl"

// Slope-scaled depth bias of the shadow map, in depth slopes per texel (passes/rsm.py says why).
override SLOPE_BIAS: f32 = 2.5;
// false in the pipeline of single-sided materials (passes/rsm.py): they are drawn from behind
// too, since they block the light, but their back faces reflect nothing.
override DOUBLE_SIDED: bool = true;
const BACK_FACE_DEPTH_OFFSET: f32 = 4e-6;
// The largest depth below 1 (the clear value, which the "less" depth test never passes).
const BELOW_ONE: f32 = 0.99999994;

struct RsmOut {
    @location(0) surface: vec4u,  // rsm.packed: position (3 × f32), octahedral normal
    @location(1) albedo: vec2u,   // rsm.albedo: 16-bit albedo, the reflects flag
    @builtin(frag_depth) depth: f32,  // below 1 exactly where a surface was drawn
}

@vertex
fn vs_main(v: VertexIn) -> Varyings {
    return make_varyings(v, light.clip_from_world);
}

@fragment
fn fs_main(in: Varyings, @builtin(front_facing) front_facing: bool) -> RsmOut {
    let albedo = material_albedo(in.uv);
    // The rasteriser's slope-scaled bias (m = max |∂z/∂x|, |∂z/∂y|), kept in front of the far
    // plane: a directional light's far plane hugs the scene (a spot's and a cube face's is at
    // infinity, core/projection.py, but a steep enough slope still reaches 1), and the far ends of
    // sloped surfaces (a floor's far side under a tilted light) would otherwise be biased past
    // 1 and dropped by the depth test, flux and shadow-map depth with them. A
    // clamped depth still lies behind the surface, so the shadow test is unchanged there.
    let z = in.clip.z;
    let slope = max(abs(dpdx(z)), abs(dpdy(z)));
    // A single-sided back face (it blocks the light but reflects nothing) must lose to the front
    // faces of its own closed mesh, whose biased depth can lie behind it: a box's near side,
    // seen steeply, has a larger depth slope than its parallel far side (over a plane the slope
    // of depth falls as 1/distance), and near the box's vertical edges a side seen edge-on has
    // a larger slope still. With the front faces' bias alone, 50 texels of the Cornell box's
    // 256² RSM on the tall box's silhouette went to its far side's back face and lost their flux
    // (the cornell_default golden: 2476 of 96×72 pixels changed, 1.0 % rel. RMSE); with 4× the
    // bias on back faces 10 texels (1543 pixels, 0.48 %); with 16× none. 4·10⁻⁶ of depth more
    // makes a back face lose a tie with a coplanar front face (the boxes' bottoms on the floor;
    // ~0.3 mm at 0.5 m with n = 0.5 mm: Δz = Δd·z²/n). A back face the light sees face-on (a
    // ceiling from above) has no slope, hence no bias, and blocks as it should.
    let back_face = !(DOUBLE_SIDED || front_facing);
    let bias = select(SLOPE_BIAS * slope, 16.0 * SLOPE_BIAS * slope + BACK_FACE_DEPTH_OFFSET,
                      back_face);
    let depth = min(z + bias, max(z, BELOW_ONE));
    let normal = facing_normal(in.normal, front_facing);
    var out: RsmOut;
    out.surface = pack_rsm_surface(in.world, normal);
    out.albedo = pack_rsm_albedo(albedo, DOUBLE_SIDED || front_facing);
    out.depth = depth;
    return out;
}
