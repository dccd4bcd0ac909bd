"""The GPU radix sort (passes/radix_sort.py, wgsl/radix_sort.wgsl) against numpy's stable argsort:
random keys over the whole key width with many duplicates (stability), at sizes around the
2048-key block, for the BVH's 30-bit keys (5-bit digits, 6 passes) and 32-bit keys (5-bit: 7
passes and the copy back; 4-bit: 8 passes)."""

import numpy as np
import pytest
import wgpu

from wgpu_il.errors import DeviceLimitError
from wgpu_il.passes.radix_sort import RADIX_BLOCK, RadixSort, max_keys, one_scan_max

USAGE = wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC | wgpu.BufferUsage.COPY_DST
SIZES = [1, 2, 37, RADIX_BLOCK - 1, RADIX_BLOCK, RADIX_BLOCK + 1, 3 * RADIX_BLOCK + 517, 20011]
WIDTHS = [(30, 5), (32, 5), (32, 4), (32, 3)]


def random_keys(rng, count, key_bits):
    """Uniform keys below 2^key_bits, a third of them repeats of others (equal keys: the order
    of their values is the stability test), and the extremes 0 and 2^key_bits − 1 (every bit
    of the width used)."""
    keys = rng.integers(0, 1 << key_bits, count, dtype=np.uint64).astype(np.uint32)
    if count > 2:
        keys[rng.integers(0, count, count // 3)] = keys[rng.integers(0, count, count // 3)]
        keys[rng.integers(0, count, 2)] = [0, (1 << key_bits) - 1]
    return keys


def gpu_sort(gpu, sort, keys, values):
    d = gpu.device
    n = len(keys)
    k, v = (d.create_buffer_with_data(data=a, usage=USAGE) for a in (keys, values))
    ks, vs = (d.create_buffer(size=4 * n, usage=USAGE) for _ in range(2))
    counts = d.create_buffer(size=sort.counts_bytes(n), usage=USAGE)
    sort.bind(n, k, v, ks, vs, counts)
    encoder = d.create_command_encoder()
    cp = encoder.begin_compute_pass()
    sort.record(cp)
    cp.end()
    d.queue.submit([encoder.finish()])
    return (np.frombuffer(d.queue.read_buffer(k), np.uint32),
            np.frombuffer(d.queue.read_buffer(v), np.uint32))


#: (scatter through workgroup memory, blocks up to which the scan is one workgroup): the scan
#: per digit (a GPU's default) with either scatter, and the one-workgroup scan (a CPU's)
VARIANTS = {"direct": (False, 0), "local": (True, 0), "one-scan": (False, 10**6)}


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("key_bits,bits", WIDTHS)
def test_sort_equals_numpy_stable_argsort(gpu, key_bits, bits, variant):
    """Sorted keys and, for equal keys, values in their input order: numpy's stable argsort,
    through one RadixSort rebound at each size (its per-pass uniforms rewritten)."""
    local, small = VARIANTS[variant]
    sort = RadixSort(gpu, key_bits=key_bits, bits=bits, local=local, one_scan_blocks=small)
    assert sort.passes == -(-key_bits // bits)
    assert sort.dispatches == 3 * sort.passes + sort.passes % 2
    for count in SIZES:
        rng = np.random.default_rng([key_bits, bits, count])
        keys = random_keys(rng, count, key_bits)
        values = rng.permutation(count).astype(np.uint32)
        got_keys, got_values = gpu_sort(gpu, sort, keys, values)
        order = np.argsort(keys, kind="stable")
        assert np.array_equal(got_keys, keys[order]), f"{count} keys: keys out of order"
        assert np.array_equal(got_values, values[order]), f"{count} keys: not stable"
        if count > 2:
            assert got_keys[-1] == (1 << key_bits) - 1 and got_keys[0] == 0


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("key_bits,bits", [(30, 5), (32, 5)])
def test_skewed_digits(gpu, key_bits, bits, variant):
    """All keys equal (every block's keys in one digit: 2048 in one u16 half of the rank table),
    and keys that differ only in the top digit: still numpy's stable order."""
    local, small = VARIANTS[variant]
    sort = RadixSort(gpu, key_bits=key_bits, bits=bits, local=local, one_scan_blocks=small)
    n = 2 * RADIX_BLOCK + 300
    rng = np.random.default_rng(key_bits)
    top = (rng.integers(0, 2, n).astype(np.uint32) << np.uint32(key_bits - 1))
    for keys in (np.full(n, (1 << key_bits) - 1, np.uint32), top + np.uint32(5)):
        values = np.arange(n, dtype=np.uint32)
        got_keys, got_values = gpu_sort(gpu, sort, keys, values)
        order = np.argsort(keys, kind="stable")
        assert np.array_equal(got_keys, keys[order])
        assert np.array_equal(got_values, values[order])


def test_scan_either_side_of_its_switch(gpu):
    """One RadixSort whose scan is one workgroup up to 3 blocks, rebound at 3 blocks and at 4
    (one workgroup per digit): numpy's order at both; the one-workgroup scan's bound."""
    sort = RadixSort(gpu, key_bits=30, one_scan_blocks=3)
    assert sort.one_scan_blocks == 3
    for count in (3 * RADIX_BLOCK, 3 * RADIX_BLOCK + 1):
        rng = np.random.default_rng(count)
        keys = random_keys(rng, count, 30)
        values = np.arange(count, dtype=np.uint32)
        got_keys, got_values = gpu_sort(gpu, sort, keys, values)
        order = np.argsort(keys, kind="stable")
        assert np.array_equal(got_values, values[order]) and np.array_equal(got_keys, keys[order])
    # 2 threads a row at 5 bits: 2 · 32,759 iterations and 1 step, within 65,535
    assert one_scan_max(5) == 65518 and RadixSort(gpu, 30, one_scan_blocks=10**6).one_scan_blocks == 65518


def test_too_many_keys_is_a_device_limit_error(gpu):
    """Past one dispatch's workgroups (here a GPU of 3 per dimension: 6144 keys) bind raises
    DeviceLimitError, before it touches a buffer; the real limit is 65,535 blocks."""
    class SmallGpu:
        device = gpu.device

        def limit(self, name):
            assert name == "max-compute-workgroups-per-dimension"
            return 3

    sort = RadixSort(SmallGpu(), key_bits=30)
    with pytest.raises(DeviceLimitError, match="6144 keys one sort takes"):
        sort.bind(3 * RADIX_BLOCK + 1, None, None, None, None, None)
    assert max_keys(5, 65535) == 65535 * RADIX_BLOCK  # the dispatch binds before the scan
    # a GPU of more workgroups: the scan's 65,535-iteration budget binds (per digit's
    # workgroup 2 loops of ⌈blocks / 64⌉ and its 6 + 6 steps), at ~2.1M blocks
    assert max_keys(5, 10**8) == 2096704 * RADIX_BLOCK
    assert 2 * -(-2096704 // 64) + 12 <= 65535 < 2 * -(-2096768 // 64) + 12


def test_bad_widths_are_refused(gpu):
    with pytest.raises(ValueError, match="digit bits 6"):
        RadixSort(gpu, key_bits=30, bits=6)
    with pytest.raises(ValueError, match="key_bits 33"):
        RadixSort(gpu, key_bits=33)
