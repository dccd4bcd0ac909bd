// The second bounce's dense VPL list: the secondary VPLs of the 2G×G map (bounce2_vpls.wgsl)
// that exist, packed by bounce2_compact.wgsl in slot order and read by bounce2_gather.wgsl.
// Host side: passes/bounce2.py LIST_HEAD_BYTES, LIST_VPL_BYTES (count at byte 0, VPLs from 16).
struct Bounce2Vpl {
    position: vec4f,  // xyz: the group's snapped position, w = 1
    normal: vec4f,    // xyz: its flux-weighted mean normal
    flux: vec4f,      // rgb: Φ, w: the group's area A_g (m²)
}

struct Bounce2VplList {
    count: u32,       // VPLs in `vpls`, ≤ 2·GRID²
    vpls: array<Bounce2Vpl>,
}
