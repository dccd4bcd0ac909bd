// Shadow structure "bvh": segment visibility through the linear BVH of bvh_build.wgsl
// (passes/structures/bvh.py): depth-first any-hit traversal of 4-wide nodes with quantised
// child boxes, the first hit ends it. Same triangle test (hit_triangle: Möller–Trumbore,
// t ∈ (EPS_T, 1 − EPS_T)), Trace struct and `complete` convention as the other structures.
//
// Why 4-wide: the binary walk (one 64-byte node, both child boxes, per step, Aila & Laine 2009)
// fetched ~43 nodes per segment on atrium@100k and traced 0.83 G segments/s on the H100:
// bound by the node fetches. Node i here holds up to 4 nodes below binary node i (its children,
// the largest inner one opened twice: bvh_build.wgsl pack_wide) in the same 64 bytes
// (CWBVH-style 8-bit boxes, Ylitie et al. 2017), so a step descends about two binary levels for
// one cache line: 42.8 → 21.5 steps per segment on atrium@100k (docs/SHADOW_STRUCTURES.md).
//
// Bindings (BvhStructure.trace_bindings):
//   bvh: BvhParams — dims.x leaves n, dims.y first packed leaf (vec4u index), walk.x outer
//                    iterations (⌈n / LIST_CHUNK⌉ + 1)
//   bvh_nodes: array<vec4u> — the build's packed buffer: per internal node i, at 4i, its 4-wide
//                    node: (origin xyz f32 bits, scale exponents x | y << 8 | z << 16),
//                    (4 slot refs), (lo x, lo y, lo z, hi x), (hi y, hi z, 0, 0) with slot c's
//                    8-bit bound in byte c of each bound word; a slot's box is origin + q·2^(e−127)
//                    (exact in f32, rounded outwards by the pack). A ref is a node id, LEAF | leaf,
//                    or WIDE_EMPTY (never entered: its box is the whole node, the ref alone turns
//                    it away). Then 3 vertices per leaf (sorted order, f32 bits) at dims.y + 3k.
//                    reference/bvh.py pack_wide and trace are the same in numpy.
//
// Bounded loops: each 4-wide node is fetched at most once per segment, so n − 1 steps always
// reach an exit; the walk is nested (walk.x × LIST_CHUNK) because lavapipe stops an
// invocation's loops after 65,535 iterations in total, and `complete` reports whether it
// reached one. The 4 slots, the sort and the pushes are written out, not looped: a loop there
// would spend that budget too, and one cut short mid-node could end the walk as "clear".
#include "common/trace_core.wgsl"

const BVH_LEAF: u32 = 0x40000000u;
const BVH_EMPTY: u32 = 0xffffffffu;
// A Karras tree over 30-bit codes is ≤ 63 levels deep, so the walk fetches nodes of ≤ 32 depths
// and each leaves at most 3 slots waiting: 96 never fills. A full stack would still end the walk
// as incomplete rather than drop a subtree.
const BVH_STACK: u32 = 96u;

fn bvh_leaf_hit(leaf: u32, o: vec3f, d: vec3f) -> bool {
    let v = bvh.dims.y + 3u * leaf;
    return hit_triangle(bitcast<vec3f>(bvh_nodes[v].xyz), bitcast<vec3f>(bvh_nodes[v + 1u].xyz),
                        bitcast<vec3f>(bvh_nodes[v + 2u].xyz), o, d);
}

// the 4 slots' 8-bit bounds of one bound word, slot c in lane c (converted from i32: lavapipe's
// x86 target has no unsigned-to-float instruction and emulates it)
fn bvh_bytes(word: u32) -> vec4f {
    return vec4f(vec4i((vec4u(word) >> vec4u(0u, 8u, 16u, 24u)) & vec4u(0xffu)));
}

// One leaf slot: tested when its box was entered (a hit inner slot or an empty one: no test)
fn bvh_leaf_slot(entered: bool, r: u32, o: vec3f, d: vec3f) -> vec2u {
    if (!entered || r == BVH_EMPTY || r < BVH_LEAF) {
        return vec2u(0u);
    }
    return vec2u(u32(bvh_leaf_hit(r - BVH_LEAF, o, d)), 1u);
}

struct BvhPair {
    t: f32,
    r: u32,
}

