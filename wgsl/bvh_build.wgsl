// BVH build (shadows="bvh", passes/structures/bvh.py): a linear BVH over the blocker triangles, built on
// the GPU every frame (Karras 2012, "Maximizing parallelism in the construction of BVHs, octrees,
// and k-d trees"). wgpu_il/reference/bvh.py is the same build in numpy.
//
// Entry points, in this order inside one compute pass (a full build; a refit runs the last
// three only, on the hierarchy of the last full build):
//   morton     one invocation per blocker triangle: its box centre's 30-bit Morton code over the
//              blocker box → keys, the triangle → values (radix_sort.wgsl then sorts them)
//   hierarchy  one invocation per internal node (n − 1): Karras' range and split search over the
//              sorted codes → children, parents
//   clear      one invocation per node: internal boxes emptied; state reset
//   refit      one invocation per leaf: its triangle's vertices → the packed leaf, its box; then
//              up the tree, merging the box into each ancestor with atomicMin/atomicMax
//   pack       one invocation per internal node i: up to 4 nodes below it (its children, the
//              largest inner one opened twice), their padded boxes quantised, and their
//              references → the trace's 4-wide node i (structures/bvh.wgsl, reference/bvh.py
//              pack_wide, wide_slots); the internal boxes' areas → state[2]
//
// Node ids: internal 0 … n − 2 (0 the root), leaf k (sorted position) n − 1 + k.
//
// Why the boxes go up by atomics without a "second child computes the parent" flag: WGSL atomics
// are relaxed, so one invocation's box stores are not ordered before its flag increment as seen
// by another workgroup; the sibling could read a stale box. Instead each box is six atomic u32
// (order-preserving float bits, so atomicMin/Max order floats), each leaf merges its own box into
// its ancestors and stops at the first ancestor where none of the six atomics changed anything.
// That is correct with per-location coherence alone: a node's final minimum (say) was written by
// an invocation whose atomic changed it, and that invocation carries the same value on up.
// The work stays small: leaves that do not extend an ancestor stop there (the record values of
// a random order: ~ln(k) of the k leaves below a node reach it).
#include <layouts>
#include <bindings>
#include "common/blocker_triangles.wgsl"

override WORKGROUP: u32 = 64;
// Ancestors a leaf may walk: a Karras tree over 30-bit codes with 32-bit index tie-breaks is at
// most 63 internal levels deep (each level's common prefix is longer than its parent's).
const MAX_DEPTH: u32 = 64u;
const DEPTH_FULL: u32 = 1u;   // state[1] bit: a leaf walked more than MAX_DEPTH ancestors
const END: u32 = 0xffffffffu;
// trace references (the packed buffer is u32 words: no float bit pattern a driver could flush):
// an internal node's id, a leaf's sorted index with LEAF set, WIDE_EMPTY for an unused slot
const LEAF: u32 = 0x40000000u;
const WIDE_EMPTY: u32 = 0xffffffffu;
const QUANT_MAX: f32 = 255.0;

// Bindings (BvhStructure.build_bindings): bvh (BvhParams, layouts.py), positions, indices,
// blocker_ranges; keys, values (n Morton codes / triangle indices, sorted in place by
// radix_sort.wgsl); children (n − 1, ≥ 1), parents (2n − 1); bounds (per node 8 atomic words:
// min x y z, max x y z as order-preserving bits, 2 unused); packed (u32 words: the 4-wide trace
// node of each internal node, 4 vec4u, then 3 vertices per leaf, float bits); state ([0] most ancestors a leaf walked, [1] overflow
// bits, [2] the tree's looseness in 1/64ths (pack), [3] which build the tree is: walk.z).

// Float bits whose unsigned order is the floats' order (negative floats: all bits flipped).
fn ordered_bits(f: f32) -> u32 {
    let b = bitcast<u32>(f);
    return select(b | 0x80000000u, ~b, (b & 0x80000000u) != 0u);
}

fn from_ordered_bits(b: u32) -> f32 {
    return bitcast<f32>(select(~b, b & 0x7fffffffu, (b & 0x80000000u) != 0u));
}

// 10-bit integer → every third bit
fn expand_bits(v: u32) -> u32 {
    var x = v & 0x3ffu;
    x = (x * 0x00010001u) & 0xff0000ffu;
    x = (x * 0x00000101u) & 0x0f00f00fu;
    x = (x * 0x00000011u) & 0xc30c30c3u;
    x = (x * 0x00000005u) & 0x49249249u;
    return x;
}

