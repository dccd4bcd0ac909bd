// Stable least-significant-digit radix sort of (u32 key, u32 value) pairs, DIGIT_BITS bits per
// pass (passes/radix_sort.py runs ⌈key_bits / DIGIT_BITS⌉ passes, ping-ponging two buffer pairs:
// the BVH's 30-bit Morton codes take 6 passes of 5 bits, 32-bit keys 7 and a copy back). One pass
// is three dispatches inside one compute pass (WebGPU makes each dispatch's storage writes visible
// to the next):
//   count    one workgroup per block of BLOCK = THREADS × PER_THREAD keys: the block's digit
//            histogram → counts[digit · blocks + block]
//   scan     one workgroup per digit d on a GPU (SCAN_ROWS 1), one for all digits on a CPU
//            adapter (SCAN_ROWS = DIGITS: lavapipe's cost is per workgroup): the exclusive
//            prefix of each digit's row in place (counts[d · blocks + b] becomes how many keys
//            of digit d the blocks before b hold) and the row's total after the rows; scatter
//            adds the lower digits' totals. (The 4-bit sort's one workgroup over all the rows
//            in digit-major order walked 31 counts per invocation, twice, at 1M keys, and 5-bit
//            digits would have made it 62; one workgroup per digit walks 8.)
//   scatter  one workgroup per block: each key goes to its digit's start + the number of keys
//            of that digit before it in the block. Thread t owns keys t·PER_THREAD … of the block
//            in order, and threads rank in order: the sort is stable. (scatter_local, with
//            WGPU_IL_RADIX_LOCAL=1: the same destinations, written through workgroup memory.)
//   copy     (an odd pass count only) the swap pair back into the first: the result's place.
//
// Per-digit counts within a block are ≤ BLOCK = 2048 < 2^16, so they travel as u16 pairs (digits
// 2w and 2w + 1 in word w, low half first): the scatter's rank table of 32 digits × 128 threads
// is then 16 × 128 u32 = 8 KiB (32 × 128 u32 would be all of WebGPU's 16 KiB of workgroup
// memory), and one add ranks two digits (the halves never carry: their sums stay ≤ 2048).
//
// Loop bounds are constants, override constants or come from arrayLength (not from a uniform:
// Mesa 22.3 lavapipe recompiles, and leaks, a pipeline per dispatch when a loop bound is a
// uniform's value). The scan walks ⌈blocks / (64 / SCAN_ROWS)⌉ counts per invocation twice: per
// digit below lavapipe's 65,535 per invocation up to ~2.1M blocks (radix_sort.py max_keys; the
// 65,535 workgroups of one dispatch, 134M keys, come first), all digits in one workgroup (2
// threads a row at 5 bits) up to 65,518 blocks (radix_sort.py one_scan_max; past it, per digit).

const THREADS: u32 = 128u;
const PER_THREAD: u32 = 16u;
const BLOCK: u32 = 2048u;  // THREADS × PER_THREAD
// 64, not 256: lavapipe runs a workgroup's barriers invocation by invocation (32 workgroups of 256
// took 2.9 ms a scan at 1M keys against 0.7 for the one of 256 before; 64 keeps 8 steps a thread)
const SCAN_THREADS: u32 = 64u;
const MAX_DIGITS: u32 = 32u;
const MAX_WORDS: u32 = 16u;  // MAX_DIGITS / 2: u16 pairs
// 1 … 5 (radix_sort.py RadixSort(bits=…)): the arrays are sized for 5, the loops run to DIGITS
override DIGIT_BITS: u32 = 5u;
override DIGITS: u32 = 1u << DIGIT_BITS;
override WORDS: u32 = (DIGITS + 1u) / 2u;
// digits per scan workgroup: 1 (DIGITS workgroups of 64) or DIGITS (one workgroup)
override SCAN_ROWS: u32 = 1u;

// Bindings (radix_sort.RADIX_BINDINGS): radix (RadixParams: digit.x shift of this pass's digit
// (0, DIGIT_BITS, …), y key count, z blocks ⌈count / BLOCK⌉), keys_in, values_in, keys_out,
// values_out, and counts (DIGITS · (blocks + 1) entries, exactly: the scan's bound is its
// arrayLength; the last DIGITS are the digits' totals).
#include <layouts>
#include <bindings>

var<workgroup> histogram: array<atomic<u32>, MAX_DIGITS>;
// scatter: per digit pair, keys of those digits owned by each thread (then their exclusive
// prefix within the block), u16 pairs
var<workgroup> ranks: array<array<u32, THREADS>, MAX_WORDS>;
// scatter: where this block's keys of each digit start (from the scan)
var<workgroup> starts: array<u32, MAX_DIGITS>;
// scatter: each digit's keys in all (the scan's row totals)
var<workgroup> totals: array<u32, MAX_DIGITS>;
// scatter_local: the block's keys of each digit, and where each digit's start in the block
var<workgroup> histogram_plain: array<u32, MAX_DIGITS>;
var<workgroup> local_starts: array<u32, MAX_DIGITS>;
var<workgroup> scan_sums: array<u32, SCAN_THREADS>;

