// The second bounce's dense VPL list: the secondary VPLs of the 2G×G map (bounce2_vpls.wgsl)
// that exist, packed by bounce2_compact.wgsl in slot order into bounce2.list_position/normal/
// flux (textures of the map's size: VPL i at texel (i mod 2G, i div 2G)) with their count in
// the storage buffer `vpl_count` ([0]); read by bounce2_gather.wgsl. Textures, not a storage
// buffer of structs: on lavapipe the gather reading the list from a storage buffer took 2.9×
// as long as from textures (1083 against 371 ms, 320×256, G = 64).
// The including shader declares `override GRID: u32`.

fn bounce2_list_texel(i: u32) -> vec2i {
    let width = 2u * GRID;
    return vec2i(i32(i % width), i32(i / width));
}
