"""checker._segments.SegmentReduce: each of its three ways (padded rows, slots of the
longer segments, ``reduceat``) against ``reduceat`` itself, for the maximum and the
minimum, one column and several, with infinities."""

import numpy as np
import pytest

from checker._segments import MAX_SLOTS, SegmentReduce

SHAPES = {
    # states' choice counts: close to the widest (padded rows)
    "even": lambda rng: rng.integers(2, 5, size=500),
    # one wide state among single ones (slots: padding would be 8 times the choices)
    "skewed": lambda rng: np.concatenate([np.ones(400, dtype=np.int64), [MAX_SLOTS]]),
    # wider than MAX_SLOTS (reduceat)
    "wide": lambda rng: rng.integers(1, 3 * MAX_SLOTS, size=300),
    "one state": lambda rng: np.array([3]),
}


@pytest.mark.parametrize("shape", sorted(SHAPES))
@pytest.mark.parametrize("minimize", [False, True])
@pytest.mark.parametrize("cols", [None, 3])
def test_each_way_equals_reduceat(shape, minimize, cols):
    rng = np.random.default_rng(len(shape) * 7 + minimize + (cols or 0))
    lengths = SHAPES[shape](rng).astype(np.int64)
    total = int(lengths.sum())
    values = rng.normal(size=(total,) if cols is None else (total, cols))
    values.flat[rng.integers(0, values.size, size=5)] = -np.inf
    values.flat[rng.integers(0, values.size, size=5)] = np.inf
    sr = SegmentReduce(lengths, minimize=minimize)
    way = "pad" if sr.pad is not None else "slots" if sr.slots is not None else "reduceat"
    expected_way = {"even": "pad", "skewed": "slots", "wide": "reduceat", "one state": "pad"}
    assert way == expected_way[shape]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    op = np.minimum if minimize else np.maximum
    want = op.reduceat(values, starts, axis=0)
    got = sr(values.copy())
    assert got.shape == want.shape
    np.testing.assert_array_equal(got, want)


def test_single_choices_are_passed_through():
    v = np.arange(5.0)
    sr = SegmentReduce(np.ones(5, dtype=np.int64))
    assert sr.identity and sr(v) is v