fn digit_of(key: u32) -> u32 {
    return (key >> radix.digit.x) & (DIGITS - 1u);
}

// 1 in digit d's half of word d / 2
fn unit(d: u32) -> u32 {
    return 1u << ((d & 1u) << 4u);
}

// How many of the PER_THREAD keys from `first` (one thread's, in scatter) have each
// digit, as u16 pairs; keys past the count are not counted.
fn digit_counts(first: u32) -> array<u32, MAX_WORDS> {
    var mine: array<u32, MAX_WORDS>;
    for (var w = 0u; w < MAX_WORDS; w++) {
        mine[w] = 0u;
    }
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        if (i < radix.digit.y) {
            let d = digit_of(keys_in[i]);
            mine[d >> 1u] += unit(d);
        }
    }
    return mine;
}

// One workgroup atomic per key: on lavapipe 24.5-25.3 ms a pass at 1M keys against 28-30 for
// per-thread u16-pair counts and 32 atomics per thread (the 4-bit sort's count: 22.5-26).
@compute @workgroup_size(128)
fn count(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) t: u32) {
    if (t < DIGITS) {
        atomicStore(&histogram[t], 0u);
    }
    workgroupBarrier();
    let first = group.x * BLOCK + t * PER_THREAD;
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        if (i < radix.digit.y) {
            atomicAdd(&histogram[digit_of(keys_in[i])], 1u);
        }
    }
    workgroupBarrier();
    if (t < DIGITS) {
        counts[t * radix.digit.z + group.x] = atomicLoad(&histogram[t]);
    }
}

// SCAN_ROWS digits per workgroup (1, or all DIGITS in one workgroup: radix_sort.py picks it by
// the block count), SCAN_THREADS / SCAN_ROWS threads per digit d: the exclusive prefix of row d
// (counts[d · blocks + b] over the blocks b) in place, and the row's total to
// counts[DIGITS · blocks + d] (scatter adds the totals of the digits below its own). Each thread
// walks ⌈blocks / its row's threads⌉ consecutive counts twice.
@compute @workgroup_size(64)
fn scan(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) t: u32) {
    let blocks = arrayLength(&counts) / DIGITS - 1u;
    let lanes = SCAN_THREADS / SCAN_ROWS;  // threads per row
    let digit = group.x * SCAN_ROWS + t / lanes;
    let lane = t % lanes;
    let row = digit * blocks;
    let chunk = (blocks + lanes - 1u) / lanes;
    let start = lane * chunk;
    var sum = 0u;
    for (var k = 0u; k < chunk; k++) {
        let b = start + k;
        if (b >= blocks) {
            break;
        }
        sum += counts[row + b];
    }
    scan_sums[t] = sum;
    workgroupBarrier();
    // Hillis–Steele inclusive scan of each row's chunk sums (read, barrier, write, barrier)
    for (var offset = 1u; offset < lanes; offset *= 2u) {
        var add = 0u;
        if (lane >= offset) {
            add = scan_sums[t - offset];
        }
        workgroupBarrier();
        scan_sums[t] += add;
        workgroupBarrier();
    }
    var running = scan_sums[t] - sum;  // exclusive: this digit's keys in the blocks before
    for (var k = 0u; k < chunk; k++) {
        let b = start + k;
        if (b >= blocks) {
            break;
        }
        let c = counts[row + b];
        counts[row + b] = running;
        running += c;
    }
    if (lane == lanes - 1u) {
        counts[DIGITS * blocks + digit] = scan_sums[t];
    }
}

// WORDS threads, one per digit pair, turn their row of `ranks` into exclusive prefixes over
// the threads (both scatters; a workgroupBarrier after it)
fn rank_prefixes(t: u32) {
    if (t < WORDS) {
        var running = 0u;
        for (var u = 0u; u < THREADS; u++) {
            let c = ranks[t][u];
            ranks[t][u] = running;
            running += c;
        }
    }
}

