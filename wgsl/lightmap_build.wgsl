// Light-map build (docs/PIPELINE.md "Alternative structure: 2D light-space list map"): every frame,
// insert each blocker triangle into the per-texel linked list of every texel of an S×S map over
// the light's projection that its projection touches, and (lightmap-buckets) into each of the
// texel's B light-space depth buckets its depth range overlaps.
//
// WebGPU has no conservative rasterisation, so this is a compute pass: per triangle its texel
// bounds, then an exact 2D separating-axis test of the projected triangle against every texel
// square in them (padded by near.z texels against f32 rounding; touching counts as overlap).
//
// The map is the light's NDC square [−1, 1]²; the border texels stand for everything beyond it
// (a border texel's square reaches to infinity outwards), so the map covers the whole plane.
// A spot light's projection diverges at its own plane (clip w = 0) and flips behind it, so the
// part of the world with clip w < near.x (the "near region": a thin slab at the light and all
// behind it) is not mapped: a triangle reaching into it goes once onto the near list (the extra
// list after the S·S·B texel lists), which a segment reaching into it tests in full, and only its
// part with w ≥ near.x − near.y (a polygon of ≤ 4 vertices) is projected into the map. The
// overlap margin near.y keeps the two sides consistent under rounding: whatever a segment's
// clipped part can hit is either mapped or on the near list. A directional light (orthographic,
// w ≡ 1) has no near region.
//
// Depth buckets (B > 1) are filled per texel: depth q is affine over a triangle's plane in NDC
// (spot: q = 1/w; directional: q = clip z), so its range over the texel's square is the range
// at the square's corners; intersected with the triangle's own depth range (and padded for the
// fit's rounding) it gives the buckets this texel lists the triangle in. A plane seen edge-on
// (ill-conditioned fit) falls back to the triangle's whole depth range. Buckets split the depth
// range uniformly, or log-spaced (buckets.w = 1; wgpu_il/passes/structures/lightmap.py LOG_BUCKETS).
//
// Entry points, dispatched in this order inside one compute pass (as grid_build.wgsl):
//   clear       one invocation per list: head = LIST_END; counters reset
//   insert      one invocation per blocker triangle: loops over the texels of its bounds; those
//               covering more than BIG_TEXELS texels are queued instead
//   prepare_big one invocation: indirect dispatch arguments for insert_big
//   insert_big  one invocation per (queued triangle, texel row of its bounds)
// Every loop is bounded (texels ≤ BIG_TEXELS or one row ≤ S, buckets ≤ B, polygon edges
// unrolled): lavapipe stops an invocation's loops after 65,535 iterations in total, and a row
// costs S·(1 + B) ≤ 2048·17 of them (settings limit S ≤ 2048, B ≤ 16).
#include <layouts>
// build_bindings of passes/structures/<structure>.py; group 1: big_args
#include <bindings>
#include "common/structure_build.wgsl"
#include "common/lightmap_buckets.wgsl"

override WORKGROUP: u32 = 64;
// Triangles whose texel bounds hold more texels than this go to the row-per-invocation path
// (each insertion is a chain of two dependent atomics: no thread may insert thousands of nodes).
override BIG_TEXELS: u32 = 64u;
// The plane fit for per-texel depth is used when |det| of the vertices' clip (x, y, w) rows
// exceeds this fraction of the product of their lengths (f32 rounding then perturbs the fit by
// ≲ 1e-3 of its terms), and its corner values are padded by PLANE_TOLERANCE of their terms.
override PLANE_CONDITION: f32 = 1e-4;
override PLANE_TOLERANCE: f32 = 1e-2;


// blocker_ranges: (first triangle, count)
// S·S·B texel lists (texel (y·S + x)·B + bucket), then the near list
// nodes: (triangle, next)
// state: [0] node counter (keeps counting past the capacity: the host's growth target),
// [1] overflow bits, [2] big triangles queued, [3] most texel rows of a queued triangle
// packed: the blocker triangles' vertices, 3 per triangle (by global triangle index), for the trace.

