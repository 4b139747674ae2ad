"""States as bit fields in 64-bit words: the layout, encoding, decoding and the box.

A state is a valuation of bounded variables (``low..high``; a Boolean is
``0..1``). Variable ``v`` stores ``value - low`` in ``bits(v)`` bits (no bit at all
when its range has one value). The fields are packed first-fit, in declaration
order, into as many 64-bit words as needed, each word using at most
:data:`WORD_BITS` (62) bits so that a word is never negative and ``-1`` can mark
an empty slot of an index. A batch of ``n`` states is an ``int64`` array of shape
``(n, words)``; most models need one word, and the explorer's fast paths (a dense
table, a single-word hash) apply there.

The *box* is the product of the variables' ranges, numbered in mixed radix with
the first variable varying slowest (so box order is lexicographic order of
valuations).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Variable", "Encoding", "WORD_BITS"]

#: bits used per 64-bit word (a word stays non-negative, and -1 is never a key)
WORD_BITS = 62


@dataclass(frozen=True)
class Variable:
    """A state variable: its name, range ``low..high`` and whether it is Boolean."""

    name: str
    low: int
    high: int
    is_bool: bool = False


class Encoding:
    """The bit layout of the states over *variables*, and the conversions it allows.

    Raises ``ValueError`` for a variable whose range needs more than
    :data:`WORD_BITS` bits (the message names it) or an empty range.
    """

    def __init__(self, variables: Sequence[Variable]) -> None:
        self.variables = tuple(variables)
        self.names = tuple(v.name for v in self.variables)
        self.is_bool = tuple(v.is_bool for v in self.variables)
        n = len(self.variables)
        self.low = np.array([v.low for v in self.variables], dtype=np.int64)
        self.high = np.array([v.high for v in self.variables], dtype=np.int64)
        sizes = [int(v.high) - int(v.low) + 1 for v in self.variables]
        for v, s in zip(self.variables, sizes):
            if s < 1:
                raise ValueError(f"variable {v.name!r} has the empty range [{v.low}..{v.high}]")
        #: number of values of each variable (Python ints: a product may pass 2**63)
        self.sizes = tuple(sizes)
        bits = [max(s - 1, 0).bit_length() for s in sizes]
        for v, b in zip(self.variables, bits):
            if b > WORD_BITS:
                raise ValueError(f"variable {v.name!r} needs {b} bits (its range [{v.low}..{v.high}]), "
                                 f"more than the {WORD_BITS} of a word")
        used: list[int] = []
        word = np.zeros(n, dtype=np.int64)
        shift = np.zeros(n, dtype=np.int64)
        for i, b in enumerate(bits):      # first fit, in declaration order
            w = next((w for w, u in enumerate(used) if u + b <= WORD_BITS), len(used))
            if w == len(used):
                used.append(0)
            word[i], shift[i] = w, used[w]
            used[w] += b
        self.bits = np.array(bits, dtype=np.int64)
        self.word = word
        self.shift = shift
        self.mask = (np.int64(1) << self.bits) - 1
        #: number of 64-bit words per state
        self.words = max(len(used), 1)
        #: bits of all fields together
        self.total_bits = int(sum(bits))
        #: number of valuations of the box (a Python int)
        self.box_size = int(np.prod(sizes, dtype=object)) if sizes else 1
        strides = [1] * n
        for i in range(n - 2, -1, -1):
            strides[i] = strides[i + 1] * sizes[i + 1]
        self._strides = strides

    # ------------------------------------------------------------------ fields
    def field(self, i: int) -> tuple[int, int, int]:
        """``(word, shift, mask)`` of variable *i*."""
        return int(self.word[i]), int(self.shift[i]), int(self.mask[i])

    def word_masks(self, variables: Sequence[int]) -> np.ndarray:
        """The bits of the fields of *variables*, one int64 per word (shape ``(words,)``)."""
        out = np.zeros(self.words, dtype=np.int64)
        for i in variables:
            out[self.word[i]] |= self.mask[i] << self.shift[i]
        return out

    def raw(self, keys: np.ndarray, i: int) -> np.ndarray:
        """The stored field of variable *i* (``value - low``) of each state of *keys*."""
        return (keys[:, self.word[i]] >> self.shift[i]) & self.mask[i]

    def column(self, keys: np.ndarray, i: int) -> np.ndarray:
        """The values of variable *i* over the states *keys* (int64, or bool for a Boolean)."""
        col = self.raw(keys, i)
        if self.is_bool[i]:
            return col.astype(bool)
        col += self.low[i]
        return col

    def columns(self, keys: np.ndarray) -> list[np.ndarray]:
        """Every variable's column over the states *keys*."""
        return [self.column(keys, i) for i in range(len(self.variables))]

    def encode(self, cols: Sequence[np.ndarray], n: int | None = None) -> np.ndarray:
        """The keys, shape ``(n, words)``, of the valuations given as one column per variable
        (values within the ranges: not checked here)."""
        if n is None:
            n = len(cols[0]) if len(cols) else 1
        keys = np.zeros((n, self.words), dtype=np.int64)
        for i, col in enumerate(cols):
            if self.bits[i]:
                keys[:, self.word[i]] |= (np.asarray(col, dtype=np.int64) - self.low[i]) << self.shift[i]
        return keys

    def values(self, keys: np.ndarray, dtype=None) -> np.ndarray:
        """The valuations of *keys* as a ``(n, n_variables)`` array of *dtype* (default: the
        smallest integer type holding every range)."""
        if dtype is None:
            lo = min([int(x) for x in self.low] + [0])
            hi = max([int(x) for x in self.high] + [0])
            dtype = next(dt for dt in (np.int8, np.int16, np.int32, np.int64)
                         if np.iinfo(dt).min <= lo and hi <= np.iinfo(dt).max)
        out = np.empty((len(keys), len(self.variables)), dtype=dtype)
        for i in range(len(self.variables)):   # one column at a time: small temporaries
            col = self.raw(keys, i)
            col += self.low[i]
            out[:, i] = col
        return out

    def describe(self, key: np.ndarray) -> str:
        """``x=1, b=true``: the valuation of one state (*key*: its words)."""
        k = np.asarray(key, dtype=np.int64).reshape(1, self.words)
        parts = []
        for i, name in enumerate(self.names):
            v = int(self.raw(k, i)[0])
            parts.append(f"{name}={'true' if v else 'false'}" if self.is_bool[i]
                         else f"{name}={v + int(self.low[i])}")
        return ", ".join(parts)

    # --------------------------------------------------------------------- box
    def box_keys(self, start: int, stop: int) -> np.ndarray:
        """The keys of the box valuations ``start..stop-1`` (mixed radix, first variable
        slowest)."""
        return self.box_keys_of(np.arange(start, stop, dtype=np.int64))

    def box_keys_of(self, idx: np.ndarray) -> np.ndarray:
        """The keys of the box valuations numbered *idx*."""
        idx = np.asarray(idx, dtype=np.int64)
        keys = np.zeros((len(idx), self.words), dtype=np.int64)
        for i in range(len(self.variables)):
            if self.bits[i]:
                digit = (idx // self._strides[i]) % self.sizes[i]
                keys[:, self.word[i]] |= digit << self.shift[i]
        return keys

    def box_index(self, keys: np.ndarray) -> np.ndarray:
        """The box number of each state of *keys* (int64; the box must have fewer than
        2**63 valuations)."""
        out = np.zeros(len(keys), dtype=np.int64)
        for i in range(len(self.variables)):
            if self.bits[i]:
                raw = self.raw(keys, i)
                out += raw * self._strides[i] if self._strides[i] != 1 else raw
        return out
