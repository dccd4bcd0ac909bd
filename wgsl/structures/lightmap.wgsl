// Segment visibility through the light map of triangle lists (lightmap_build.wgsl): walk the
// segment's projection through the S×S map texel by texel (a 2D DDA), and in each texel test the
// triangles listed there — in lightmap-buckets mode only those of the depth buckets the segment
// crosses while inside that texel. First hit ends. Bindings (LightmapStructure.trace_bindings): the grid structure's (Trace,
// CellWalk, the Möller–Trumbore test); the including shader declares, besides the grid's
// bindings (grid_head/grid_nodes/grid_vertices hold the light map's lists and packed vertices,
// grid.walk.x its list-walk bound), `lightmap: LightmapParams`.
//
// The DDA runs in homogeneous clip coordinates: the segment's clip point is c(t) = c0 + t·dc, a
// texel column boundary u = k is the plane x = a·w through the light (a = 2k/S − 1), crossed at
// t = (a·w0 − x0) / (dx − a·dw). Nothing is divided by a small w: near the light, where the
// projection magnifies f32 rounding, the crossings stay as accurate as the clip coordinates.
// NDC x/w and y/w are monotone along a segment with w > 0, so each axis steps one way and a
// segment visits at most 2S − 1 texels; cells are clamped to the map (border texels stand for
// everything outside it, as in the build). The part of the segment in the near region
// (w < near.x, spot lights) is tested against the near list instead; only the rest is walked.
// Depth is linear along the segment, so in each texel it visits the buckets of the depth range
// of its own stretch there.
//
// Bounded loops: the DDA ≤ 2S steps, ≤ B buckets per texel, list walks ≤ the node capacity
// (lm_walk_list); `complete` says whether each reached a real exit.
#include "common/trace_core.wgsl"
#include "common/packed_hit.wgsl"
#include "common/lightmap_buckets.wgsl"

const LM_NONE: f32 = 1e30;  // "no further crossing on this axis"

// Parameter t where n(t)/w(t) reaches the level a, for a coordinate moving in direction `sign_q`
// (n = x or y of the clip point, linear in t as w is), or LM_NONE if it never does going forward.
fn lm_crossing(n0: f32, nd: f32, w0: f32, wd: f32, a: f32, sign_q: f32) -> f32 {
    let gd = nd - a * wd;
    if (gd * sign_q <= 0.0) {
        return LM_NONE;
    }
    return (a * w0 - n0) / gd;
}

// Next column (row) boundary crossing from texel index i when u (v) moves by `step` (±1, 0).
fn lm_next_u(i: i32, step: i32, c0: vec4f, dc: vec4f, sign_x: f32) -> f32 {
    let s = i32(lightmap.dims.x);
    let k = select(i, i + 1, step > 0);
    if (step == 0 || k < 1 || k > s - 1) {
        return LM_NONE;
    }
    let a = 2.0 * f32(k) / f32(s) - 1.0;
    return lm_crossing(c0.x, dc.x, c0.w, dc.w, a, sign_x);
}

fn lm_next_v(j: i32, step: i32, c0: vec4f, dc: vec4f, sign_y: f32) -> f32 {
    let s = i32(lightmap.dims.x);
    let k = select(j, j + 1, step > 0);
    if (step == 0 || k < 1 || k > s - 1) {
        return LM_NONE;
    }
    let b = 1.0 - 2.0 * f32(k) / f32(s);  // v = k ⇔ y/w = 1 − 2k/S
    return lm_crossing(c0.y, dc.y, c0.w, dc.w, b, sign_y);
}

struct LmMailbox {
    a: vec4u,
    b: vec4u,
}

// Test the triangles of one list until the first hit, as walk_cell (structures/grid.wgsl) but with
// an 8-entry mailbox of the triangles tested last: a 2D map lists every big surface (floor,
// walls) in every texel it covers, so a segment meets the same few triangles texel after texel.
fn lm_walk_list(list: u32, o: vec3f, d: vec3f, recent: ptr<function, LmMailbox>) -> CellWalk {
    var w = CellWalk(false, false, 0u);
    var node = grid_head[list];
    for (var outer = 0u; outer < grid.walk.x; outer++) {
        for (var k = 0u; k < LIST_CHUNK; k++) {
            if (node == LIST_END) {
                break;
            }
            let entry = grid_nodes[node];
            node = entry.y;
            let t = vec4u(entry.x);
            if (any((*recent).a == t) || any((*recent).b == t)) {
                continue;  // tested already: a miss, or the walk would have ended
            }
            *recent = LmMailbox(vec4u(entry.x, (*recent).a.xyz), vec4u((*recent).a.w, (*recent).b.xyz));
            w.visits++;
            if (hit_packed(entry.x, o, d)) {
                w.hit = true;
                break;
            }
        }
        if (w.hit || node == LIST_END) {
            w.complete = true;
            break;
        }
    }
    return w;
}