// The triangle's projection into the map: its part in front of the near region as a convex
// polygon (3 or 4 vertices, p[3] = p[0] for a triangle, so four edges are always tested), in
// texel coordinates (u right, v down), with its bounds, texel range and bucket range.
struct Footprint {
    p0: vec2f,
    p1: vec2f,
    p2: vec2f,
    p3: vec2f,
    count: u32,       // polygon vertices; 0: wholly in the near region (not in the map)
    lo: vec2f,        // exact bounds of the polygon (texels)
    hi: vec2f,
    texel_lo: vec2i,  // texel range of the padded bounds, clamped to the map
    texel_hi: vec2i,
    depth_lo: f32,    // depth range of the projected part (w or z)
    depth_hi: f32,
    plane: vec3f,     // q(X, Y) = plane·(X, Y, 1) over the triangle's plane (NDC X, Y)
    plane_ok: bool,   // false: seen (nearly) edge-on: use the whole depth range
    near: bool,       // some of the triangle lies in the near region: on the near list too
}

// Clip-space (x, y, w) and light-space depth of a world point.
fn light_point(p: vec3f) -> vec4f {
    let c = lightmap.clip_from_world * vec4f(p, 1.0);
    return vec4f(c.x, c.y, c.w, dot(lightmap.depth.xyz, p) + lightmap.depth.w);
}

fn texel_coords(c: vec4f) -> vec2f {
    let ndc = c.xy / c.z;
    return vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5) * f32(lightmap.dims.x);
}

fn footprint(tri: u32) -> Footprint {
    var f: Footprint;
    var v = array<vec4f, 3>(light_point(vertex(indices[3u * tri])),
                            light_point(vertex(indices[3u * tri + 1u])),
                            light_point(vertex(indices[3u * tri + 2u])));
    var poly: array<vec4f, 4>;
    var n = 0u;
    let spot = lightmap.walk.w == 1u;
    let w_near = lightmap.near.x;
    let w_clip = w_near - lightmap.near.y;
    f.near = spot && min(v[0].z, min(v[1].z, v[2].z)) < w_near + lightmap.near.y;
    // Clipped only where a vertex lies behind the clip plane (otherwise the clip returns the
    // triangle itself): a branch on the uniform `spot` alone, together with the one in
    // texel_buckets, makes lavapipe (Mesa 22.3) inline the uniforms and compile insert_big anew
    // at every dispatch, never freeing the old one (~440 KB of host memory per frame with
    // shadows="lightmap").
    if (spot && !all(vec3f(v[0].z, v[1].z, v[2].z) >= vec3f(w_clip))) {
        // Sutherland–Hodgman against the plane w = w_clip: at most 4 vertices
        for (var k = 0u; k < 3u; k++) {
            let a = v[k];
            let b = v[(k + 1u) % 3u];
            let a_in = a.z >= w_clip;
            if (a_in) {
                poly[n] = a;
                n++;
            }
            if (a_in != (b.z >= w_clip)) {
                poly[n] = mix(a, b, (w_clip - a.z) / (b.z - a.z));
                n++;
            }
        }
    } else {
        poly[0] = v[0];
        poly[1] = v[1];
        poly[2] = v[2];
        n = 3u;
    }
    f.count = n;
    if (n == 0u) {
        return f;
    }
    if (n == 3u) {
        poly[3] = poly[0];
    }
    f.p0 = texel_coords(poly[0]);
    f.p1 = texel_coords(poly[1]);
    f.p2 = texel_coords(poly[2]);
    f.p3 = texel_coords(poly[3]);
    f.lo = min(min(f.p0, f.p1), min(f.p2, f.p3));
    f.hi = max(max(f.p0, f.p1), max(f.p2, f.p3));
    let top = f32(lightmap.dims.x) - 1.0;
    let pad = lightmap.near.z;
    f.texel_lo = vec2i(clamp(floor(f.lo - pad), vec2f(0.0), vec2f(top)));
    f.texel_hi = vec2i(clamp(floor(f.hi + pad), vec2f(0.0), vec2f(top)));
    f.depth_lo = min(min(poly[0].w, poly[1].w), min(poly[2].w, poly[3].w));
    f.depth_hi = max(max(poly[0].w, poly[1].w), max(poly[2].w, poly[3].w));
    // the plane's q(X, Y): rows r_i = clip (x, y, w) of the vertices, r_i · (a, b, c) = q_i·w_i
    // (spot: q = 1/w, so 1; directional: w = 1, q = z) — Cramer's rule
    let r0 = v[0].xyz;
    let r1 = v[1].xyz;
    let r2 = v[2].xyz;
    let rhs = select(vec3f(v[0].w, v[1].w, v[2].w), vec3f(1.0), spot);
    let c12 = cross(r1, r2);
    let det = dot(r0, c12);
    f.plane = (rhs.x * c12 + rhs.y * cross(r2, r0) + rhs.z * cross(r0, r1)) / det;
    f.plane_ok = abs(det) > PLANE_CONDITION * length(r0) * length(r1) * length(r2);
    return f;
}

