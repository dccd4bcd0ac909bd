// BVH build (shadows="bvh", passes/structures/bvh.py): a linear BVH over the blocker triangles, built on
// the GPU every frame (Karras 2012, "Maximizing parallelism in the construction of BVHs, octrees,
// and k-d trees"). wgpu_il/reference/bvh.py is the same build in numpy.
//
// Entry points of the atomic box pass (WGPU_IL_ATOMIC_REFIT=1), in this order inside one compute
// pass (a full build; a refit runs the last three only, on the hierarchy of the last full
// build); the default level box pass replaces clear and refit's walk (below):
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
// The boxes, level by level (the default; BvhStructure, passes/structures/bvh.py): WGSL atomics
// are relaxed and there is no global memory fence, so the classic "second child to arrive
// computes the parent" refit is not correct here: one invocation's box stores are not ordered
// before its flag increment as seen by another workgroup, and the sibling could read a stale box.
// What is ordered is one dispatch before the next in the same compute pass (each dispatch's
// storage writes are visible to the later ones). So the full build also sorts the internal nodes
// by height (a node with two leaf children is 1, a parent 1 + the larger of its children's), and
// the box pass is one dispatch for the leaves and then one per height, bottom-up, each node the
// union of its two children's boxes by plain loads and stores (atomicLoad / atomicStore, no
// read-modify-write: `bounds` stays atomic for the A/B pass and pack): every child is lower,
// so its box was stored by an earlier dispatch. Height, not depth from the root: a node's height
// is the longest path below it, so its children's are lower whatever the tree's shape; the
// depths would need a walk down from the root, the heights go up with the build's leaves.
//   heights_up    one invocation per leaf, up the tree: each internal node's word of `heights`
//                 gets its children's heights + 1, one byte lane per child, by one atomicOr each;
//                 the second to arrive (the other lane already set in what its atomicOr returned)
//                 knows both and goes on up with the node's height, the first stops. All that
//                 passes between invocations is in that one word, which per-location coherence
//                 orders (a box is six words: it cannot go up this way). 2 atomics per node.
//   level_count   one invocation per internal node: its height h → a rank among the nodes of
//                 height h (a histogram in workgroup memory, then one global atomicAdd per height
//                 present in the workgroup: the global counters of the low heights would contend)
//   level_scan    one workgroup: the heights' counts → their starts in level_nodes, each level's
//                 indirect dispatch (level_args), the tree's height and overflow bit (level_info)
//   level_scatter one invocation per internal node → level_nodes[start of its height + rank]
//   refit         (REFIT_ATOMIC = 0) the leaves' boxes only; the tree's height → state[0]
//   refit_level   one dispatch per height 1 … (at most MAX_DEPTH), one invocation per node of
//                 that height (level_info bound at its level's 256-byte slice): its box = the
//                 union of its children's (min / max of the order-preserving bits: the same u32
//                 the atomics leave, so the packed nodes are bit-identical to theirs)
//   refit_tail    one workgroup: the levels from a given one on (the host's choice: those above
//                 the last build's lowest level of ≤ TAIL_GROUP nodes from which all are), a
//                 storageBarrier between levels: the tree's narrow top without a dispatch each
// A refit reruns refit, refit_level, refit_tail and pack on the kept level lists. With REFIT_ATOMIC = 1
// (WGPU_IL_ATOMIC_REFIT=1, for the A/B) the boxes go up by atomics as before: clear, then each
// leaf merges its box into its ancestors with atomicMin/atomicMax on the six words and stops at
// the first ancestor where none changed anything. That is correct with per-location coherence
// alone (a node's final minimum was written by an invocation whose atomic changed it, and that
// invocation carries the same value on up), but atomic-bound: on the H100 at 1M triangles the
// full build took 1.31 ms and the refit (clear, refit, pack) 0.64 ms.
// Estimate, not measured (H100, atrium@1M, 1.03M triangles; the dispatch cost is assumed, not
// measured here): atrium@100k's tree is 25 levels high, 48% of its nodes at height 1, each level
// ~0.55× the one below, 11 levels of > 256 nodes (lavapipe read-back; the levels are the
// tree's, whatever the device); at 1M say ~29 levels, ~15 of them dispatched and the tail's
// ~14 at ~1 µs each (three dependent loads a level). A refit: ~17 dispatches (refit, ~15 levels,
// the tail, pack) × ~2-3 µs (launch + the barrier between dependent dispatches) ≈ 0.04-0.05 ms;
// bytes: ~130 per leaf (indices, vertices, the packed leaf, its 32-byte box) and ~130 per
// internal node in 32-byte sectors (its list entry, children, two child boxes, its box) ≈
// 270 MB at ~2.5 TB/s ≈ 0.11 ms; with pack (~0.05-0.08 ms: 64 bytes written, the child boxes
// read) ≈ 0.2-0.25 ms, against the atomic walk's ~0.5 ms of the measured 0.64 ms. A full build
// adds to the morton / sort / hierarchy ~0.75 ms (1.31 ms less the atomic clear, walk and pack):
// heights_up (2M uncontended atomicOr, ~2 parent steps per leaf), level_count, level_scan,
// level_scatter (~30 MB, 4 dispatches) ≈ 0.05-0.08 ms, and the same box pass: ≈ 1.0-1.1 ms,
// at the 1 ms target rather than under it: the rest is the sort and the codes. The sort is now
// 6 passes of 5 bits over the 30-bit codes, 18 dispatches, and its scan one workgroup per digit
// (8 × 4 bits, 24 dispatches, one scan workgroup, before; lavapipe: the sort 0.73× the CPU time
// at 1M keys, the build 0.82× at atrium@1M, benchmarks/results/radix-sort-lavapipe-2026-12-17.md;
// not yet measured on the H100).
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

