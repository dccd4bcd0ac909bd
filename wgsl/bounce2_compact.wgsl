// The second bounce's VPL list (docs/PIPELINE.md "A second bounce"): the slots of the 2·GRID ×
// GRID secondary VPL map (bounce2_vpls.wgsl) that hold a VPL (position.w ≠ 0), packed into a
// dense list (common/bounce2_list.wgsl: the list textures and the count) so that the gather
// visits only them. About half of the slots are empty (a tile whose pixels face one way has no
// group B; sky tiles have neither): 978 VPLs of 2048 slots on the Cornell box at 640×512, G = 32.
//
// A stable compaction: one workgroup of LANES lanes, lane l owning the slots
// [l·per_lane, (l+1)·per_lane) in row-major order of the map; each lane counts its VPLs, a
// workgroup prefix sum gives every lane its first index, and each lane writes its VPLs in its
// slot order. The list is therefore the map's VPLs in row-major slot order whatever the
// scheduling, the order the gather used to walk the map: its sums add the same terms in the same
// order as before (bit-identical E2), and the image is bit-identical run to run. (An atomic
// append in the build would order the list by which tile finished first, and a float sum in a
// different order differs in its last bits.) Loops: ≤ 2·⌈2·64²/256⌉ + 8 = 72 iterations a lane.
#include <bindings>
#include "common/bounce2_list.wgsl"

override WORKGROUP: u32 = 16;  // 16×16 = LANES lanes
override GRID: u32 = 32u;      // G: tiles per side (2 slots each)
const LANES: u32 = 256u;

var<workgroup> lane_total: array<u32, 256>;

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(local_invocation_index) lane: u32) {
    let slots = 2u * GRID * GRID;
    let per_lane = (slots + LANES - 1u) / LANES;
    let begin = min(lane * per_lane, slots);
    let end = min(begin + per_lane, slots);
    var mine = 0u;
    for (var i = begin; i < end; i++) {
        if (textureLoad(vpl_position, bounce2_list_texel(i), 0).w != 0.0) {
            mine++;
        }
    }
    // inclusive prefix sum over the lanes (Hillis–Steele: log2(LANES) = 8 steps)
    lane_total[lane] = mine;
    workgroupBarrier();
    for (var s = 1u; s < LANES; s = s << 1u) {
        var left = 0u;
        if (lane >= s) {
            left = lane_total[lane - s];
        }
        workgroupBarrier();  // every lane has read step s − 1's sums before they change
        lane_total[lane] += left;
        workgroupBarrier();
    }
    var at = lane_total[lane] - mine;  // VPLs in the lanes before this one
    for (var i = begin; i < end; i++) {
        let t = bounce2_list_texel(i);
        let position = textureLoad(vpl_position, t, 0);
        if (position.w != 0.0) {
            let to = bounce2_list_texel(at);
            textureStore(list_position, to, position);
            textureStore(list_normal, to, textureLoad(vpl_normal, t, 0));
            textureStore(list_flux, to, textureLoad(vpl_flux, t, 0));
            at++;
        }
    }
    if (lane == LANES - 1u) {
        vpl_count[0] = lane_total[lane];
    }
}