@compute @workgroup_size(WORKGROUP)
fn morton(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    if (i >= bvh.dims.z) {
        return;
    }
    let tri = blocker_triangle(i, bvh.walk.y);
    let t = load_triangle(tri);
    // the box centre, not the centroid: min, max and ·½ round the same on every GPU and numpy
    let centre = (min(min(t.a, t.b), t.c) + max(max(t.a, t.b), t.c)) * 0.5;
    let q = vec3u(clamp(floor((centre - bvh.origin.xyz) * bvh.scale.xyz), vec3f(0.0),
                        vec3f(1023.0)));
    keys[i] = (expand_bits(q.x) << 2u) | (expand_bits(q.y) << 1u) | expand_bits(q.z);
    values[i] = tri;
}

// Longest common prefix of sorted leaves i and j; equal codes compare their indices; −1 when j
// is outside 0 … n − 1.
fn delta(i: i32, j: i32) -> i32 {
    if (j < 0 || j >= i32(bvh.dims.x)) {
        return -1;
    }
    let a = keys[i];
    let b = keys[j];
    if (a != b) {
        return i32(countLeadingZeros(a ^ b));
    }
    return 32 + i32(countLeadingZeros(u32(i) ^ u32(j)));
}

@compute @workgroup_size(WORKGROUP)
fn hierarchy(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let index = linear_index(id, groups);
    let n = bvh.dims.x;
    if (index == 0u) {
        parents[0] = END;  // the root (also the lone leaf when n = 1)
    }
    if (index + 1u >= n) {
        return;
    }
    let i = i32(index);
    // direction of the node's range: towards the neighbour sharing the longer prefix
    let d = select(-1, 1, delta(i, i + 1) - delta(i, i - 1) > 0);
    let d_min = delta(i, i - d);
    // upper bound of the range's length by doubling (≤ 2^31: at most 32 iterations)
    var l_max = 2;
    for (var k = 0; k < 31; k++) {
        if (delta(i, i + l_max * d) <= d_min) {
            break;
        }
        l_max *= 2;
    }
    // its exact length by binary search
    var len = 0;
    for (var t = l_max / 2; t >= 1; t /= 2) {
        if (delta(i, i + (len + t) * d) > d_min) {
            len += t;
        }
    }
    let j = i + len * d;
    let d_node = delta(i, j);
    // the split: the last leaf sharing more than d_node bits with leaf i
    var s = 0;
    var t = len;
    for (var k = 0; k < 32; k++) {
        t = (t + 1) / 2;
        if (delta(i, i + (s + t) * d) > d_node) {
            s += t;
        }
        if (t <= 1) {
            break;
        }
    }
    let gamma = i + s * d + min(d, 0);
    let leaves = n - 1u;
    let left = u32(gamma) + select(0u, leaves, min(i, j) == gamma);
    let right = u32(gamma + 1) + select(0u, leaves, max(i, j) == gamma + 1);
    children[index] = vec2u(left, right);
    parents[left] = index;
    parents[right] = index;
}

@compute @workgroup_size(WORKGROUP)
fn clear(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    if (i == 0u) {
        for (var k = 0u; k < 4u; k++) {
            atomicStore(&state[k], 0u);
        }
    }
    if (i + 1u >= bvh.dims.x) {
        return;  // internal nodes only: leaves are stored whole by refit
    }
    for (var k = 0u; k < 3u; k++) {
        atomicStore(&bounds[8u * i + k], 0xffffffffu);  // empty: min = +∞ …
        atomicStore(&bounds[8u * i + 3u + k], 0u);      // … max = −∞
    }
}

@compute @workgroup_size(WORKGROUP)
fn refit(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let k = linear_index(id, groups);
    let n = bvh.dims.x;
    if (k >= n) {
        return;
    }
    let t = load_triangle(values[k]);
    let base = bvh.dims.y + 3u * k;
    packed[base] = bitcast<vec4u>(vec4f(t.a, 0.0));
    packed[base + 1u] = bitcast<vec4u>(vec4f(t.b, 0.0));
    packed[base + 2u] = bitcast<vec4u>(vec4f(t.c, 0.0));
    let lo = min(min(t.a, t.b), t.c);
    let hi = max(max(t.a, t.b), t.c);
    let lo_bits = vec3u(ordered_bits(lo.x), ordered_bits(lo.y), ordered_bits(lo.z));
    let hi_bits = vec3u(ordered_bits(hi.x), ordered_bits(hi.y), ordered_bits(hi.z));
    let leaf = n - 1u + k;
    for (var c = 0u; c < 3u; c++) {
        atomicStore(&bounds[8u * leaf + c], lo_bits[c]);
        atomicStore(&bounds[8u * leaf + 3u + c], hi_bits[c]);
    }
    var node = parents[leaf];
    var walked = 0u;
    for (; walked < MAX_DEPTH; walked++) {
        if (node == END) {
            break;
        }
        var changed = false;
        for (var c = 0u; c < 3u; c++) {
            changed = (atomicMin(&bounds[8u * node + c], lo_bits[c]) > lo_bits[c]) || changed;
            changed = (atomicMax(&bounds[8u * node + 3u + c], hi_bits[c]) < hi_bits[c]) || changed;
        }
        if (!changed) {
            break;  // the ancestor holds this box already: whoever put it there goes on up
        }
        node = parents[node];
    }
    atomicMax(&state[0], walked);
    if (walked == MAX_DEPTH && node != END) {
        atomicOr(&state[1], DEPTH_FULL);
    }
}

