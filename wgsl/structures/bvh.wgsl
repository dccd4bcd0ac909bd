// Shadow structure "bvh": segment visibility through the linear BVH of bvh_build.wgsl
// (passes/structures/bvh.py): depth-first any-hit traversal with a small stack, both child boxes
// tested at their parent (one 64-byte node fetch per step, as in Aila & Laine 2009), the nearer
// child first, and the first hit ends it. Same triangle test (hit_triangle: Möller–Trumbore,
// t ∈ (EPS_T, 1 − EPS_T)), Trace struct and `complete` convention as the other structures.
//
// Bindings (BvhStructure.trace_bindings):
//   bvh: BvhParams — dims.x leaves n, dims.y first packed leaf (vec4f index), walk.x outer
//                    iterations (⌈n / LIST_CHUNK⌉ + 1)
//   bvh_nodes: array<vec4f> — the build's packed buffer: per internal node i, at 4i:
//                    (left box min, left ref), (left box max, right ref), (right box min, 0),
//                    (right box max, 0); then 3 vertices per leaf (sorted order) at dims.y + 3k.
//                    A ref is bitcast(node or LEAF | leaf, + REF_BIAS) (bvh_build.wgsl).
//
// Bounded loops: each internal node is visited at most once per segment, so n − 1 steps always
// reach an exit; the walk is nested (walk.x × LIST_CHUNK) because lavapipe stops an
// invocation's loops after 65,535 iterations, and `complete` reports whether it reached one.
#include "common/trace_core.wgsl"

const BVH_LEAF: u32 = 0x40000000u;
const BVH_REF_BIAS: u32 = 0x00800000u;
// Deeper than any Karras tree over 30-bit codes (≤ 63 levels); a full stack ends the walk
// as incomplete rather than dropping a subtree.
const BVH_STACK: u32 = 64u;

fn bvh_ref(w: f32) -> u32 {
    return bitcast<u32>(w) - BVH_REF_BIAS;
}

// Entry parameter of o + t·d, t ∈ [0, 1], into the box [lo, hi]; 2 when it misses. `inv` is
// 1 / d with zero components replaced by 1e30 (finite, so no 0 · ∞ NaN on a slab face).
fn bvh_box_entry(lo: vec3f, hi: vec3f, o: vec3f, inv: vec3f) -> f32 {
    let ta = (lo - o) * inv;
    let tb = (hi - o) * inv;
    let near = min(ta, tb);
    let far = max(ta, tb);
    let t_in = max(max(near.x, near.y), max(near.z, 0.0));
    let t_out = min(min(far.x, far.y), min(far.z, 1.0));
    return select(2.0, t_in, t_in <= t_out);
}

fn bvh_leaf_hit(leaf: u32, o: vec3f, d: vec3f) -> bool {
    let v = bvh.dims.y + 3u * leaf;
    return hit_triangle(bvh_nodes[v].xyz, bvh_nodes[v + 1u].xyz,
                        bvh_nodes[v + 2u].xyz, o, d);
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, true, 0u, 0u);
    let n = bvh.dims.x;
    if (n == 0u) {
        return tr;
    }
    let d = p1 - p0;
    if (n == 1u) {
        tr.visits = 1u;
        tr.blocked = bvh_leaf_hit(0u, p0, d);
        return tr;
    }
    let inv = 1.0 / select(d, vec3f(1e-30), d == vec3f(0.0));
    var stack: array<u32, 64>;
    var depth = 0u;
    var node = 0u;
    var done = false;
    var overflow = false;
    for (var outer = 0u; outer < bvh.walk.x && !done; outer++) {
        for (var k = 0u; k < LIST_CHUNK; k++) {
            tr.steps++;
            let a_lo = bvh_nodes[4u * node];
            let a_hi = bvh_nodes[4u * node + 1u];
            let b_lo = bvh_nodes[4u * node + 2u];
            let b_hi = bvh_nodes[4u * node + 3u];
            let ra = bvh_ref(a_lo.w);
            let rb = bvh_ref(a_hi.w);
            let ta = bvh_box_entry(a_lo.xyz, a_hi.xyz, p0, inv);
            let tb = bvh_box_entry(b_lo.xyz, b_hi.xyz, p0, inv);
            var go_a = ta <= 1.0;
            var go_b = tb <= 1.0;
            if (go_a && ra >= BVH_LEAF) {
                go_a = false;
                tr.visits++;
                if (bvh_leaf_hit(ra - BVH_LEAF, p0, d)) {
                    tr.blocked = true;
                    done = true;
                    break;
                }
            }
            if (go_b && rb >= BVH_LEAF) {
                go_b = false;
                tr.visits++;
                if (bvh_leaf_hit(rb - BVH_LEAF, p0, d)) {
                    tr.blocked = true;
                    done = true;
                    break;
                }
            }
            if (go_a && go_b) {
                if (depth == BVH_STACK) {
                    overflow = true;
                    done = true;
                    break;
                }
                let a_first = ta <= tb;
                stack[depth] = select(ra, rb, a_first);  // the farther child waits
                depth++;
                node = select(rb, ra, a_first);
            } else if (go_a) {
                node = ra;
            } else if (go_b) {
                node = rb;
            } else if (depth == 0u) {
                done = true;  // nothing left to visit: clear
                break;
            } else {
                depth--;
                node = stack[depth];
            }
        }
    }
    tr.complete = done && !overflow;
    return tr;
}
