"""State key -> state number indices, probed for whole arrays at once, and growing buffers.

Three indices share one interface: :meth:`get_or_add` numbers unknown keys in order
of their first appearance in the array (so that exploring a batch of states numbers
its new successors as a state-by-state explorer would), :meth:`lookup` only reads.

- :class:`DenseIndex`: a table over the whole packed key space (one word, few bits);
- :class:`HashIndex`: open addressing with linear probing over one-word keys;
- :class:`WideHashIndex`: the same over keys of several words (rows of an
  ``(n, words)`` array), key words and value side by side in one table row.
"""

from __future__ import annotations

import numpy as np

from ltlmdp.errors import StateLimitError
from ltlmdp.mdp import INT32_INDEX_LIMIT

__all__ = ["DenseIndex", "HashIndex", "WideHashIndex", "Buffer", "IndexBuffer"]

#: the state numbers of an index stay below this (int32 tables)
MAX_STATES = 2 ** 31 - 2


def _first_of_each(winner: np.ndarray, positions: np.ndarray, n: int) -> np.ndarray:
    """Which entries of *positions* (increasing) are the first with their *winner* (a
    representative position in ``0..n-1`` shared by equal keys): a boolean mask.

    The claims are written last-copy-first, so that where numpy writes repeated indices
    in order the winner is the first copy: then no winner lies after a copy of its key,
    and the mask is ``winner == positions``; else (no order promised) the first copies
    are found by a minimum per winner."""
    if (winner <= positions).all():
        return winner == positions
    first = np.full(n, n, dtype=positions.dtype)
    np.minimum.at(first, winner, positions)
    return first[winner] == positions