fn node_box(node: u32) -> array<vec3f, 2> {
    var b: array<vec3f, 2>;
    for (var c = 0u; c < 3u; c++) {
        b[0][c] = from_ordered_bits(atomicLoad(&bounds[8u * node + c]));
        b[1][c] = from_ordered_bits(atomicLoad(&bounds[8u * node + 3u + c]));
    }
    // Padded outwards: the box test must never reject a segment the triangle test accepts
    // (both round; edges are inclusive). scale.w is 1e-5 of the blocker box (passes/structures/bvh.py).
    let pad = vec3f(bvh.scale.w) + 1e-6 * max(abs(b[0]), abs(b[1]));
    b[0] -= pad;
    b[1] += pad;
    return b;
}

fn trace_ref(node: u32) -> u32 {
    let leaves = bvh.dims.x - 1u;
    return select(node, LEAF | (node - leaves), node >= leaves);
}

// 2^(k − 127) for biased exponents k in 1 … 254
fn pow2_biased(k: vec3i) -> vec3f {
    return bitcast<vec3f>(vec3u(k) << vec3u(23u));
}

fn exponent_bits(x: vec3f) -> vec3i {
    return vec3i((bitcast<vec3u>(x) >> vec3u(23u)) & vec3u(0xffu));
}

// The per-axis scale exponents of a 4-wide node over [lo, hi] (reference/bvh.py wide_exponents):
// the smallest power of two s whose 255 steps from lo rounded down to a multiple of s reach hi,
// and at least twice the f32 spacing of the node's largest coordinate, so that origin + q·s is
// exact in f32 (a multiple of s below 2^24·s): the trace's dequantised box is then exactly the
// conservative one chosen here, with no rounding to fix up.
fn wide_exponents(lo: vec3f, hi: vec3f) -> vec3i {
    let x = (hi - lo) * (1.0 / QUANT_MAX);
    let round_up = select(vec3i(0), vec3i(1), (bitcast<vec3u>(x) & vec3u(0x7fffffu)) != vec3u(0u));
    var k = max(max(exponent_bits(x) + round_up, exponent_bits(max(abs(lo), abs(hi))) - 22),
                vec3i(1));
    for (var r = 0; r < 3; r++) {  // floor and ceil may add a step at each end
        let inv = pow2_biased(254 - k);
        let span = ceil(hi * inv) - floor(lo * inv);
        k = min(select(k, k + 1, span > vec3f(QUANT_MAX)), vec3i(253));
    }
    return k;
}

// x + y + z extent of a node's exact box (no product: no fused multiply-add to round it
// differently from numpy's)
fn box_size(node: u32) -> f32 {
    var e: vec3f;
    for (var c = 0u; c < 3u; c++) {
        e[c] = from_ordered_bits(atomicLoad(&bounds[8u * node + 3u + c]))
               - from_ordered_bits(atomicLoad(&bounds[8u * node + c]));
    }
    return (e.x + e.y) + e.z;
}

fn quantised_bytes(q: array<vec3f, 4>, axis: u32) -> u32 {
    return u32(q[0][axis]) | (u32(q[1][axis]) << 8u) | (u32(q[2][axis]) << 16u)
           | (u32(q[3][axis]) << 24u);
}