// the nearer of two (t, ref) first; equal t keep their order (reference/bvh.py trace: the same)
fn bvh_order(a: ptr<function, BvhPair>, b: ptr<function, BvhPair>) {
    if ((*b).t < (*a).t) {
        let keep = *a;
        *a = *b;
        *b = keep;
    }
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
    var stack: array<u32, 96>;
    var depth = 0u;
    var node = 0u;
    var done = false;
    var overflow = false;
    for (var outer = 0u; outer < bvh.walk.x && !done; outer++) {
        for (var k = 0u; k < LIST_CHUNK; k++) {
            tr.steps++;
            let head = bvh_nodes[4u * node];
            let refs = bvh_nodes[4u * node + 1u];
            let q0 = bvh_nodes[4u * node + 2u];
            let q1 = bvh_nodes[4u * node + 3u];
            // The 4 slot boxes at once (lane c = slot c), the segment taken into the node's frame
            // as CWBVH does: t = q · (scale / d) + (origin − p0) / d per bound, one multiply-add
            // (the scale is a power of two: scale · inv is exact). The binary walk's box test
            // took 3 more operations per bound, and lavapipe is bound by them: with them these
            // 4-box steps traced atrium@100k slower than the binary ones (1,510 against 1,203 ms
            // wall), without them 0.77× its CPU time (benchmarks/results/bvh-wide-lavapipe-*).
            // The near plane per axis is the lower bound where d > 0, else the upper (inv is
            // never 0): the same t as min/max of both (rounding is monotone), fewer operations.
            let e = (vec3u(head.w) >> vec3u(0u, 8u, 16u)) & vec3u(0xffu);
            let step = bitcast<vec3f>(e << vec3u(23u)) * inv;
            let base = (bitcast<vec3f>(head.xyz) - p0) * inv;
            let lo = q0.xyz;
            let hi = vec3u(q0.w, q1.x, q1.y);
            let flip = inv < vec3f(0.0);
            let near = select(lo, hi, flip);
            let far = select(hi, lo, flip);
            let t_in = max(max(bvh_bytes(near.x) * step.x + base.x,
                               bvh_bytes(near.y) * step.y + base.y),
                           max(bvh_bytes(near.z) * step.z + base.z, vec4f(0.0)));
            let t_out = min(min(bvh_bytes(far.x) * step.x + base.x,
                                bvh_bytes(far.y) * step.y + base.y),
                            min(bvh_bytes(far.z) * step.z + base.z, vec4f(1.0)));
            let entered = t_in <= t_out;
            let l0 = bvh_leaf_slot(entered.x, refs.x, p0, d);
            let l1 = bvh_leaf_slot(entered.y, refs.y, p0, d);
            let l2 = bvh_leaf_slot(entered.z, refs.z, p0, d);
            let l3 = bvh_leaf_slot(entered.w, refs.w, p0, d);
            let leaf = l0 + l1 + l2 + l3;
            tr.visits += leaf.y;
            if (leaf.x != 0u) {
                tr.blocked = true;
                done = true;
                break;
            }
            // the hit inner slots by entry t (5 compare-swaps sort 4), the nearest next
            let inner = entered & (refs < vec4u(BVH_LEAF));  // (WIDE_EMPTY ≥ LEAF: not inner)
            let t = select(vec4f(2.0), t_in, inner);
            var a = BvhPair(t.x, refs.x);
            var b = BvhPair(t.y, refs.y);
            var c = BvhPair(t.z, refs.z);
            var f = BvhPair(t.w, refs.w);
            bvh_order(&a, &b);
            bvh_order(&c, &f);
            bvh_order(&a, &c);
            bvh_order(&b, &f);
            bvh_order(&b, &c);
            let hits = u32(a.t <= 1.0) + u32(b.t <= 1.0) + u32(c.t <= 1.0) + u32(f.t <= 1.0);
            if (hits == 0u) {
                if (depth == 0u) {
                    done = true;  // nothing left to visit: clear
                    break;
                }
                depth--;
                node = stack[depth];
                continue;
            }
            if (depth + hits - 1u > BVH_STACK) {
                overflow = true;
                done = true;
                break;
            }
            // the others wait, the farthest deepest
            if (hits > 3u) {
                stack[depth] = f.r;
            }
            if (hits > 2u) {
                stack[depth + hits - 3u] = c.r;
            }
            if (hits > 1u) {
                stack[depth + hits - 2u] = b.r;
            }
            depth += hits - 1u;
            node = a.r;
        }
    }
    tr.complete = done && !overflow;
    return tr;
}