def _number_claims(got: np.ndarray, next_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Number the new keys of a probe: *got* holds, for a new key, the mark ``-2 - p`` of the
    position ``p`` that claimed its slot (for every copy of the key). Returns the positions of
    the first copies (increasing) and their numbers ``next_id, next_id + 1, ...``, and writes
    each copy's number into *got*."""
    n = len(got)
    temp = np.flatnonzero(got < -1)
    if not len(temp):
        return temp, temp
    winner = -2 - got[temp]
    first = _first_of_each(winner, temp, n)
    fpos = temp[first]
    _check_room(next_id, len(fpos))
    new_ids = np.arange(next_id, next_id + len(fpos), dtype=np.int64)
    of_winner = np.empty(n, dtype=np.int64)
    of_winner[winner[first]] = new_ids
    got[temp] = of_winner[winner]
    return fpos, new_ids


def _check_room(next_id: int, new: int) -> None:
    if next_id + new > MAX_STATES:
        raise StateLimitError(f"more than {MAX_STATES:,} states (the largest state number an "
                              "index holds)")


class DenseIndex:
    """Key -> state number as a table over the whole packed key space of *bits* bits."""

    name = "dense"

    def __init__(self, bits: int) -> None:
        self.table = np.full(1 << bits, -1, dtype=np.int32)

    def add(self, keys: np.ndarray, ids: np.ndarray) -> None:
        self.table[keys] = ids

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """The numbers of *keys* (int64), -1 for unknown ones."""
        return self.table[keys].astype(np.int64)

    def get_or_add(self, keys: np.ndarray, next_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Numbers of *keys* (duplicates allowed); unknown keys get ``next_id, next_id + 1, ...``
        in order of first appearance. Returns ``(ids, new_keys)``."""
        ids = self.table[keys]
        miss = np.flatnonzero(ids < 0)
        if not len(miss):
            return ids, keys[:0]
        km = keys[miss]
        m = len(km)
        positions = np.arange(m, dtype=np.int32)
        self.table[km[::-1]] = -2 - positions[::-1]      # one claimant per key wins
        winner = -2 - self.table[km]
        first = _first_of_each(winner, positions, m)
        new_keys = km[first]
        _check_room(next_id, len(new_keys))
        self.table[new_keys] = np.arange(next_id, next_id + len(new_keys), dtype=np.int32)
        ids[miss] = self.table[km]
        return ids, new_keys


class _Probing:
    """What the two hash indices share: numbering new keys after a probe."""

    count: int

    def _grow(self, extra: int) -> None:
        raise NotImplementedError

    def _probe(self, keys, vals, slots=None, claim=True) -> np.ndarray:
        raise NotImplementedError

    def _store(self, slots: np.ndarray, ids: np.ndarray) -> None:
        raise NotImplementedError

    def get_or_add(self, keys: np.ndarray, next_id: int) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`DenseIndex.get_or_add` (keys: one-word keys or rows of words)."""
        self._grow(len(keys))
        n = len(keys)
        mark = -2 - np.arange(n, dtype=np.int64)
        slots = np.empty(n, dtype=np.int64)
        # last copy first (see _first_of_each)
        got = self._probe(keys[::-1], mark[::-1], slots[::-1])[::-1].copy()
        fpos, new_ids = _number_claims(got, next_id)
        self._store(slots[fpos], new_ids)
        self.count += len(fpos)
        return got, keys[fpos]


class HashIndex(_Probing):
    """Key -> state number by open addressing (linear probing), probed for whole arrays."""

    name = "hash"
    _MULT = np.uint64(0x9E3779B97F4A7C15)

    def __init__(self, capacity_bits: int = 16) -> None:
        self._alloc(capacity_bits)
        self.count = 0

    def _alloc(self, bits: int) -> None:
        self.bits = bits
        # key and value side by side: a hit reads one cache line, not two
        self.table = np.empty((1 << bits, 2), dtype=np.int64)
        self.table[:, 0] = -1
        self.keys = self.table[:, 0]
        self.vals = self.table[:, 1]
        self.cap_mask = np.int64((1 << bits) - 1)

    def _slot(self, keys: np.ndarray) -> np.ndarray:
        h = keys.view(np.uint64) * self._MULT
        return (h >> np.uint64(64 - self.bits)).astype(np.int64)

    def _grow(self, extra: int) -> None:
        if (self.count + extra) * 2 <= (1 << self.bits):
            return
        old_k, old_v = self.keys, self.vals
        live = old_k != -1
        bits = self.bits
        while (self.count + extra) * 2 > (1 << bits):
            # twofold: a fourfold step left the table up to 8 times the keys, and was not
            # faster (the rehashes are a geometric series)
            bits += 1
        self._alloc(bits)
        self._probe(old_k[live], old_v[live])

    def add(self, keys: np.ndarray, ids: np.ndarray) -> None:
        self._grow(len(keys))
        self._probe(keys, ids)
        self.count += len(keys)

    def _probe(self, keys: np.ndarray, vals: np.ndarray, slots: np.ndarray | None = None,
               claim: bool = True) -> np.ndarray:
        """Find (or, with *claim*, claim) a slot for each key; a claimed slot gets the key's
        entry of *vals*. Returns the value at each key's slot (its own, that of an equal key
        that claimed the slot first, or -1 for a key not found without *claim*). Keys
        competing for one free slot: one wins, the others look at the slot again (it may
        hold their own key now) and move on."""
        out = np.empty(len(keys), dtype=np.int64)
        pos = self._slot(keys)
        active = np.arange(len(keys))
        k = keys
        while len(active):
            here = self.keys[pos]
            free = here == -1
            if free.any():
                if not claim:
                    out[active[free]] = -1
                    keep = ~free
                    active, pos, here, k = active[keep], pos[keep], here[keep], k[keep]
                else:
                    fa, fp = active[free], pos[free]
                    self.keys[fp] = keys[fa]
                    now = self.keys[fp]
                    won = now == keys[fa]
                    self.vals[fp[won]] = vals[fa[won]]
                    here[free] = now
            hit = here == k
            out[active[hit]] = self.vals[pos[hit]]
            if slots is not None:
                slots[active[hit]] = pos[hit]
            go_on = ~hit
            active = active[go_on]
            pos = (pos[go_on] + 1) & self.cap_mask
            k = keys[active]
        return out

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """The numbers of *keys* (int64), -1 for unknown ones."""
        return self._probe(keys, keys, claim=False)

    def _store(self, slots: np.ndarray, ids: np.ndarray) -> None:
        self.vals[slots] = ids


class WideHashIndex(_Probing):
    """:class:`HashIndex` for keys of several words: rows of an ``(n, words)`` int64 array."""

    name = "hash-wide"
    _MULT = np.uint64(0x9E3779B97F4A7C15)
    _MIX = np.uint64(0xC2B2AE3D27D4EB4F)

    def __init__(self, words: int, capacity_bits: int = 16) -> None:
        self.words = words
        self._alloc(capacity_bits)
        self.count = 0

    def _alloc(self, bits: int) -> None:
        self.bits = bits
        self.table = np.empty((1 << bits, self.words + 1), dtype=np.int64)
        self.table[:, 0] = -1
        self.cap_mask = np.int64((1 << bits) - 1)

    def _slot(self, keys: np.ndarray) -> np.ndarray:
        u = keys.view(np.uint64)
        h = u[:, 0] * self._MULT
        for w in range(1, self.words):
            h = (h ^ (h >> np.uint64(29))) * self._MIX + u[:, w]
        h *= self._MULT
        return (h >> np.uint64(64 - self.bits)).astype(np.int64)

    def _grow(self, extra: int) -> None:
        if (self.count + extra) * 2 <= (1 << self.bits):
            return
        old = self.table
        live = old[:, 0] != -1
        bits = self.bits
        while (self.count + extra) * 2 > (1 << bits):
            bits += 1
        self._alloc(bits)
        rows = old[live]
        del old
        self._probe(rows[:, : self.words], rows[:, self.words])

    def add(self, keys: np.ndarray, ids: np.ndarray) -> None:
        self._grow(len(keys))
        self._probe(keys, np.asarray(ids, dtype=np.int64))
        self.count += len(keys)

    def _probe(self, keys: np.ndarray, vals: np.ndarray, slots: np.ndarray | None = None,
               claim: bool = True) -> np.ndarray:
        """As :meth:`HashIndex._probe`; claims are settled on the value column (one claimant
        of a free slot wins), then the winners write their key words."""
        W = self.words
        t = self.table
        out = np.empty(len(keys), dtype=np.int64)
        pos = self._slot(keys)
        active = np.arange(len(keys))
        while len(active):
            here = t[pos, :W]
            free = here[:, 0] == -1
            if free.any():
                if not claim:
                    out[active[free]] = -1
                    keep = ~free
                    active, pos, here = active[keep], pos[keep], here[keep]
                else:
                    fa, fp = active[free], pos[free]
                    t[fp, W] = -2 - fa
                    won = t[fp, W] == -2 - fa
                    wf, wa = fp[won], fa[won]
                    t[wf, :W] = keys[wa]
                    t[wf, W] = vals[wa]
                    here[free] = t[fp, :W]
            hit = (here == keys[active]).all(axis=1)
            out[active[hit]] = t[pos[hit], W]
            if slots is not None:
                slots[active[hit]] = pos[hit]
            go_on = ~hit
            active = active[go_on]
            pos = (pos[go_on] + 1) & self.cap_mask
        return out

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """The numbers of the key rows *keys* (int64), -1 for unknown ones."""
        return self._probe(keys, np.zeros(len(keys), dtype=np.int64), claim=False)

    def _store(self, slots: np.ndarray, ids: np.ndarray) -> None:
        self.table[slots, self.words] = ids


class Buffer:
    """A 1-d array filled chunk by chunk; grows in place (``realloc``), no final copy.

    It grows by a quarter at a time: numpy zero-fills what it adds, so a larger step
    would keep more unused memory resident.
    """

    def __init__(self, dtype, capacity: int = 1 << 16) -> None:
        self.data = np.empty(capacity, dtype=dtype)
        self.size = 0

    def extend(self, values) -> None:
        values = np.asarray(values)
        end = self.size + values.size
        if end > len(self.data):
            cap = max(end, len(self.data) + len(self.data) // 4)
            self.data.resize(cap, refcheck=False)
        self.data[self.size:end] = values.ravel()
        self.size = end

    def last(self) -> int:
        return int(self.data[self.size - 1])

    def result(self) -> np.ndarray:
        self.data.resize(self.size, refcheck=False)
        return self.data


class IndexBuffer(Buffer):
    """A :class:`Buffer` of indices in the model's index type: int32 until a value passes
    :data:`~ltlmdp.mdp.INT32_INDEX_LIMIT`, then int64 (one copy, on a model that large only;
    an assignment to int32 would wrap around silently)."""

    def __init__(self, capacity: int = 1 << 16) -> None:
        super().__init__(np.int32, capacity)

    def extend(self, values, largest: int) -> None:   # type: ignore[override]
        """Append *values*, none of which exceeds *largest*."""
        if largest > INT32_INDEX_LIMIT and self.data.dtype != np.int64:
            self.data = self.data.astype(np.int64)
        super().extend(values)
