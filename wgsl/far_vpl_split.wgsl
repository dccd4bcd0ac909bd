// The hybrid gather's coarse VPL map, split by orientation (docs/VPL_FORM_FACTOR.md "2. Hybrid
// gather"): each cluster of CLUSTER×CLUSTER texels of the fine VPL map (the one the near-field
// kernel gathers) becomes up to two coarse VPLs, one per group of its texels' normals. Group A
// is every texel no further than acos(SPLIT_COS) from the normal of the cluster's brightest
// texel, group B the rest; then each texel goes to the group whose (flux-weighted mean) normal it
// is nearer (far_group in common/far_field.wgsl, the same test the far field's kernel
// subtraction uses, so each group's Φ_g − Σ_{t∈g} w(t)Φ_t ≥ 0 exactly).
//
// Why: one VPL per cluster merges the floor and the wall at their junction into one normal half
// way between them, which faces neither: on the Cornell floor the 16² far field had 64–86 % of
// what its fine texels give (the floor's bottom-third share 66.6 % shadowed against 81 % for the
// full gather); split, 85–94 %. Only clusters that straddle an edge get a B (25 of the Cornell
// box's 206 lit clusters at 16²), so it adds few VPLs.
//
// Layout: output texel (cx, cy) is cluster c's group A, (cx + FAR_SIZE, cy) its group B;
// position.w = 0 marks an empty group. Each VPL: flux and area summed, normal the flux-weighted
// mean of its group's, position its group's texel nearest the group's flux-weighted mean. The
// same values go to record cy·2·FAR_SIZE + cx (+ FAR_SIZE) of `coarse_vpls` (CoarseVplRecord,
// layouts.py), which the far field and the blocked IL read (common/coarse_vpl_buffer.wgsl); the map's
// textures are the coarse map as Frame.buffers shows it.
#include <layouts>
#include <bindings>
#include "common/rsm_kernel.wgsl"
#include "common/far_field.wgsl"

override WORKGROUP: u32 = 8;
// cos of the widest angle between a texel's normal and the seed's within group A: 60° (0.5)
// recovered the most of the split's gain on the Cornell floor (0.8 and 0.95 a little less)
override SPLIT_COS: f32 = 0.5;

struct Group {
    flux: vec3f,
    area: f32,
    weighted_position: vec3f,
    weighted_normal: vec3f,
    weight: f32,
    count: u32,
}

fn empty_group() -> Group {
    return Group(vec3f(0.0), 0.0, vec3f(0.0), vec3f(0.0), 0.0, 0u);
}

// The flux-weighted mean position of a non-empty group (its plain mean if all its texels are
// unlit): what the group's VPL is snapped onto the nearest texel of.
fn group_mean(g: Group) -> vec3f {
    var mean = g.weighted_position / max(g.weight, 1e-30);
    if (g.weight <= 0.0) {
        mean = g.weighted_position / f32(g.count);  // unlit texels only: their plain mean
    }
    return mean;
}

// One group's coarse VPL at `out` of the map and in its record. cluster_flags: the record's
// COARSE_VPL_HAS_B, the same in both groups' records.
fn store_group(out: vec2i, g: Group, normal: vec3f, snapped: vec3f, cluster_flags: u32) {
    // the normal is kept even for an empty group: the far field's group test reads both
    textureStore(vpl_normal, out, vec4f(normal, 0.0));
    let record = u32(out.y) * 2u * FAR_SIZE + u32(out.x);
    if (g.count == 0u) {
        textureStore(vpl_position, out, vec4f(0.0));
        textureStore(vpl_flux, out, vec4f(0.0));
        coarse_vpls[record] = CoarseVplRecord(vec3f(0.0), 0.0, normal, cluster_flags, vec3f(0.0),
                                              0.0);
        return;
    }
    textureStore(vpl_position, out, vec4f(snapped, 1.0));
    textureStore(vpl_flux, out, vec4f(g.flux, g.area));
    coarse_vpls[record] = CoarseVplRecord(snapped, g.area, normal,
                                          cluster_flags | COARSE_VPL_LIVE, g.flux, 0.0);
}