// The buckets of the triangle's part over the (padded) square [lo, hi] (texel coordinates):
// its plane's depth range at the square's corners, padded by PLANE_TOLERANCE of the terms' size
// against the fit's rounding, within the triangle's own range.
fn texel_buckets(f: Footprint, lo: vec2f, hi: vec2f) -> vec2u {
    var d_lo = f.depth_lo;
    var d_hi = f.depth_hi;
    if (f.plane_ok) {
        let s = f32(lightmap.dims.x);
        // NDC of the square: X = 2u/S − 1, Y = 1 − 2v/S
        let x = vec2f(2.0 * lo.x / s - 1.0, 2.0 * hi.x / s - 1.0);
        let y = vec2f(1.0 - 2.0 * hi.y / s, 1.0 - 2.0 * lo.y / s);
        let p = f.plane;
        let q = vec4f(p.x * x.x + p.y * y.x, p.x * x.y + p.y * y.x,
                      p.x * x.x + p.y * y.y, p.x * x.y + p.y * y.y) + p.z;
        let size = abs(p.x) * max(abs(x.x), abs(x.y)) + abs(p.y) * max(abs(y.x), abs(y.y)) + abs(p.z);
        let q_lo = min(min(q.x, q.y), min(q.z, q.w)) - PLANE_TOLERANCE * size;
        let q_hi = max(max(q.x, q.y), max(q.z, q.w)) + PLANE_TOLERANCE * size;
        var t_lo = q_lo;
        var t_hi = q_hi;
        var ok = true;
        if (lightmap.walk.w == 1u) {  // q = 1/w: in front of the light only if positive
            ok = q_lo > 0.0;
            t_lo = 1.0 / q_hi;
            t_hi = 1.0 / q_lo;
        }
        let a = max(d_lo, t_lo);
        let b = min(d_hi, t_hi);
        if (ok && a <= b) {
            d_lo = a;
            d_hi = b;
        }
    }
    // B = 1: bucket 0, chosen by a select rather than an early return on the uniform (see the
    // lavapipe leak in footprint)
    return select(lightmap_bucket_range(d_lo, d_hi), vec2u(0u), lightmap.dims.y == 1u);
}

// Does edge (a → b)'s normal separate the polygon (vertices relative to the box centre) from the
// box of half size h? Touching counts as overlap. A zero-length edge separates nothing.
fn separated(a: vec2f, b: vec2f, q0: vec2f, q1: vec2f, q2: vec2f, q3: vec2f, h: vec2f) -> bool {
    let e = b - a;
    let axis = vec2f(-e.y, e.x);
    let p = vec4f(dot(axis, q0), dot(axis, q1), dot(axis, q2), dot(axis, q3));
    let r = dot(h, abs(axis));
    return min(min(p.x, p.y), min(p.z, p.w)) > r || max(max(p.x, p.y), max(p.z, p.w)) < -r;
}

struct Square {
    lo: vec2f,
    hi: vec2f,
}

// Texel (i, j)'s square padded by near.z texels; border texels reach outwards past the
// polygon's bounds (they stand for the map's outside).
fn texel_square(f: Footprint, texel: vec2i) -> Square {
    let s = i32(lightmap.dims.x);
    let pad = lightmap.near.z;
    var lo = vec2f(texel) - pad;
    var hi = vec2f(texel) + 1.0 + pad;
    lo = select(lo, min(lo, f.lo - 1.0), texel == vec2i(0));
    hi = select(hi, max(hi, f.hi + 1.0), texel == vec2i(s - 1));
    return Square(lo, hi);
}