// Bindings (BvhStructure.build_bindings): bvh (BvhParams, gpu/layouts.py), positions, indices,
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
    atomicStore(&heights[index], 0u);  // heights_up's two lanes (the level box pass)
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
    if (REFIT_ATOMIC == 0u) {
        if (k == 0u) {  // the state block (clear's, in the atomic pass): the tree's height etc.
            atomicStore(&state[0], atomicLoad(&level_info[LEVEL_META]));
            atomicStore(&state[1], atomicLoad(&level_info[LEVEL_META + 1u]));
            atomicStore(&state[2], 0u);
            atomicStore(&state[3], 0u);
        }
        return;  // the internal boxes: refit_level, one dispatch per height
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

// --- the level lists (full build, level box pass; see the header) ------------------------------

// 1: the atomic box pass (clear + refit's walk up); 0: the level-synchronous one (see above)
override REFIT_ATOMIC: u32 = 0u;
// level_info (atomic u32): per height h = 1 … LEVELS the words [LEVEL_STRIDE·(h − 1)]: start in
// level_nodes, [+ 1]: count; then LEVEL_META: the tree's height, + 1: overflow bits, + 2: the
// GPU's workgroups per dimension (written by the host). 256-byte slices: the largest storage
// offset alignment WebGPU allows, so each level's slice can be bound alone (refit_level).
// heights (atomic u32, n − 1): heights_up's two lanes per node, then level_count's
// rank << 7 | height. level_nodes (n − 1): the internal nodes by height. level_args: 3 u32 per
// height, its dispatch_workgroups_indirect.
const LEVELS: u32 = 64u;
const LEVEL_STRIDE: u32 = 64u;
const LEVEL_META: u32 = 4096u;  // LEVELS · LEVEL_STRIDE
const TAIL_GROUP: u32 = 256u;   // refit_tail's invocations: the widest level it takes
const TAIL_SHIFT: u32 = 8u;     // state[1] (and LEVEL_META + 1): the tail's first level << 8

@compute @workgroup_size(WORKGROUP)
fn heights_up(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let k = linear_index(id, groups);
    let n = bvh.dims.x;
    if (k < LEVELS) {
        atomicStore(&level_info[LEVEL_STRIDE * k + 1u], 0u);  // counted by level_count, later
    }
    if (k >= n) {
        return;
    }
    var child = n - 1u + k;
    var node = parents[child];
    var h = 0u;  // the child's height
    for (var s = 0u; s <= MAX_DEPTH; s++) {
        // h = MAX_DEPTH: the parent would be higher than the levels hold; it stays half done,
        // and so does the root (level_scan: the overflow bit)
        if (node == END || h >= MAX_DEPTH) {
            break;
        }
        let side = select(0u, 8u, children[node].y == child);
        let old = atomicOr(&heights[node], (h + 1u) << side);
        let other = (old >> (8u - side)) & 0xffu;
        if (other == 0u) {
            break;  // the sibling is not done yet: its invocation goes on from here
        }
        h = max(h + 1u, other);  // 1 + max(h, the sibling's height)
        child = node;
        node = parents[node];
    }
}

var<workgroup> level_hist: array<atomic<u32>, LEVELS>;
var<workgroup> level_base: array<u32, LEVELS>;

@compute @workgroup_size(WORKGROUP)
fn level_count(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u,
               @builtin(local_invocation_index) local: u32) {
    for (var t = local; t < LEVELS; t += WORKGROUP) {
        atomicStore(&level_hist[t], 0u);  // (lavapipe keeps workgroup memory between groups)
    }
    workgroupBarrier();
    let i = linear_index(id, groups);
    let inner = i + 1u < bvh.dims.x;
    var h = 0u;
    var rank = 0u;
    if (inner) {
        let w = atomicLoad(&heights[i]);
        let a = w & 0xffu;
        let b = (w >> 8u) & 0xffu;
        if (a != 0u && b != 0u) {  // both children done (not so above a height past MAX_DEPTH)
            h = max(a, b);
            rank = atomicAdd(&level_hist[h - 1u], 1u);
        }
    }
    workgroupBarrier();
    for (var t = local; t < LEVELS; t += WORKGROUP) {
        let c = atomicLoad(&level_hist[t]);
        if (c != 0u) {
            level_base[t] = atomicAdd(&level_info[LEVEL_STRIDE * t + 1u], c);
        }
    }
    workgroupBarrier();
    if (inner) {
        let r = level_base[max(h, 1u) - 1u] + rank;
        atomicStore(&heights[i], select(0u, (r << 7u) | h, h != 0u));
    }
}

var<workgroup> level_start: array<u32, LEVELS>;
var<workgroup> level_width: array<u32, LEVELS>;

// One workgroup, an invocation per level (the counts' loads and the starts' and arguments'
// stores in parallel; only the 64-entry prefix sum is one invocation's, in workgroup memory)
@compute @workgroup_size(LEVELS)
fn level_scan(@builtin(local_invocation_index) t: u32) {
    let count = atomicLoad(&level_info[LEVEL_STRIDE * t + 1u]);
    level_width[t] = count;
    workgroupBarrier();
    if (t == 0u) {
        var start = 0u;
        var tail = LEVELS;  // the lowest level from which on every level has ≤ TAIL_GROUP nodes
        var narrow = true;
        for (var k = 0u; k < LEVELS; k++) {
            level_start[k] = start;
            start += level_width[k];
        }
        for (var k = LEVELS; k > 0u; k--) {
            narrow = narrow && level_width[k - 1u] <= TAIL_GROUP;
            tail = select(tail, k - 1u, narrow);
        }
        // the root's height (level_count left 0 for a half-done node: a leaf deeper than
        // MAX_DEPTH); the tail's first level in state[1] bits 8-15: the host dispatches the
        // levels below it one by one, refit_tail the rest
        let several = bvh.dims.x > 1u;
        let root = select(0u, atomicLoad(&heights[0]) & 0x7fu, several);
        atomicStore(&level_info[LEVEL_META], root);
        atomicStore(&level_info[LEVEL_META + 1u],
                    select(0u, DEPTH_FULL, several && root == 0u) | (tail << TAIL_SHIFT));
    }
    workgroupBarrier();
    atomicStore(&level_info[LEVEL_STRIDE * t], level_start[t]);
    let g = (count + WORKGROUP - 1u) / WORKGROUP;
    let x = min(g, atomicLoad(&level_info[LEVEL_META + 2u]));  // past the per-dimension limit: y
    level_args[3u * t] = x;
    level_args[3u * t + 1u] = select(0u, (g + x - 1u) / max(x, 1u), x > 0u);
    level_args[3u * t + 2u] = 1u;
}

@compute @workgroup_size(WORKGROUP)
fn level_scatter(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    if (i + 1u >= bvh.dims.x) {
        return;
    }
    let w = atomicLoad(&heights[i]);
    let h = w & 0x7fu;
    if (h != 0u) {
        level_nodes[atomicLoad(&level_info[LEVEL_STRIDE * (h - 1u)]) + (w >> 7u)] = i;
    }
}

// Node `node`'s box: the union of its children's (stored by an earlier dispatch, or before the
// tail's last storageBarrier)
fn merge_children(node: u32) {
    let c = children[node];
    for (var a = 0u; a < 3u; a++) {
        atomicStore(&bounds[8u * node + a], min(atomicLoad(&bounds[8u * c.x + a]),
                                                atomicLoad(&bounds[8u * c.y + a])));
        atomicStore(&bounds[8u * node + 3u + a], max(atomicLoad(&bounds[8u * c.x + 3u + a]),
                                                     atomicLoad(&bounds[8u * c.y + 3u + a])));
    }
}

// One height's nodes: level_info is bound at that level's slice ([0] start, [1] count), read
// from storage (a bound that is a uniform alone would have lavapipe (Mesa 22.3) inline it into
// a fresh pipeline copy at every dispatch and never free it).
@compute @workgroup_size(WORKGROUP)
fn refit_level(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    if (i >= atomicLoad(&level_info[1])) {
        return;
    }
    merge_children(level_nodes[atomicLoad(&level_info[0]) + i]);
}

// The levels from the one whose slice level_info is bound at to the last (LEVELS), in one
// workgroup, a storageBarrier between levels (it orders storage within a workgroup): the top of
// the tree, where a level holds a few nodes, without a dispatch each (~2-3 µs on a GPU, launch
// and the barrier between dependent dispatches; here ~1 µs a level: three dependent loads). The
// bound is the binding's length (uniform: the barriers stay in uniform control flow); levels
// past the root's are empty.
@compute @workgroup_size(TAIL_GROUP)
fn refit_tail(@builtin(local_invocation_index) local: u32) {
    let levels = arrayLength(&level_info) / LEVEL_STRIDE - 1u;
    for (var t = 0u; t < levels; t++) {
        let start = atomicLoad(&level_info[LEVEL_STRIDE * t]);
        let count = atomicLoad(&level_info[LEVEL_STRIDE * t + 1u]);
        for (var i = local; i < count; i += TAIL_GROUP) {
            merge_children(level_nodes[start + i]);
        }
        storageBarrier();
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