// Each loop below loads a texel's three values before it tests any: independent loads that a
// GPU issues together, where a load behind a test of the previous one waited for it (one
// invocation per cluster walks its q² texels four times; the map took 0.126 ms per light view on
// an H100 for 512 VPLs, latency with the GPU idle).
@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= FAR_SIZE || id.y >= FAR_SIZE) {
        return;
    }
    let q = i32(CLUSTER);
    let base = vec2i(id.xy) * q;
    // 1. the seed: the brightest texel's normal (the first of equally bright ones)
    var seed = vec3f(0.0);
    var brightest = -1.0;
    for (var y = 0; y < q; y++) {
        for (var x = 0; x < q; x++) {
            let t = base + vec2i(x, y);
            let live = textureLoad(fine_position, t, 0).w != 0.0;
            let w = luminance(textureLoad(fine_flux, t, 0).rgb);
            let n = textureLoad(fine_normal, t, 0).xyz;
            if (live && w > brightest) {
                brightest = w;
                seed = n;
            }
        }
    }
    // 2. the groups' mean normals by the seed's cone
    var a = empty_group();
    var b = empty_group();
    for (var y = 0; y < q; y++) {
        for (var x = 0; x < q; x++) {
            let t = base + vec2i(x, y);
            let live = textureLoad(fine_position, t, 0).w != 0.0;
            let n = textureLoad(fine_normal, t, 0).xyz;
            let w = luminance(textureLoad(fine_flux, t, 0).rgb);
            if (!live) {
                continue;
            }
            if (dot(n, seed) >= SPLIT_COS) {
                a.weighted_normal += w * n;
                a.count++;
            } else {
                b.weighted_normal += w * n;
                b.count++;
            }
        }
    }
    let na = mean_normal(a.weighted_normal, seed);
    let has_b = b.count > 0u;
    let nb = mean_normal(b.weighted_normal, -seed);
    // 3. every texel to the nearer group's normal: the groups the far field subtracts by
    a = empty_group();
    b = empty_group();
    for (var y = 0; y < q; y++) {
        for (var x = 0; x < q; x++) {
            let t = base + vec2i(x, y);
            let p = textureLoad(fine_position, t, 0);
            let n = textureLoad(fine_normal, t, 0).xyz;
            let texel = textureLoad(fine_flux, t, 0);
            if (p.w == 0.0) {
                continue;
            }
            let w = luminance(texel.rgb);
            var g = empty_group();
            if (far_group(n, na, nb, has_b) == 0u) {
                g = a;
            } else {
                g = b;
            }
            g.flux += texel.rgb;
            g.area += texel.w;
            g.weighted_position += w * p.xyz;
            g.weight += w;
            g.count++;
            if (far_group(n, na, nb, has_b) == 0u) {
                a = g;
            } else {
                b = g;
            }
        }
    }
    // 4. each group's VPL snapped onto its texel nearest its mean, both groups in one walk
    // (vpl_downsample.wgsl SNAP_TO_SURFACE says why; the first of equally near ones)
    let mean_a = group_mean(a);
    let mean_b = group_mean(b);
    var nearest_a = 3.4e38;
    var nearest_b = 3.4e38;
    var snapped_a = mean_a;
    var snapped_b = mean_b;
    for (var y = 0; y < q; y++) {
        for (var x = 0; x < q; x++) {
            let t = base + vec2i(x, y);
            let p = textureLoad(fine_position, t, 0);
            let n = textureLoad(fine_normal, t, 0).xyz;
            if (p.w == 0.0) {
                continue;
            }
            if (far_group(n, na, nb, has_b) == 0u) {
                let d = dot(p.xyz - mean_a, p.xyz - mean_a);
                if (d < nearest_a) {
                    nearest_a = d;
                    snapped_a = p.xyz;
                }
            } else {
                let d = dot(p.xyz - mean_b, p.xyz - mean_b);
                if (d < nearest_b) {
                    nearest_b = d;
                    snapped_b = p.xyz;
                }
            }
        }
    }
    let out = vec2i(id.xy);
    // HAS_B: group B kept texels in step 3, as the map's B texel shows it (a B that step 3 left
    // empty has no texel nearer nb: tested without it, every texel goes to A as in step 3)
    let cluster_flags = select(0u, COARSE_VPL_HAS_B, b.count > 0u);
    store_group(out, a, na, snapped_a, cluster_flags);
    store_group(out + vec2i(i32(FAR_SIZE), 0), b, nb, snapped_b, cluster_flags);
}
