// What the grid, light-map and occupancy builds share (passes/structures/base.py,
// StructureBuild): the `clear` stage, the state block, and the big-triangle queue that
// insert_big drains one row per invocation through an indirect dispatch.
//
// The including shader defines `fn clear_item(i: u32)` (empty list head or flag word i, nothing
// past its last) and declares the override WORKGROUP and these bindings:
//   state: array<atomic<u32>, 4>  [0] nodes or cells counted, [1] overflow bits,
//                                 [2] big triangles queued, [3] most rows of a queued triangle
//   big: array<u32>               the queue
//   big_args: array<u32, 4>       insert_big's indirect dispatch (group 1)
#include "common/blocker_triangles.wgsl"

fn reset_state() {
    atomicStore(&state[0], 0u);
    atomicStore(&state[1], 0u);
    atomicStore(&state[2], 0u);
    atomicStore(&state[3], 0u);
}

// Stage 1, one invocation per list head or flag word: empty it; the first also resets the state.
@compute @workgroup_size(WORKGROUP)
fn clear(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    clear_item(i);
    if (i == 0u) {
        reset_state();
    }
}

// Queue triangle `tri`, `rows` rows of cells or texels, for insert_big; past the queue's
// `capacity` slots the overflow bit tells the host (PoolOverflowError).
fn queue_big(tri: u32, rows: u32, capacity: u32) {
    let slot = atomicAdd(&state[2], 1u);
    if (slot < capacity) {
        big[slot] = tri;
        atomicMax(&state[3], rows);
    } else {
        atomicOr(&state[1], BIG_FULL);
    }
}

// prepare_big's work: one invocation per row of the queued triangle with the most rows, one
// workgroup row per queued triangle (at most `capacity`).
fn write_big_args(capacity: u32) {
    big_args[0] = (atomicLoad(&state[3]) + WORKGROUP - 1u) / WORKGROUP;
    big_args[1] = min(atomicLoad(&state[2]), capacity);
    big_args[2] = 1u;
}