// Internal node i's 4-wide trace node. Its slots: i's two children, then twice the inner slot
// of the largest box (x + y + z extent) opened into its children (the left in its place, the
// right at the end): a local greedy collapse, no pass of its own, since every internal node has
// its entry and the trace fetches only those its slots name. Against i's grandchildren (a leaf
// child standing for itself) it cut the steps per segment 22.7 → 21.5 on atrium@100k and
// 6.4 → 5.5 on cornell (lavapipe 320×256, K = 15): it fills a leaf child's node and opens the
// larger side first. Slots beyond them (both sides down to leaves) empty: WIDE_EMPTY, box =
// the whole node.
fn pack_wide(i: u32) {
    let n = bvh.dims.x;
    let c = children[i];
    var slots = array<u32, 4>(c.x, c.y, WIDE_EMPTY, WIDE_EMPTY);
    var count = 2u;
    for (var r = 0u; r < 2u; r++) {
        var best = 4u;
        var best_size = -1.0;
        for (var k = 0u; k < count; k++) {
            if (slots[k] + 1u < n) {
                let size = box_size(slots[k]);
                if (size > best_size) {
                    best = k;
                    best_size = size;
                }
            }
        }
        if (best == 4u) {
            break;
        }
        let g = children[slots[best]];
        slots[best] = g.x;
        slots[count] = g.y;
        count += 1u;
    }
    var lo: array<vec3f, 4>;
    var hi: array<vec3f, 4>;
    let first = node_box(slots[0]);
    var node_lo = first[0];
    var node_hi = first[1];
    for (var k = 0u; k < count; k++) {
        let b = node_box(slots[k]);
        lo[k] = b[0];
        hi[k] = b[1];
        node_lo = min(node_lo, b[0]);
        node_hi = max(node_hi, b[1]);
    }
    let e = wide_exponents(node_lo, node_hi);
    let inv = pow2_biased(254 - e);
    let base = floor(node_lo * inv);
    var q_lo: array<vec3f, 4>;
    var q_hi: array<vec3f, 4>;
    var refs = vec4u(WIDE_EMPTY);
    for (var k = 0u; k < 4u; k++) {
        if (k < count) {
            // conservative: the lower bound down, the upper bound up (origin + q·s is exact)
            q_lo[k] = clamp(floor(lo[k] * inv) - base, vec3f(0.0), vec3f(QUANT_MAX));
            q_hi[k] = clamp(ceil(hi[k] * inv) - base, vec3f(0.0), vec3f(QUANT_MAX));
            refs[k] = trace_ref(slots[k]);
        } else {
            q_lo[k] = vec3f(0.0);
            q_hi[k] = vec3f(QUANT_MAX);
        }
    }
    let origin = base * pow2_biased(e);
    let ev = vec3u(e);
    packed[4u * i] = vec4u(bitcast<vec3u>(origin), ev.x | (ev.y << 8u) | (ev.z << 16u));
    packed[4u * i + 1u] = refs;
    packed[4u * i + 2u] = vec4u(quantised_bytes(q_lo, 0u), quantised_bytes(q_lo, 1u),
                                quantised_bytes(q_lo, 2u), quantised_bytes(q_hi, 0u));
    packed[4u * i + 3u] = vec4u(quantised_bytes(q_hi, 1u), quantised_bytes(q_hi, 2u), 0u, 0u);
}

// The tree's looseness (reference/bvh.py tree_area): each internal node's box area over the
// root's, in 1/65536ths (≤ 2^22 per workgroup of 64), summed in the workgroup, then added to
// state[2] in AREA_UNIT-ths (64: (n − 1)·64 fits a u32 up to 67M triangles).
const AREA_NODE_UNIT: f32 = 65536.0;
const AREA_SHIFT: u32 = 10u;  // 65536 / 2^10 = AREA_UNIT = 64 per root area
var<workgroup> workgroup_area: atomic<u32>;

fn box_area(node: u32) -> f32 {
    var e: vec3f;
    for (var c = 0u; c < 3u; c++) {
        e[c] = max(from_ordered_bits(atomicLoad(&bounds[8u * node + 3u + c]))
                   - from_ordered_bits(atomicLoad(&bounds[8u * node + c])), 0.0);
    }
    return 2.0 * (e.x * e.y + e.y * e.z + e.z * e.x);
}

@compute @workgroup_size(WORKGROUP)
fn pack(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u,
        @builtin(local_invocation_index) local: u32) {
    // zeroed here: lavapipe carries workgroup memory over from the previous workgroup (its
    // implicit zero-initialisation did not: the sum came out 17× too large over 32 workgroups)
    if (local == 0u) {
        atomicStore(&workgroup_area, 0u);
    }
    workgroupBarrier();
    let i = linear_index(id, groups);
    if (i == 0u) {
        atomicStore(&state[3], bvh.walk.z);  // which build this tree is (BvhStructure.check)
    }
    if (i + 1u < bvh.dims.x) {
        pack_wide(i);
        let root = box_area(0u);
        let share = select(0.0, clamp(box_area(i) / root, 0.0, 1.0), root > 0.0);
        atomicAdd(&workgroup_area, u32(share * AREA_NODE_UNIT + 0.5));
    }
    workgroupBarrier();
    if (local == 0u) {
        let sum = atomicLoad(&workgroup_area);
        atomicAdd(&state[2], (sum + (1u << (AREA_SHIFT - 1u))) >> AREA_SHIFT);
    }
}
