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
// mean of its group's, position its group's texel nearest the group's flux-weighted mean.
#include <layouts>
#include <bindings>
#include "common/rsm_kernel.wgsl"
#include "common/far_field.wgsl"

override WORKGROUP: u32 = 8;
// cos of the widest angle between a texel's normal and the seed's within group A: 60° (0.5)
// recovered the most of the split's gain on the Cornell floor (0.8 and 0.95 a little less)
override SPLIT_COS: f32 = 0.5;

// One workgroup per cluster: its 8×8 invocations share the cluster's q² texels (texel i to
// invocation i mod 64) and combine their parts in shared memory. One invocation per cluster
// walked its 64 texels four times over for 256 clusters in all, 0.126 ms of an H100 frame:
// latency, with most of the GPU idle.
const LANES: u32 = 64u;  // WORKGROUP² (FarVplMapPass.workgroup = 8)

var<workgroup> lane_a: array<vec4f, LANES>;
var<workgroup> lane_b: array<vec4f, LANES>;
var<workgroup> lane_c: array<vec4f, LANES>;
var<workgroup> lane_d: array<vec4f, LANES>;
var<workgroup> lane_e: array<vec4f, LANES>;

// Invocation `lane`'s texels: i = lane + LANES·j < q², at (i mod q, i / q) in the cluster
// (row-major: the order the serial walk took, which the ties below keep).
fn texel_count() -> u32 {
    return CLUSTER * CLUSTER;
}

fn cluster_texel(base: vec2i, i: u32) -> vec2i {
    return base + vec2i(i32(i % CLUSTER), i32(i / CLUSTER));
}

// Σ over the lanes of lane_a … lane_e, into index 0 (call from uniform control flow).
fn sum_lanes(lane: u32) {
    workgroupBarrier();
    for (var stride = LANES / 2u; stride > 0u; stride /= 2u) {
        if (lane < stride) {
            lane_a[lane] += lane_a[lane + stride];
            lane_b[lane] += lane_b[lane + stride];
            lane_c[lane] += lane_c[lane + stride];
            lane_d[lane] += lane_d[lane + stride];
            lane_e[lane] += lane_e[lane + stride];
        }
        workgroupBarrier();
    }
}

// (value, texel index) pairs: the larger value, the earlier texel on a tie (as a serial walk
// keeping the first of equals finds it)
fn better_max(x: vec2f, y: vec2f) -> vec2f {
    return select(x, y, y.x > x.x || (y.x == x.x && y.y < x.y));
}

fn better_min(x: vec2f, y: vec2f) -> vec2f {
    return select(x, y, y.x < x.x || (y.x == x.x && y.y < x.y));
}

// lane_a.xy: the max pair, lane_b.xy: the min pair, into index 0 (uniform control flow).
fn pick_lanes(lane: u32) {
    workgroupBarrier();
    for (var stride = LANES / 2u; stride > 0u; stride /= 2u) {
        if (lane < stride) {
            lane_a[lane] = vec4f(better_max(lane_a[lane].xy, lane_a[lane + stride].xy),
                                 better_min(lane_a[lane].zw, lane_a[lane + stride].zw));
            lane_b[lane] = vec4f(better_min(lane_b[lane].xy, lane_b[lane + stride].xy), 0.0, 0.0);
        }
        workgroupBarrier();
    }
}

const NONE: f32 = 3.4e38;  // no texel (index), or no distance yet

struct Sums {
    flux: vec3f,
    area: f32,
    weighted_position: vec3f,
    weight: f32,
    count: f32,
}

// A group's position before snapping: its flux-weighted mean (the plain sum of positions over
// the count for unlit texels only, as the reference has it).
fn group_mean(g: Sums) -> vec3f {
    if (g.weight <= 0.0) {
        return g.weighted_position / max(g.count, 1.0);
    }
    return g.weighted_position / max(g.weight, 1e-30);
}

