// Stable least-significant-digit radix sort of (u32 key, u32 value) pairs, 4 bits per pass
// (passes/radix_sort.py runs 8 passes for 32-bit keys, ping-ponging two buffer pairs). One pass is
// three dispatches inside one compute pass (WebGPU makes each dispatch's storage writes visible
// to the next):
//   count    one workgroup per block of BLOCK = THREADS × PER_THREAD keys: the block's digit
//            histogram → counts[digit · blocks + block]
//   scan     one workgroup: exclusive prefix sum over `counts` in place (digit-major order, so
//            counts[d · blocks + b] becomes where block b's keys of digit d start)
//   scatter  one workgroup per block: each key goes to its digit's start + the number of keys
//            of that digit before it in the block. Thread t owns keys t·PER_THREAD … of the block
//            in order, and threads rank in order: the sort is stable.
//
// Loop bounds are constants or come from arrayLength (not from a uniform: Mesa 22.3 lavapipe
// recompiles, and leaks, a pipeline per dispatch when a loop bound is a uniform's value). The
// scan's one workgroup walks 16 · blocks counts: 256 threads × ⌈16·blocks / 256⌉ iterations,
// below lavapipe's 65,535 per invocation up to 2^20 blocks (2^31 keys).

const THREADS: u32 = 128u;
const PER_THREAD: u32 = 16u;
const BLOCK: u32 = 2048u;  // THREADS × PER_THREAD
const DIGITS: u32 = 16u;
const SCAN_THREADS: u32 = 256u;

// Bindings (radix_sort.RADIX_BINDINGS): radix (RadixParams: digit.x shift of this pass's digit
// (0, 4, … 28), y key count, z blocks ⌈count / BLOCK⌉), keys_in, values_in, keys_out,
// values_out, and counts (16 · blocks entries, exactly: the scan's bound is its arrayLength).
#include <layouts>
#include <bindings>

var<workgroup> histogram: array<atomic<u32>, 16>;
// scatter: per digit, keys of that digit owned by each thread (then their exclusive prefix)
var<workgroup> ranks: array<array<u32, 128>, 16>;
var<workgroup> scan_sums: array<u32, 256>;

fn digit_of(key: u32) -> u32 {
    return (key >> radix.digit.x) & 15u;
}

// How many of the PER_THREAD keys from `first` (one thread's, in count and scatter) have each
// digit; keys past the count are not counted.
fn digit_counts(first: u32) -> array<u32, 16> {
    var mine: array<u32, 16>;
    for (var d = 0u; d < DIGITS; d++) {
        mine[d] = 0u;
    }
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        if (i < radix.digit.y) {
            mine[digit_of(keys_in[i])] += 1u;
        }
    }
    return mine;
}

@compute @workgroup_size(128)
fn count(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) t: u32) {
    if (t < DIGITS) {
        atomicStore(&histogram[t], 0u);
    }
    workgroupBarrier();
    let first = group.x * BLOCK + t * PER_THREAD;
    var mine = digit_counts(first);
    for (var d = 0u; d < DIGITS; d++) {
        if (mine[d] > 0u) {
            atomicAdd(&histogram[d], mine[d]);
        }
    }
    workgroupBarrier();
    if (t < DIGITS) {
        counts[t * radix.digit.z + group.x] = atomicLoad(&histogram[t]);
    }
}

@compute @workgroup_size(256)
fn scan(@builtin(local_invocation_index) t: u32) {
    let total = arrayLength(&counts);
    let chunk = (total + SCAN_THREADS - 1u) / SCAN_THREADS;
    let start = t * chunk;
    var sum = 0u;
    for (var k = 0u; k < chunk; k++) {
        let i = start + k;
        if (i >= total) {
            break;
        }
        sum += counts[i];
    }
    scan_sums[t] = sum;
    workgroupBarrier();
    // Hillis–Steele inclusive scan of the 256 chunk sums (read, barrier, write, barrier)
    for (var offset = 1u; offset < SCAN_THREADS; offset *= 2u) {
        var add = 0u;
        if (t >= offset) {
            add = scan_sums[t - offset];
        }
        workgroupBarrier();
        scan_sums[t] += add;
        workgroupBarrier();
    }
    var running = scan_sums[t] - sum;  // exclusive: counts before this chunk
    for (var k = 0u; k < chunk; k++) {
        let i = start + k;
        if (i >= total) {
            break;
        }
        let c = counts[i];
        counts[i] = running;
        running += c;
    }
}

@compute @workgroup_size(128)
fn scatter(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) t: u32) {
    let first = group.x * BLOCK + t * PER_THREAD;
    var mine = digit_counts(first);
    for (var d = 0u; d < DIGITS; d++) {
        ranks[d][t] = mine[d];
    }
    workgroupBarrier();
    // 16 threads, one per digit, turn their row into exclusive prefixes over the threads
    if (t < DIGITS) {
        var running = counts[t * radix.digit.z + group.x];
        for (var u = 0u; u < THREADS; u++) {
            let c = ranks[t][u];
            ranks[t][u] = running;
            running += c;
        }
    }
    workgroupBarrier();
    for (var d = 0u; d < DIGITS; d++) {
        mine[d] = ranks[d][t];
    }
    for (var k = 0u; k < PER_THREAD; k++) {
        let i = first + k;
        if (i < radix.digit.y) {
            let key = keys_in[i];
            let d = digit_of(key);
            let dst = mine[d];
            mine[d] = dst + 1u;
            keys_out[dst] = key;
            values_out[dst] = values_in[i];
        }
    }
}
