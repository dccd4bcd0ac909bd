// Reflective shadow map: from the light, each texel's world position, normal and reflected flux Φ.
#include <layouts>
#include <bindings>
#include <light>
#include "common/material.wgsl"


// Slope-scaled depth bias of the shadow map, in depth slopes per texel (passes/rsm.py says why).
override SLOPE_BIAS: f32 = 2.5;
// The VPL patch's cos θ_s (surface normal · direction to the light) is clamped to at least this:
// a texel seen edge-on covers an unbounded area, and its disk would spread Φ_j over all of it.
// 0.1 caps A_j at 10× the texel's footprint perpendicular to the light (84° incidence).
const MIN_PATCH_COSINE: f32 = 0.1;
// false in the pipeline of single-sided materials (passes/rsm.py): they are drawn from behind
// too, since they block the light, but their back faces reflect nothing.
override DOUBLE_SIDED: bool = true;
const BACK_FACE_DEPTH_OFFSET: f32 = 4e-6;
// The largest depth below 1 (the clear value, which the "less" depth test never passes).
const BELOW_ONE: f32 = 0.99999994;

struct RsmOut {
    @location(0) position: vec4f,  // w = 1 where a surface was drawn (cleared to 0)
    @location(1) normal: vec4f,
    @location(2) flux: vec4f,      // rgb: Φ_j in W (per unit RGB), w: the patch's area A_j in m²
    @builtin(frag_depth) depth: f32,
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
    // infinity, projection.py, but a steep enough slope still reaches 1), and the far ends of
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
    // The fragment sits on its texel's central ray, so the direction light → fragment is the
    // texel direction: cos β (solid-angle term) and cos α (cone falloff) are the same angle.
    let s = sample_light(light, in.world);
    // ΔΩ_j = a² cos³β sr (spot) or A_j = a² m² perpendicular to the light (directional)
    let texel_measure = rsm_texel_measure(light, s.cos_alpha);
    let flux = albedo * light.radiant.rgb * (cone_falloff(light, s.cos_alpha) * s.window)
        * texel_measure;
    let normal = facing_normal(in.normal, front_facing);
    // The patch the texel covers (docs/VPL_FORM_FACTOR.md): A_j = ΔΩ_j·r_j²/cos θ_s for a spot,
    // a² m² / cos θ_s for a directional light (1/r² is 1 there: sample_light's inv_r2).
    let cos_surface = max(abs(dot(normal, s.to_light)), MIN_PATCH_COSINE);
    let area = texel_measure / (s.inv_r2 * cos_surface);
    let reflects = DOUBLE_SIDED || front_facing;
    var out: RsmOut;
    out.position = vec4f(in.world, 1.0);
    out.normal = vec4f(normal, 0.0);
    out.flux = select(vec4f(0.0), vec4f(flux, area), reflects);
    out.depth = depth;
    return out;
}