fn trace_lightmap(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, true, 0u, 0u);
    let s = lightmap.dims.x;
    let buckets = lightmap.dims.y;
    let d = p1 - p0;
    let c0 = lightmap.clip_from_world * vec4f(p0, 1.0);
    let c1 = lightmap.clip_from_world * vec4f(p1, 1.0);
    let dc = c1 - c0;
    var recent = LmMailbox(vec4u(LIST_END), vec4u(LIST_END));
    var t0 = 0.0;
    var t1 = 1.0;
    if (lightmap.walk.w == 1u) {
        let w_near = lightmap.near.x;
        if (min(c0.w, c1.w) < w_near) {
            // Part of the segment lies in the near region: the triangles reaching into it.
            let w = lm_walk_list(s * s * buckets, p0, d, &recent);
            tr.visits += w.visits;
            tr.steps++;
            if (!w.complete) {
                tr.complete = false;
                return tr;
            }
            if (w.hit || max(c0.w, c1.w) < w_near) {
                tr.blocked = w.hit;
                return tr;
            }
            let tc = (w_near - c0.w) / dc.w;  // dc.w ≠ 0: one end on either side
            if (c0.w < w_near) {
                t0 = tc;
            } else {
                t1 = tc;
            }
        }
    }
    let sf = f32(s);
    let start = c0 + dc * t0;
    let ndc = start.xy / start.w;
    let uv = vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5) * sf;
    var cell = vec2i(clamp(floor(uv), vec2f(0.0), vec2f(sf - 1.0)));
    // d(x/w)/dt and d(y/w)/dt have the constant signs of dx·w0 − x0·dw and dy·w0 − y0·dw
    let sign_x = sign(dc.x * c0.w - c0.x * dc.w);
    let sign_y = sign(dc.y * c0.w - c0.y * dc.w);
    let step = vec2i(i32(sign_x), -i32(sign_y));  // v grows as y/w falls
    var tx = lm_next_u(cell.x, step.x, c0, dc, sign_x);
    var ty = lm_next_v(cell.y, step.y, c0, dc, sign_y);
    let depth0 = dot(lightmap.depth.xyz, p0) + lightmap.depth.w;
    let depth_d = dot(lightmap.depth.xyz, d);
    var t = t0;
    var done = false;
    // At most 2S − 1 texels: each axis moves monotonically across at most S − 1 boundaries.
    for (var k = 0u; k < 2u * s; k++) {
        tr.steps++;
        let t_next = min(min(tx, ty), t1);
        var bucket = vec2u(0u);
        if (buckets > 1u) {
            // depth is linear along the segment: its range while inside this texel
            let da = depth0 + depth_d * t;
            let db = depth0 + depth_d * t_next;
            bucket = lightmap_bucket_range(min(da, db), max(da, db));
        }
        let base = (u32(cell.y) * s + u32(cell.x)) * buckets;
        var cut = false;
        for (var b = bucket.x; b <= bucket.y; b++) {  // at most B buckets
            let w = lm_walk_list(base + b, p0, d, &recent);
            tr.visits += w.visits;
            if (!w.complete) {
                cut = true;
                break;
            }
            if (w.hit) {
                tr.blocked = true;
                break;
            }
        }
        if (cut) {
            break;  // done stays false
        }
        if (tr.blocked || t_next >= t1) {
            done = true;
            break;
        }
        if (tx <= ty) {
            cell.x += step.x;
            tx = lm_next_u(cell.x, step.x, c0, dc, sign_x);
        } else {
            cell.y += step.y;
            ty = lm_next_v(cell.y, step.y, c0, dc, sign_y);
        }
        t = max(t, t_next);
    }
    tr.complete = done;
    return tr;
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    return trace_lightmap(p0, p1);
}
