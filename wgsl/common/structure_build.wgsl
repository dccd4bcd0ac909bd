// What the grid, light-map and occupancy builds share (passes/grid.py, StructureBuild): the
// state block, the linear index of a 2D-dispatched 1D problem, and the big-triangle queue that
// insert_big drains one row per invocation through an indirect dispatch.
//
// The including shader declares the override WORKGROUP and these bindings:
//   state: array<atomic<u32>, 4>  [0] nodes or cells counted, [1] overflow bits,
//                                 [2] big triangles queued, [3] most rows of a queued triangle
//   big: array<u32>               the queue
//   big_args: array<u32, 4>       insert_big's indirect dispatch (group 1)


// Linear invocation index of a 1D problem dispatched as a 2D grid of workgroups (beyond 65,535
// workgroups in x the host spreads the dispatch over y).
fn linear_index(id: vec3u, groups: vec3u) -> u32 {
    return id.x + id.y * groups.x * WORKGROUP;
}

fn reset_state() {
    atomicStore(&state[0], 0u);
    atomicStore(&state[1], 0u);
    atomicStore(&state[2], 0u);
    atomicStore(&state[3], 0u);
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