// One group's coarse VPL at `out` of the map and in its record (cy·2·FAR_SIZE + cx of
// `coarse_vpls`, layouts.COARSE_VPL_RECORD, which the far field and the blocked IL read).
// cluster_flags: the record's COARSE_VPL_HAS_B, the same in both groups' records.
fn store_group(out: vec2i, g: Sums, normal: vec3f, snapped: vec3f, cluster_flags: u32) {
    // the normal is kept even for an empty group: the far field's group test reads both
    textureStore(vpl_normal, out, vec4f(normal, 0.0));
    let record = u32(out.y) * 2u * FAR_SIZE + u32(out.x);
    if (g.count == 0.0) {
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

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(workgroup_id) cluster: vec3u, @builtin(local_invocation_index) lane: u32) {
    // every invocation takes part in each reduction (uniform control flow); the dispatch
    // holds exactly FAR_SIZE × FAR_SIZE workgroups
    let q = i32(CLUSTER);
    let base = vec2i(cluster.xy) * q;
    let n = texel_count();
    // 1. the seed: the brightest texel's normal (the first of equals)
    var brightest = vec2f(-1.0, NONE);
    for (var i = lane; i < n; i += LANES) {
        let t = cluster_texel(base, i);
        if (textureLoad(fine_position, t, 0).w != 0.0) {
            brightest = better_max(brightest, vec2f(luminance(textureLoad(fine_flux, t, 0).rgb),
                                                    f32(i)));
        }
    }
    lane_a[lane] = vec4f(brightest, NONE, NONE);
    lane_b[lane] = vec4f(NONE, NONE, 0.0, 0.0);
    pick_lanes(lane);
    let seed_index = lane_a[0].y;
    var seed = vec3f(0.0);
    if (seed_index != NONE) {
        seed = textureLoad(fine_normal, cluster_texel(base, u32(seed_index)), 0).xyz;
    }
    workgroupBarrier();  // lane_a[0] read by all before it is overwritten
    // 2. the groups' mean normals by the seed's cone
    var normal_a = vec4f(0.0);  // xyz: Σ w·n, w: count
    var normal_b = vec4f(0.0);
    for (var i = lane; i < n; i += LANES) {
        let t = cluster_texel(base, i);
        if (textureLoad(fine_position, t, 0).w == 0.0) {
            continue;
        }
        let nt = textureLoad(fine_normal, t, 0).xyz;
        let w = luminance(textureLoad(fine_flux, t, 0).rgb);
        if (dot(nt, seed) >= SPLIT_COS) {
            normal_a += vec4f(w * nt, 1.0);
        } else {
            normal_b += vec4f(w * nt, 1.0);
        }
    }
    lane_a[lane] = normal_a;
    lane_b[lane] = normal_b;
    lane_c[lane] = vec4f(0.0);
    lane_d[lane] = vec4f(0.0);
    lane_e[lane] = vec4f(0.0);
    sum_lanes(lane);
    let na = mean_normal(lane_a[0].xyz, seed);
    let has_b = lane_b[0].w > 0.0;
    let nb = mean_normal(lane_b[0].xyz, -seed);
    workgroupBarrier();
    // 3. every texel to the nearer group's normal: the groups the far field subtracts by
    var flux_a = vec4f(0.0);   // rgb: Σ Φ, w: Σ area
    var place_a = vec4f(0.0);  // xyz: Σ w·p, w: Σ w
    var flux_b = vec4f(0.0);
    var place_b = vec4f(0.0);
    var counts = vec4f(0.0);   // x: A's texels, y: B's
    for (var i = lane; i < n; i += LANES) {
        let t = cluster_texel(base, i);
        let p = textureLoad(fine_position, t, 0);
        if (p.w == 0.0) {
            continue;
        }
        let texel = textureLoad(fine_flux, t, 0);
        let w = luminance(texel.rgb);
        if (far_group(textureLoad(fine_normal, t, 0).xyz, na, nb, has_b) == 0u) {
            flux_a += texel;
            place_a += vec4f(w * p.xyz, w);
            counts.x += 1.0;
        } else {
            flux_b += texel;
            place_b += vec4f(w * p.xyz, w);
            counts.y += 1.0;
        }
    }
    lane_a[lane] = flux_a;
    lane_b[lane] = place_a;
    lane_c[lane] = flux_b;
    lane_d[lane] = place_b;
    lane_e[lane] = counts;
    sum_lanes(lane);
    let a = Sums(lane_a[0].rgb, lane_a[0].w, lane_b[0].xyz, lane_b[0].w, lane_e[0].x);
    let b = Sums(lane_c[0].rgb, lane_c[0].w, lane_d[0].xyz, lane_d[0].w, lane_e[0].y);
    workgroupBarrier();
    // 4. snap each group onto its texel nearest its mean (vpl_downsample.wgsl SNAP_TO_SURFACE
    // says why): the first of equally near ones
    let mean_a = group_mean(a);
    let mean_b = group_mean(b);
    var nearest_a = vec2f(NONE, NONE);
    var nearest_b = vec2f(NONE, NONE);
    for (var i = lane; i < n; i += LANES) {
        let t = cluster_texel(base, i);
        let p = textureLoad(fine_position, t, 0);
        if (p.w == 0.0) {
            continue;
        }
        if (far_group(textureLoad(fine_normal, t, 0).xyz, na, nb, has_b) == 0u) {
            nearest_a = better_min(nearest_a, vec2f(dot(p.xyz - mean_a, p.xyz - mean_a), f32(i)));
        } else {
            nearest_b = better_min(nearest_b, vec2f(dot(p.xyz - mean_b, p.xyz - mean_b), f32(i)));
        }
    }
    lane_a[lane] = vec4f(-1.0, NONE, nearest_a);  // .zw: the min pair of A
    lane_b[lane] = vec4f(nearest_b, 0.0, 0.0);
    pick_lanes(lane);
    if (lane == 0u) {
        var snapped_a = mean_a;
        var snapped_b = mean_b;
        if (lane_a[0].w != NONE) {
            snapped_a = textureLoad(fine_position, cluster_texel(base, u32(lane_a[0].w)), 0).xyz;
        }
        if (lane_b[0].y != NONE) {
            snapped_b = textureLoad(fine_position, cluster_texel(base, u32(lane_b[0].y)), 0).xyz;
        }
        let out = vec2i(cluster.xy);
        // HAS_B: group B kept texels after the reassignment, as the map's B texel shows it
        let cluster_flags = select(0u, COARSE_VPL_HAS_B, b.count > 0.0);
        store_group(out, a, na, snapped_a, cluster_flags);
        store_group(out + vec2i(i32(FAR_SIZE), 0), b, nb, snapped_b, cluster_flags);
    }
}