@compute @workgroup_size(128)
fn scatter(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) t: u32) {
    let first = group.x * BLOCK + t * PER_THREAD;
    // the thread's keys, read once here (not again for the writes)
    var own: array<u32, PER_THREAD>;
    var mine: array<u32, MAX_WORDS>;
    for (var w = 0u; w < MAX_WORDS; w++) {
        mine[w] = 0u;
    }
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        own[k] = 0u;
        if (i < radix.digit.y) {
            let key = keys_in[i];
            own[k] = key;
            let d = digit_of(key);
            mine[d >> 1u] += unit(d);
        }
    }
    for (var w = 0u; w < WORDS; w++) {
        ranks[w][t] = mine[w];
    }
    if (t < DIGITS) {
        totals[t] = counts[DIGITS * radix.digit.z + t];
    }
    workgroupBarrier();
    // where this block's keys of digit t start: the keys of lower digits, then digit t's in the
    // blocks before (≤ 31 workgroup reads: the 32 totals' prefix, redone by every block)
    if (t < DIGITS) {
        var below = 0u;
        for (var u = 0u; u < t; u++) {
            below += totals[u];
        }
        starts[t] = below + counts[t * radix.digit.z + group.x];
    }
    rank_prefixes(t);
    workgroupBarrier();
    // where this thread's next key of each digit goes
    var next: array<u32, MAX_DIGITS>;
    for (var w = 0u; w < WORDS; w++) {
        let pair = ranks[w][t];
        next[2u * w] = starts[2u * w] + (pair & 0xffffu);
        next[2u * w + 1u] = starts[(2u * w + 1u) & (MAX_DIGITS - 1u)] + (pair >> 16u);
    }
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        if (i < radix.digit.y) {
            let key = own[k];
            let d = digit_of(key);
            let dst = next[d];
            next[d] = dst + 1u;
            keys_out[dst] = key;
            values_out[dst] = values_in[i];
        }
    }
}

// scatter with the block sorted in workgroup memory first (CUB / Onesweep style): each key is
// placed at its rank in the block (digit by digit, stable), then consecutive threads write
// consecutive keys of the locally sorted block, so that a digit's run lands in consecutive
// addresses (the direct scatter's threads each write a different digit's run at a time: on a
// GPU a 32-byte write per key). The rank table, read into registers first, is then the exchange
// buffer (2048 words: the keys, then the values). Same destinations as scatter's.
@compute @workgroup_size(128)
fn scatter_local(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) t: u32) {
    let blocks = radix.digit.z;
    let first = group.x * BLOCK + t * PER_THREAD;
    let in_block = min(BLOCK, radix.digit.y - group.x * BLOCK);
    let mine = digit_counts(first);
    for (var w = 0u; w < WORDS; w++) {
        ranks[w][t] = mine[w];
    }
    // the block's keys of digit t (the scan's prefixes: the next block's start less its own)
    if (t < DIGITS) {
        let total = counts[DIGITS * blocks + t];
        totals[t] = total;
        let start = counts[t * blocks + group.x];
        var end = total;
        if (group.x + 1u < blocks) {
            end = counts[t * blocks + group.x + 1u];
        }
        histogram_plain[t] = end - start;
        starts[t] = start;
    }
    workgroupBarrier();
    if (t < DIGITS) {
        var below = 0u;        // keys of lower digits in all blocks
        var below_here = 0u;   // and in this block
        for (var u = 0u; u < t; u++) {
            below += totals[u];
            below_here += histogram_plain[u];
        }
        local_starts[t] = below_here;
        // global destination less local position (u32: wraps, and wraps back when added to)
        starts[t] = below + starts[t] - below_here;
    }
    rank_prefixes(t);
    workgroupBarrier();
    var next: array<u32, MAX_DIGITS>;  // this thread's next key of each digit: its local place
    for (var w = 0u; w < WORDS; w++) {
        let pair = ranks[w][t];
        next[2u * w] = local_starts[2u * w] + (pair & 0xffffu);
        next[2u * w + 1u] = local_starts[(2u * w + 1u) & (MAX_DIGITS - 1u)] + (pair >> 16u);
    }
    workgroupBarrier();  // every rank read: the table is the exchange buffer now
    var places: array<u32, PER_THREAD>;
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        places[k] = 0u;
        if (i < radix.digit.y) {
            let key = keys_in[i];
            let d = digit_of(key);
            let j = next[d];
            next[d] = j + 1u;
            places[k] = j;
            ranks[j / THREADS][j % THREADS] = key;
        }
    }
    workgroupBarrier();
    var dsts: array<u32, PER_THREAD>;
    for (var m = 0u; m < PER_THREAD; m++) {
        let j = m * THREADS + t;
        dsts[m] = 0u;
        if (j < in_block) {
            let key = ranks[m][t];
            let dst = starts[digit_of(key)] + j;
            dsts[m] = dst;
            keys_out[dst] = key;
        }
    }
    workgroupBarrier();
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        if (i < radix.digit.y) {
            let j = places[k];
            ranks[j / THREADS][j % THREADS] = values_in[i];
        }
    }
    workgroupBarrier();
    for (var m = 0u; m < PER_THREAD; m++) {
        let j = m * THREADS + t;
        if (j < in_block) {
            values_out[dsts[m]] = ranks[m][t];
        }
    }
}

// An odd pass count's last step: the pairs back where the caller reads them (bound from the
// swap pair to the first), one workgroup per block, consecutive threads on consecutive keys.
@compute @workgroup_size(128)
fn copy(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) t: u32) {
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = group.x * BLOCK + k * THREADS + t;
        if (i < radix.digit.y) {
            keys_out[i] = keys_in[i];
            values_out[i] = values_in[i];
        }
    }
}