// Exact 2D separating-axis test of the footprint polygon against a texel's square.
fn overlaps_square(f: Footprint, sq: Square) -> bool {
    let lo = sq.lo;
    let hi = sq.hi;
    if (any(f.lo > hi) || any(f.hi < lo)) {
        return false;  // the box axes
    }
    let c = 0.5 * (lo + hi);
    let h = 0.5 * (hi - lo);
    let q0 = f.p0 - c;
    let q1 = f.p1 - c;
    let q2 = f.p2 - c;
    let q3 = f.p3 - c;
    // the polygon's edge normals, written out (no loop: no iteration budget used)
    return !(separated(q0, q1, q0, q1, q2, q3, h) || separated(q1, q2, q0, q1, q2, q3, h)
          || separated(q2, q3, q0, q1, q2, q3, h) || separated(q3, q0, q0, q1, q2, q3, h));
}

fn push(list: u32, tri: u32) {
    let i = atomicAdd(&state[0], 1u);
    if (i < lightmap.dims.z) {
        nodes[i] = vec2u(tri, atomicExchange(&head[list], i));
    } else {
        atomicOr(&state[1], NODES_FULL);
    }
}

// Test texel (x, y) and, on overlap, push the triangle onto the lists of its buckets.
fn insert_if_overlapping(f: Footprint, tri: u32, texel: vec2i) {
    let sq = texel_square(f, texel);
    if (!overlaps_square(f, sq)) {
        return;
    }
    let r = texel_buckets(f, sq.lo, sq.hi);
    let base = (u32(texel.y) * lightmap.dims.x + u32(texel.x)) * lightmap.dims.y;
    for (var b = r.x; b <= r.y; b++) {  // at most B
        push(base + b, tri);
    }
}

fn clear_item(i: u32) {
    let s = lightmap.dims.x;
    if (i <= s * s * lightmap.dims.y) {  // the texel lists and the near list
        atomicStore(&head[i], LIST_END);
    }
}

@compute @workgroup_size(WORKGROUP)
fn insert(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    if (i >= lightmap.dims.w) {
        return;
    }
    let tri = blocker_triangle(i, lightmap.walk.y);
    packed[3u * tri] = vec4f(vertex(indices[3u * tri]), 0.0);
    packed[3u * tri + 1u] = vec4f(vertex(indices[3u * tri + 1u]), 0.0);
    packed[3u * tri + 2u] = vec4f(vertex(indices[3u * tri + 2u]), 0.0);
    let f = footprint(tri);
    let s = lightmap.dims.x;
    if (f.near) {
        push(s * s * lightmap.dims.y, tri);
    }
    if (f.count == 0u) {
        return;
    }
    let n = f.texel_hi - f.texel_lo + 1;
    if (u32(n.x) * u32(n.y) > BIG_TEXELS) {
        queue_big(tri, u32(n.y), lightmap.walk.z);
        return;
    }
    for (var y = f.texel_lo.y; y <= f.texel_hi.y; y++) {  // at most BIG_TEXELS texels in all
        for (var x = f.texel_lo.x; x <= f.texel_hi.x; x++) {
            insert_if_overlapping(f, tri, vec2i(x, y));
        }
    }
}

@compute @workgroup_size(1)
fn prepare_big() {
    // one invocation per texel row of the queued triangle with the most rows (≤ S)
    write_big_args(lightmap.walk.z);
}

@compute @workgroup_size(WORKGROUP)
fn insert_big(@builtin(global_invocation_id) id: vec3u) {
    let tri = big[id.y];
    let f = footprint(tri);
    let y = f.texel_lo.y + i32(id.x);
    if (f.count == 0u || y > f.texel_hi.y) {
        return;
    }
    for (var x = f.texel_lo.x; x <= f.texel_hi.x; x++) {  // at most S texels
        insert_if_overlapping(f, tri, vec2i(x, y));
    }
}
