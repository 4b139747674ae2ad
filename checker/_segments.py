"""Maximum (or minimum) of each state's choice values, fast (not part of the public API).

``np.maximum.reduceat`` pays a fixed cost per segment; when every state has few
choices, gathering the ``j``-th choice of every state and taking the elementwise
maximum of those few arrays is about three times faster. Where the states' choice counts
are close to the widest, the ``j``-th row takes each state's last choice where it has
fewer (the maximum and minimum are idempotent), so every row is one gather and one
in-place maximum over all states, without the index of the states that have a ``j``-th
choice (resource-gathering B=1300, 958,894 states of 2-4 choices: 16-20 ms a call to 12 ms).
:class:`SegmentReduce` chooses once per model and is then called every iteration.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SegmentReduce"]

#: the gather method is used when no state has more choices than this
MAX_SLOTS = 8
#: ... and padded rows (every state in every row) when the states times the widest count
#: are at most this many times the choices (the index arrays' size against the choices')
PAD_FACTOR = 1.5


class SegmentReduce:
    """``reduce(values)`` -> the maximum (or minimum) of each segment of *values*.

    Segments are consecutive, of the (positive) lengths *lengths*.
    """

    def __init__(self, lengths: np.ndarray, *, minimize: bool = False) -> None:
        lengths = np.asarray(lengths, dtype=np.int64)
        self.starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        self.minimize = minimize
        self.identity = bool(len(lengths)) and bool((lengths == 1).all())
        widest = int(lengths.max()) if len(lengths) else 1
        self.slots = None
        self.pad = None
        n = len(lengths)
        if not self.identity and widest <= MAX_SLOTS and n * widest <= PAD_FACTOR * lengths.sum():
            # row j: each segment's j-th entry, its last one where it is shorter
            self.pad = [self.starts + np.minimum(j, lengths - 1) for j in range(widest)]
        elif not self.identity and widest <= MAX_SLOTS:
            # slot j: the segments longer than j and the position of their j-th entry
            self.slots = [(np.flatnonzero(lengths > j), None) for j in range(1, widest)]
            self.slots = [(sel, self.starts[sel] + j) for j, (sel, _) in enumerate(self.slots, 1)]

    def __call__(self, values: np.ndarray) -> np.ndarray:
        if self.identity:
            return values
        op = np.minimum if self.minimize else np.maximum
        if self.pad is not None:
            out = np.take(values, self.pad[0], axis=0)
            for pos in self.pad[1:]:
                op(out, np.take(values, pos, axis=0), out=out)
            return out
        if self.slots is None:
            return op.reduceat(values, self.starts, axis=0)
        out = values[self.starts]
        for sel, pos in self.slots:
            out[sel] = op(out[sel], values[pos])
        return out
