"""The explorer: the reachable states of a state generator, numbered, as an :class:`MDP`.

The order of the states (their numbers) is that of a state-by-state breadth-first
search: the initial states in the generator's order, then, taking the states in
the order of their numbers, the successors of each state in the order of its
choices (the generator's blocks, then the order within a block) and of the entries
of each choice, a state being numbered when first met. Two strategies produce it,
and the same model (arrays, names, labels, rewards, valuations) and the same error:

- **layered**: one vectorised pass per breadth-first layer (cut into chunks); its
  cost is about the states' plus a fixed cost per layer;
- **box**: every valuation of the box (the product of the variables' ranges) is
  expanded in a few large passes, leniently (a state that breaks the semantics is set
  aside, not refused), keeping only the graph; the order is one breadth-first search
  over it (in numpy, a pass per layer, for up to :data:`NUMPY_BFS_LAYERS` layers when
  scipy is not loaded; else :func:`scipy.sparse.csgraph.breadth_first_order`); then the
  reachable states are expanded again, strictly, in that order, in chunks of
  consecutive states. Its cost is the box's, not the depth's.

``strategy="auto"`` starts layered and switches to the box (starting again) when the
layers are narrow, many and the box small compared with the work done (see
:func:`_box_pays`); ``"layered"`` and ``"box"`` force one (the box only where it has
at most :data:`BOX_LIMIT` valuations; or when too many valuations fail even a lenient
expansion, the layered search takes over).

Errors are those of a state-by-state explorer: for each state in order, (1) its
expansion (the generator's own errors, naming the state), (2) a deadlock with
``deadlocks="error"``, (3) the numbering of its new successors (the state limit),
(4) its labels and rewards; the first step that fails is reported. The vectorised
passes find that a chunk has a problem, then find the first state with one by
bisection (only on the way to an error).
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ltlmdp.errors import LtlmdpError, StateLimitError
from ltlmdp.explore.index import Buffer, DenseIndex, HashIndex, IndexBuffer, WideHashIndex
from ltlmdp.explore.interface import Batch, ChoiceBlock, Expansion, LenientFailure, StateGenerator
from ltlmdp.mdp import DEADLOCK_ACTION, MDP, ROW_SUM_TOLERANCE, StateValuations
from ltlmdp.util import concat_ranges, unit_weights

__all__ = ["explore", "ExploreStats", "DEFAULT_STATE_LIMIT", "CHUNK", "TERMINAL_ACTION",
           "Deadlocks", "Strategy"]

logger = logging.getLogger(__name__)

#: at most this many states are expanded at once
CHUNK = 1 << 16
#: ... and at most about this many entries (successors) produced by one expansion
ENTRY_BUDGET = 1 << 18
#: ... and at most about this many variable values decoded (a batch's columns and the
#: generator's temporaries grow with the variables)
VALUE_BUDGET = 1 << 19
#: states of the first pass, before the entries per state are known
PROBE = 1024
#: default bound on the number of reachable states (about 300 bytes each at five
#: transitions a state: a 24 GiB machine holds it)
DEFAULT_STATE_LIMIT = 20_000_000
#: a dense key -> state table is used when the packed key space has at most 2**DENSE_BITS keys
DENSE_BITS = 25
#: the action of the self-loop a terminal state gets (``explore(terminal=...)``)
TERMINAL_ACTION = "__terminal__"
#: the box strategy is considered for boxes of at most this many valuations
BOX_LIMIT = 1 << 23
#: ... after at least this many layers
BOX_MIN_LAYERS = 128
#: the fixed cost of a layered pass, in states expanded
LAYER_COST = 100
#: the box is expanded when it costs at most this many times the work done so far
BOX_GAIN = 32
#: lenient expansions of one chunk that may set a state aside before the box is abandoned
LENIENT_RETRIES = 32

Deadlocks = Literal["error", "selfloop"]
Strategy = Literal["auto", "layered", "box"]


@dataclass(frozen=True)
class ExploreStats:
    """What the explorer did: layers expanded one at a time, chunks (vectorised passes),
    the key layout and index, and the strategy that built the model."""

    layers: int
    chunks: int
    key_bits: int
    index: str
    words: int = 1
    strategy: str = "layered"


class _Switch(Exception):
    """The layered search hands over to the box."""


class _GiveUp(Exception):
    """The box strategy cannot go on (too many states that fail to evaluate)."""


def _box_pays(box: int, layers: int, expanded: int) -> bool:
    """Whether expanding the whole *box* now pays, after *layers* layers of *expanded* states:
    the layers are many and narrow (their fixed cost outweighs their states) and the box
    costs at most :data:`BOX_GAIN` times the work done."""
    spent = layers * LAYER_COST + expanded
    return (box <= BOX_LIMIT and layers >= BOX_MIN_LAYERS and layers * LAYER_COST >= expanded
            and box <= BOX_GAIN * spent)


#: the box's breadth-first search runs in numpy (a pass per layer) for at most this many
#: layers when scipy is not loaded yet, then in scipy (loading it costs about as much)
NUMPY_BFS_LAYERS = 4096


def _scipy_loaded() -> bool:
    return "scipy.sparse.csgraph" in sys.modules


def _bfs_numpy(indptr: np.ndarray, indices: np.ndarray, root: int, max_layers: int
               ) -> np.ndarray | None:
    """The breadth-first order from *root* of the graph (CSR *indptr*, *indices*; each node's
    successors in their stored order), as scipy's ``breadth_first_order`` gives it; None if
    it has more than *max_layers* layers."""
    n = len(indptr) - 1
    seen = np.zeros(n, dtype=bool)
    seen[root] = True
    first = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
    layers = [np.array([root], dtype=np.int64)]
    frontier = layers[0]
    for _ in range(max_layers + 1):
        lo = indptr[frontier]
        cand = indices[concat_ranges(lo, indptr[frontier + 1] - lo)]
        cand = cand[~seen[cand]]
        if not len(cand):
            return np.concatenate(layers)
        pos = np.arange(len(cand))
        np.minimum.at(first, cand, pos)
        new = cand[first[cand] == pos]         # each new node where it first appears
        first[cand] = np.iinfo(np.int64).max
        seen[new] = True
        layers.append(new)
        frontier = new
    return None


def _block(state: np.ndarray, action: int, keys: np.ndarray) -> ChoiceBlock:
    """One self-loop choice for each state *state* of a batch (*keys*: their keys)."""
    n = len(state)
    return ChoiceBlock.padded(state, action, keys[:, None, :], np.ones((n, 1)))


class _Choices:
    """The choices of a batch in state order (block order within a state): per choice its
    state and action; per entry its successor key (rows of ``succ``) and probability.

    Padded (``count is None``): ``succ`` has shape ``(n, w, words)`` and ``prob`` ``(n, w)``,
    short choices padded with probability 0. Flat: ``succ`` ``(T, words)``, ``prob``
    ``(T,)``, the entries of choice ``c`` being ``count[c]`` consecutive ones. Either way
    ``succ[prob > 0]`` lists the transitions in exploration order.
    """

    __slots__ = ("state", "action", "succ", "prob", "count")

    def __init__(self, state, action, succ, prob, count=None) -> None:
        self.state, self.action, self.succ, self.prob, self.count = state, action, succ, prob, count

    def live_keys(self, live: np.ndarray, one_word: bool = False) -> np.ndarray:
        """The successor keys of the transitions, in order (one word: a 1-d array)."""
        if one_word:
            return self.succ[..., 0][live]
        return self.succ[live]

    def live_counts(self, live: np.ndarray) -> np.ndarray:
        """Transitions (entries of positive probability) per choice."""
        if self.count is None:
            return live.sum(axis=1)
        if live.all():
            return self.count
        t_choice = np.repeat(np.arange(len(self.count)), self.count)
        return np.bincount(t_choice[live], minlength=len(self.count))


#: choices are padded to their largest width when it is at most this (else kept flat)
PAD_WIDTH = 8


def _ranks(blocks: list[ChoiceBlock], nch: np.ndarray) -> list[np.ndarray]:
    """Each block's choices' places in state order (block order within a state): a
    counting sort."""
    F = len(nch)
    start = np.cumsum(nch) - nch
    fill = np.zeros(F, dtype=np.int64)
    ranks = []
    for b in blocks:
        s = b.state
        first = np.ones(len(s), dtype=bool)
        np.not_equal(s[1:], s[:-1], out=first[1:])
        if first.all():            # one choice per state (most blocks)
            ranks.append(start[s] + fill[s])
            fill[s] += 1
            continue
        run_start = np.maximum.accumulate(np.where(first, np.arange(len(s)), 0))
        ranks.append(start[s] + fill[s] + (np.arange(len(s)) - run_start))
        fill += np.bincount(s, minlength=F)
    return ranks


def _canonical(blocks: list[ChoiceBlock], nch: np.ndarray) -> _Choices:
    """The choices of *blocks* in state order (block order within a state).

    *nch*: the number of choices of each state of the batch.
    """
    blocks = [b for b in blocks if len(b.state)]
    F = len(nch)
    if not blocks:
        return _Choices(np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros((0, 1, 1), np.int64),
                        np.zeros((0, 1)))
    b0 = blocks[0]
    words = (b0.succ2 if b0.width is not None else b0.succ).shape[-1]
    widths = [b.width for b in blocks]
    uniform = all(w is not None for w in widths)
    if len(blocks) == 1:
        b = b0
        if uniform:
            return _Choices(b.state, b.action, b.succ2, b.prob2)
        return _Choices(b.state, b.action, b.succ, b.prob, b.count)
    n_c = int(nch.sum())
    one = n_c == F and int(nch.max()) == 1
    if one:               # one choice a state: its place is its state's
        ranks = [b.state for b in blocks]
    else:
        ranks = _ranks(blocks, nch)
    state = np.arange(F) if one else np.repeat(np.arange(F), nch)
    action = np.empty(n_c, dtype=np.int32)
    for b, r in zip(blocks, ranks):
        action[r] = b.action
    if uniform and max(widths) <= PAD_WIDTH:
        wmax = max(widths)
        # (one word: 2-d arrays, the word axis added as a view at the end)
        succ = np.empty((n_c, wmax, words) if words > 1 else (n_c, wmax), dtype=np.int64)
        prob = np.zeros((n_c, wmax)) if min(widths) < wmax else np.empty((n_c, wmax))
        for b, r, w in zip(blocks, ranks, widths):
            k = b.succ2 if words > 1 else b.succ2[..., 0]
            if w == wmax:
                succ[r] = k
                prob[r] = b.prob2
            else:
                succ[r, :w] = k
                prob[r, :w] = b.prob2
        return _Choices(state, action, succ if words > 1 else succ[..., None], prob)
    rank = np.concatenate(ranks)
    order = np.empty(len(rank), dtype=np.int64)
    order[rank] = np.arange(len(rank))
    count_all = np.concatenate([b.count for b in blocks])
    count = count_all[order]
    t_off = np.cumsum(count_all) - count_all
    take = concat_ranges(t_off[order], count)
    return _Choices(state, action, np.concatenate([b.succ for b in blocks])[take],
                    np.concatenate([b.prob for b in blocks])[take], count)


def _sort_padded(I: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of successor ids *I* (``-1``: none) and probabilities *P* (both ``(n, w)``), each
    sorted by successor with equal ones merged: ``(transitions per row, succ, prob)``."""
    n, w = I.shape
    if w == 1:
        valid = I[:, 0] >= 0
        return valid.astype(np.int64), I[valid, 0], P[valid, 0]
    big = np.iinfo(np.int64).max
    I = np.where(I < 0, big, I)
    P = np.array(P, dtype=np.float64)
    for step in range(w):   # odd-even transposition sort: w passes of compare-swaps
        for j in range(step % 2, w - 1, 2):
            swap = I[:, j] > I[:, j + 1]
            k = int(np.count_nonzero(swap))
            if k > n // 8:     # many: whole columns (no fancy indexing)
                a, b = I[:, j].copy(), P[:, j].copy()
                np.minimum(a, I[:, j + 1], out=I[:, j])
                np.maximum(a, I[:, j + 1], out=I[:, j + 1])
                P[:, j] = np.where(swap, P[:, j + 1], b)
                P[:, j + 1] = np.where(swap, b, P[:, j + 1])
            elif k:
                a, b = I[swap, j], P[swap, j]
                I[swap, j], P[swap, j] = I[swap, j + 1], P[swap, j + 1]
                I[swap, j + 1], P[swap, j + 1] = a, b
    for j in range(w - 1, 0, -1):   # merge runs of equal successors into their first entry
        dup = (I[:, j] == I[:, j - 1]) & (I[:, j] != big)
        if dup.any():
            P[dup, j - 1] += P[dup, j]
            I[dup, j] = big
    valid = I != big
    return valid.sum(axis=1), I[valid], P[valid]


def _sort_merge(ch: _Choices, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each choice's entries sorted by successor number (*ids*, laid out as ``ch.prob``;
    -1: no transition), equal successors merged: ``(transitions per choice, succ, prob)``."""
    if ch.count is None:
        n, w = ch.prob.shape
        if w <= PAD_WIDTH:
            return _sort_padded(ids, ch.prob)
        return _group_merge(np.repeat(np.arange(n, dtype=np.int64), w), ids.ravel(),
                            np.ascontiguousarray(ch.prob).ravel(), n)
    count, prob = ch.count, ch.prob
    n = len(count)
    T = len(ids)
    if T == 0:
        return np.zeros(n, dtype=np.int64), ids, prob
    w = int(count.max())
    if w <= PAD_WIDTH:
        t_choice = np.repeat(np.arange(n), count)
        col = np.arange(T) - np.repeat(np.cumsum(count) - count, count)
        I = np.full((n, w), -1, dtype=np.int64)
        P = np.zeros((n, w))
        I[t_choice, col] = ids
        P[t_choice, col] = prob
        return _sort_padded(I, P)
    return _group_merge(np.repeat(np.arange(n, dtype=np.int64), count), ids, prob, n)


def _group_merge(group: np.ndarray, ids: np.ndarray, prob: np.ndarray, n: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entries (group ``0..n-1``, successor id, probability; id -1: none) sorted by group and
    id, equal (group, id) merged: ``(entries per group, succ, prob)``."""
    live = ids >= 0
    m = np.int64(int(ids.max()) + 1) if live.any() else np.int64(1)
    key = group[live] * m + ids[live]
    o = np.argsort(key, kind="stable")
    key = key[o]
    p = prob[live][o]
    first = np.ones(len(key), dtype=bool)
    first[1:] = key[1:] != key[:-1]
    if not first.all():
        starts = np.flatnonzero(first)
        p = np.add.reduceat(p, starts)
        key = key[starts]
    g = key // m
    return np.bincount(g, minlength=n), key - g * m, p


class _Output:
    """The model's arrays, filled chunk by chunk in state order."""

    def __init__(self, gen: StateGenerator, words: int, states: int = 1 << 16,
                 transitions: int = 1 << 16) -> None:
        """*states*, *transitions*: the sizes to expect (the buffers grow past them)."""
        self.words = words
        self.keys = Buffer(np.int64, states * words)
        self.row_starts = IndexBuffer(states + 1)
        self.indptr = IndexBuffer(states + 1)
        self.row_starts.extend([0], 0)
        self.indptr.extend([0], 0)
        self.names = Buffer(np.int32, states)
        self.succ = IndexBuffer(transitions)
        self.prob = Buffer(np.float64, transitions)
        self.labels = {name: Buffer(np.bool_, states) for name in gen.label_names}
        self.srew = {name: Buffer(np.float64, states) for name in gen.state_reward_names}
        self.arew = {name: Buffer(np.float64, states) for name in gen.action_reward_names}
        self.deadlocks: list[np.ndarray] = []
        self.n = 0

    def append(self, keys, nch, names, tlen, succ, prob, n_known, labels, srew, arew, dead) -> None:
        self.keys.extend(keys)
        for buf, counts in ((self.row_starts, nch), (self.indptr, tlen)):
            ends = buf.last() + np.cumsum(counts)          # (int64)
            buf.extend(ends, int(ends[-1]) if len(ends) else 0)
        self.names.extend(names)
        self.succ.extend(succ, n_known - 1)
        self.prob.extend(prob)
        for name, buf in self.labels.items():
            buf.extend(labels[name])
        for name, buf in self.srew.items():
            buf.extend(srew[name])
        for name, buf in self.arew.items():
            buf.extend(arew[name])
        if len(dead):
            self.deadlocks.append(dead + self.n)
        self.n += len(nch)


class _Explorer:
    def __init__(self, gen: StateGenerator, deadlocks: Deadlocks, limit: int,
                 progress: Callable[[int, int], None] | None,
                 terminal: Callable[[Batch], np.ndarray] | None) -> None:
        self.gen = gen
        self.enc = gen.encoding
        self.words = self.enc.words
        self.deadlocks = deadlocks
        self.limit = limit
        self.progress = progress
        self.terminal = terminal
        self.n_gen = len(gen.action_names)
        self.names: list[str] = list(gen.action_names)
        self.terminal_id = -2
        if terminal is not None:
            self.terminal_id = len(self.names)
            self.names.append(TERMINAL_ACTION)
        self.chunks = 0
        self.layers = 0
        self._entries_per_state = 0.0
        self._entries = self._expanded = 0

    # ------------------------------------------------------------ one batch
    def _chunk_size(self) -> int:
        """States of the next pass: :data:`CHUNK`, fewer when states have many entries (by
        the average so far; :data:`PROBE` before any is known) or many variables."""
        if self._entries_per_state == 0:
            return min(CHUNK, PROBE)
        size = min(CHUNK, int(ENTRY_BUDGET / self._entries_per_state),
                   VALUE_BUDGET // max(len(self.enc.variables), 1))
        return max(size, min(CHUNK, 64))

    def _terminal_mask(self, batch: Batch) -> np.ndarray | None:
        if self.terminal is None or not len(batch):
            return None
        with np.errstate(all="ignore"):
            t = np.broadcast_to(np.asarray(self.terminal(batch), dtype=bool), (len(batch),))
        return t if t.any() else None

    def _expand(self, batch: Batch, lenient: bool) -> Expansion:
        if not lenient:
            return self.gen.expand(batch)
        keep = np.arange(len(batch))
        failed = []
        sub = batch
        for _ in range(LENIENT_RETRIES + 1):
            try:
                exp = self.gen.expand(sub, lenient=True)
                break
            except LenientFailure as f:
                failed.append(int(keep[f.index]))
                keep = np.delete(keep, f.index)
                sub = batch.take(keep)
            except LtlmdpError:      # a generator that cannot be lenient here
                raise _GiveUp from None
        else:
            raise _GiveUp
        if not failed:
            return exp
        blocks = [b.at(keep) for b in exp.blocks]
        bad = np.zeros(len(batch), dtype=bool)
        if exp.bad is not None:
            bad[keep] = exp.bad
        bad[failed] = True
        return Expansion(blocks, bad)

    def _choices(self, batch: Batch, lenient: bool = False):
        """The choices of *batch* (terminal states: their self-loop; deadlocks: a self-loop with
        action -1 unless refused): ``(canonical block, choices per state, deadlocks, bad)``.

        With ``deadlocks="error"`` and not *lenient*, a deadlock raises."""
        F = len(batch)
        try:
            term = self._terminal_mask(batch)
        except LtlmdpError:
            if lenient:      # (at a valuation that may not be reachable)
                raise _GiveUp from None
            raise
        bad = None
        if term is None:
            exp = self._expand(batch, lenient)
            blocks, bad = list(exp.blocks), exp.bad
        else:
            live = np.flatnonzero(~term)
            blocks = []
            if len(live):
                exp = self._expand(batch.take(live), lenient)
                blocks += [b.at(live) for b in exp.blocks]
                if exp.bad is not None:
                    bad = np.zeros(F, dtype=bool)
                    bad[live] = exp.bad
            stop = np.flatnonzero(term)
            blocks.append(_block(stop, self.terminal_id, batch.keys[stop]))
        nch = (np.bincount(np.concatenate([b.state for b in blocks]), minlength=F) if blocks
               else np.zeros(F, dtype=np.int64))
        dead_mask = nch == 0
        if bad is not None:
            dead_mask &= ~bad
        dead = np.flatnonzero(dead_mask)
        if len(dead):
            if self.deadlocks == "error" and not lenient:
                raise _DeadlockFound(int(dead[0]))
            blocks.append(_block(dead, -1, batch.keys[dead]))
            nch[dead] = 1
        return _canonical(blocks, nch), nch, dead, bad

    def _state_data(self, batch: Batch):
        labels = self.gen.labels(batch) if self.gen.label_names else {}
        srew = self.gen.state_rewards(batch) if self.gen.state_reward_names else {}
        return labels, srew

    def _action_rewards(self, batch: Batch, flat: _Choices) -> dict[str, np.ndarray]:
        if not self.gen.action_reward_names:
            return {}
        mine = np.flatnonzero((flat.action >= 0) & (flat.action < self.n_gen))
        got = self.gen.action_rewards(batch, flat.state[mine], flat.action[mine]) if len(mine) else {}
        out = {}
        for name in self.gen.action_reward_names:
            a = np.zeros(len(flat.action))
            if len(mine):
                a[mine] = got[name]
            out[name] = a
        return out

    def _rows(self, flat: _Choices, ids: np.ndarray, nch: np.ndarray, arew: dict):
        """The rows of a batch's states from its choices *flat* (successor numbers *ids*,
        action rewards *arew* per choice): (row names, rows per state, transitions per row,
        succ, prob, action rewards per row)."""
        if self.gen.kind != "dtmc":
            tlen, succ, prob = _sort_merge(flat, ids)
            return flat.action, nch, tlen, succ, prob, arew
        F = len(nch)
        ones = np.ones(F, dtype=np.int64)
        if (nch == 1).all():
            tlen, succ, prob = _sort_merge(flat, ids)
            return flat.action, ones, tlen, succ, prob, arew
        # one row per state: the uniform mixture of its choices (PRISM's and Storm's DTMC)
        if flat.count is None:
            st = np.repeat(flat.state, flat.prob.shape[1])
            ids = ids.ravel()
            P = flat.prob.ravel() / nch[st]
        else:
            st = np.repeat(flat.state, flat.count)
            P = flat.prob / nch[st]
        tlen, succ, P = _group_merge(st, ids, P, F)
        arew = {k: np.bincount(flat.state, weights=a / nch[flat.state], minlength=F)
                for k, a in arew.items()}
        return self._row_names(flat, nch), ones, tlen, succ, P, arew

    def _row_names(self, flat: _Choices, nch: np.ndarray) -> np.ndarray:
        """A merged DTMC row's action: its single action, or its distinct actions joined by
        '+' (a name made when first met, in state order)."""
        F = len(nch)
        row_name = flat.action[np.cumsum(nch) - nch].astype(np.int32)   # the first choice's action
        multi = np.flatnonzero(nch > 1)
        if not len(multi):
            return row_name
        sel = np.flatnonzero(nch[flat.state] > 1)
        cs, ca = flat.state[sel], flat.action[sel].astype(np.int64)
        words = (len(self.names) + 64) // 64
        sig = np.zeros((F, words), dtype=np.uint64)
        np.bitwise_or.at(sig, (cs, (ca + 1) // 64), np.left_shift(np.uint64(1), ((ca + 1) % 64).astype(np.uint64)))
        uniq, first, inv = np.unique(sig[multi], axis=0, return_index=True, return_inverse=True)
        ids = np.empty(len(uniq), dtype=np.int32)
        for u in np.argsort(first, kind="stable").tolist():      # (distinct action sets, not states)
            members = [b * 64 + k - 1 for b in range(words) for k in range(64)
                       if int(uniq[u, b]) >> k & 1]
            if len(members) == 1:
                ids[u] = members[0]
                continue
            label = "+".join(self._name(i) for i in members)
            if label not in self.names:
                self.names.append(label)
            ids[u] = self.names.index(label)
        row_name[multi] = ids[inv.ravel()]
        return row_name

    def _name(self, i: int) -> str:
        return DEADLOCK_ACTION if i < 0 else self.names[i]

    def _check_rows(self, tlen: np.ndarray, prob: np.ndarray) -> None:
        """The rows are products and mixtures of checked distributions: one last check of
        their sums."""
        if not len(tlen):
            return
        starts = np.cumsum(tlen) - tlen
        sums = np.add.reduceat(prob, starts) if len(prob) else np.zeros(len(tlen))
        bad = np.flatnonzero((tlen == 0) | (np.abs(sums - 1.0) > ROW_SUM_TOLERANCE))
        if len(bad):
            raise RuntimeError(f"internal error: a built choice sums to {float(sums[bad[0]])!r} "
                               f"({int(tlen[bad[0]])} transitions)")

    # ----------------------------------------------------------- errors
    def _limit_error(self) -> StateLimitError:
        return StateLimitError(f"the model has more than {self.limit:,} reachable states, the "
                               "state limit (raise it with --state-limit N, or limit= of "
                               "ltlmdp.prism.build)", source=self.gen.source)

    def _prefix_ok(self, keys: np.ndarray, lookup, n_known: int) -> bool:
        """Whether the states *keys* (in order, after *n_known* numbered states) pass every
        step of exploration."""
        batch = Batch(keys, self.enc)
        try:
            flat, nch, _, _ = self._choices(batch)
            if self._new_count(flat, lookup, n_known) + n_known > self.limit:
                return False
            self._state_data(batch)
            self._action_rewards(batch, flat)
        except (LtlmdpError, _DeadlockFound):
            return False
        return True

    def _new_count(self, flat: _Choices, lookup, n_known: int) -> int:
        """The number of distinct successors of *flat* that are not numbered yet."""
        succ = flat.succ[flat.prob > 0]
        ids = lookup(succ)
        unknown = succ[(ids < 0) | (ids >= n_known)]
        return len(np.unique(unknown, axis=0)) if len(unknown) else 0

    def _raise_first_problem(self, keys: np.ndarray, lookup, n_known: int,
                             deadlocks_in_layer: Callable[[int], int], cause: BaseException) -> None:
        """Raise the error of the first state of *keys* (in exploration order, after *n_known*
        numbered states) that fails a step; *cause*: the error the vectorised pass met."""
        if self._prefix_ok(keys, lookup, n_known):
            raise cause
        lo, hi = 0, len(keys)        # the prefix of lo states passes, that of hi does not
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if self._prefix_ok(keys[:mid], lookup, n_known):
                lo = mid
            else:
                hi = mid
        s = hi - 1
        one = Batch(keys[s:s + 1], self.enc)
        try:
            flat, _, _, _ = self._choices(one)
        except _DeadlockFound:
            raise self.gen.error(
                f"state ({self.enc.describe(keys[s])}) has no enabled command: a deadlock "
                f"({deadlocks_in_layer(s)} in this layer of the breadth-first search alone; "
                "expected at least one enabled command per state; --deadlocks selfloop adds "
                "self-loops, as PRISM and Storm do)") from None
        prefix, _, _, _ = self._choices(Batch(keys[:s + 1], self.enc))
        if self._new_count(prefix, lookup, n_known) + n_known > self.limit:
            raise self._limit_error() from None
        self._state_data(one)
        self._action_rewards(one, flat)
        raise cause

    def _layer_deadlocks(self, layer: np.ndarray) -> int:
        """The number of deadlock states of a breadth-first layer (an error message's count)."""
        count = 0
        for lo in range(0, len(layer), CHUNK):
            try:
                _, _, dead, _ = self._choices(Batch(layer[lo: lo + CHUNK], self.enc), lenient=True)
            except _GiveUp:
                continue
            count += len(dead)
        return count

    # ------------------------------------------------------------ layered
    def _index(self):
        bits = self.enc.total_bits
        if self.words == 1 and bits <= DENSE_BITS:
            return DenseIndex(bits)
        if self.words == 1:
            return HashIndex()
        return WideHashIndex(self.words)

    def _chunk(self, keys: np.ndarray, number, n_known: int, out: _Output, lookup,
               deadlocks_in_layer: Callable[[int], int]) -> tuple[np.ndarray, int]:
        """Expand the states *keys* (in exploration order, after *n_known* numbered states)
        and append their rows to *out*: strictly, an error being that of the first state
        that fails a step. *number* gives the successors' numbers (and adds new ones):
        ``number(keys, n_known) -> (ids, new keys, states numbered now)``. Returns the new
        keys and the number of states numbered."""
        self.chunks += 1
        batch = Batch(keys, self.enc)
        try:
            flat, nch, dead, _ = self._choices(batch)
            live = flat.prob > 0
            ids = np.full(flat.prob.shape, -1, dtype=np.int64)
            got, new_keys, n_after = number(flat.live_keys(live, self.words == 1), n_known)
            ids[live] = got
            if n_after > self.limit:
                raise self._limit_error()
            labels, srew = self._state_data(batch)
            arew = self._action_rewards(batch, flat)
        except (LtlmdpError, _DeadlockFound) as exc:
            self._raise_first_problem(keys, lookup, n_known, deadlocks_in_layer, exc)
            raise
        names, rows, tlen, succ, prob, arew = self._rows(flat, ids, nch, arew)
        self._check_rows(tlen, prob)
        out.append(keys, rows, names, tlen, succ, prob, n_after, labels, srew, arew, dead)
        self._entries += flat.prob.size
        self._expanded += len(keys)
        self._entries_per_state = self._entries / self._expanded
        if self.progress is not None:
            self.progress(out.n, n_after)
        return new_keys, n_after

    def layered(self, init: np.ndarray, allow_switch: bool) -> tuple[_Output, str]:
        index = self._index()
        one_word = self.words == 1

        def lookup(k):
            return index.lookup(k[:, 0] if one_word else k)

        def number(k, n):
            ids, new = index.get_or_add(k, n)
            return ids, new, n + len(new)

        index.add(init[:, 0] if one_word else init, np.arange(len(init)))
        n_states = len(init)
        out = _Output(self.gen, self.words)
        frontier = init
        expanded = 0
        box = self.enc.box_size
        while len(frontier):
            if allow_switch and _box_pays(box, self.layers, expanded):
                raise _Switch
            self.layers += 1
            nexts = []
            layer = frontier
            lo = 0
            while lo < len(frontier):
                size = self._chunk_size()
                keys = frontier[lo: lo + size]
                lo += size
                new_keys, n_states = self._chunk(keys, number, n_states, out, lookup,
                                                 lambda s: self._layer_deadlocks(layer))
                if len(new_keys):
                    nexts.append(new_keys[:, None] if one_word else new_keys)
                expanded += len(keys)
            frontier = np.concatenate(nexts) if nexts else np.zeros((0, self.words), dtype=np.int64)
        return out, index.name

    # ---------------------------------------------------------------- box
    def box(self, init: np.ndarray) -> tuple[_Output, str]:
        """The box strategy: the graph of every valuation (lenient), one breadth-first
        search, then the reachable states expanded strictly in that order."""
        enc = self.enc
        B = enc.box_size
        it = np.int32 if B < 2 ** 31 - 1 else np.int64
        ntr_box = np.zeros(B + 1, dtype=np.int64)        # transitions per box state (+ the root)
        dead_box = np.zeros(B, dtype=bool)
        t_box = Buffer(it)
        start = 0
        entries = 0
        while start < B:   # every valuation, leniently
            stop = min(B, start + self._chunk_size())
            self.chunks += 1
            batch = Batch(enc.box_keys(start, stop), enc)
            flat, _, dead, _ = self._choices(batch, lenient=True)
            entries += flat.prob.size
            self._entries_per_state = entries / stop
            dead_box[start + dead] = True
            live = flat.prob > 0
            count = flat.live_counts(live)
            t_box.extend(enc.box_index(flat.succ[live]).astype(it, copy=False))
            ntr_box[start:stop] = np.bincount(np.repeat(flat.state, count), minlength=stop - start)
            start = stop
        t_box.extend(enc.box_index(init).astype(it))      # the root's edges: the initial states
        ntr_box[B] = len(init)
        indices = t_box.result()
        del t_box
        pt = np.int32 if len(indices) < 2 ** 31 - 1 else np.int64
        indptr = np.zeros(B + 2, dtype=pt)
        np.cumsum(ntr_box, out=indptr[1:])
        del ntr_box
        order = None
        if not _scipy_loaded():
            order = _bfs_numpy(indptr, indices, B, NUMPY_BFS_LAYERS)
        if order is None:
            from scipy.sparse import csr_array
            from scipy.sparse.csgraph import breadth_first_order

            g = csr_array((unit_weights(len(indices)), indices, indptr), shape=(B + 1, B + 1))
            order = breadth_first_order(g, B, directed=True, return_predecessors=False)
            del g
        reach = order[1:]
        del order
        dist = None
        if self.deadlocks == "error" and dead_box[reach].any():   # (for an error's count)
            from scipy.sparse import csr_array
            from scipy.sparse.csgraph import shortest_path

            g = csr_array((unit_weights(len(indices)), indices, indptr), shape=(B + 1, B + 1))
            dist = shortest_path(g, directed=True, unweighted=True, indices=B)
            del g
        del indices, indptr
        R = len(reach)
        bfs_id = np.full(B, -1, dtype=np.int32 if R < 2 ** 31 - 1 else np.int64)
        bfs_id[reach] = np.arange(R)
        out = _Output(self.gen, self.words, R + 1, int(R * self._entries_per_state) + 1)

        def lookup(k):
            return bfs_id[enc.box_index(k if k.ndim == 2 else k[:, None])].astype(np.int64)

        def number(k, n):
            ids = lookup(k)
            return ids, k[:0], max(n, int(ids.max()) + 1 if len(ids) else 0)

        def deadlocks_in_layer_of(a):
            def count(s):
                layer = dist[reach] == dist[reach[a + s]]
                return int(np.count_nonzero(dead_box[reach] & layer))
            return count

        known = len(init)
        a = 0
        while a < R:
            b = min(R, a + self._chunk_size())
            keys = enc.box_keys_of(reach[a:b])
            _, known = self._chunk(keys, number, known, out, lookup, deadlocks_in_layer_of(a))
            a = b
        return out, "box"

    # ------------------------------------------------------------- result
    def assemble(self, out: _Output, n_init: int) -> MDP:
        gen = self.gen
        n = out.n
        names = out.names.result()
        action_names = list(self.names)
        if (names < 0).any():
            action_names.append(DEADLOCK_ACTION)
            names[names < 0] = len(action_names) - 1
        # only the names used, in a stable order (no sort: a table over the name ids)
        used = np.flatnonzero(np.bincount(names, minlength=len(action_names)))
        relabel = np.full(len(action_names), -1, dtype=np.int32)
        relabel[used] = np.arange(len(used), dtype=np.int32)
        relabel.take(names, out=names)
        names_used = tuple(action_names[i] for i in used.tolist())
        lab = {name: b.result() for name, b in out.labels.items()}
        init = np.zeros(n, dtype=bool)
        init[:n_init] = True
        lab["init"] = init
        deadlocks = np.concatenate(out.deadlocks) if out.deadlocks else np.zeros(0, np.int64)
        dead = np.zeros(n, dtype=bool)
        dead[deadlocks] = True
        lab["deadlock"] = dead
        state_rewards = {k: b.result() for k, b in out.srew.items()}
        action_rewards = {k: b.result() for k, b in out.arew.items()}
        for rname, arr in list(state_rewards.items()) + list(action_rewards.items()):
            if not np.isfinite(arr).all():
                raise gen.error(f"reward structure {rname!r} has a reward that is not finite")
        keys = out.keys.result().reshape(n, self.words)
        values = self.enc.values(keys)
        del keys, out.keys
        valuations = StateValuations(self.enc.names, values, self.enc.is_bool, gen.definitions)
        row_starts = out.row_starts.result()
        indptr = out.indptr.result()
        succ = out.succ.result()
        prob = out.prob.result()
        return MDP.from_trusted_arrays(
            row_starts, indptr, succ, prob, names, names_used, labels=lab,
            initial_states=np.arange(n_init, dtype=np.int64), kind=gen.kind,
            valuations=valuations, state_rewards=state_rewards, action_rewards=action_rewards,
            deadlocks_fixed=tuple(deadlocks.tolist()))


class _DeadlockFound(Exception):
    """A deadlock with ``deadlocks="error"`` (``index``: the first one in the batch)."""

    def __init__(self, index: int) -> None:
        super().__init__(index)
        self.index = index


def explore(generator: StateGenerator, *, deadlocks: Deadlocks = "selfloop",
            limit: int = DEFAULT_STATE_LIMIT, progress: Callable[[int, int], None] | None = None,
            terminal: Callable[[Batch], np.ndarray] | None = None,
            strategy: Strategy = "auto") -> tuple[MDP, ExploreStats]:
    """The reachable model of *generator*, its states numbered in breadth-first order.

    Parameters
    ----------
    generator :
        A :class:`~ltlmdp.explore.interface.StateGenerator`.
    deadlocks :
        ``"selfloop"`` (default) gives each state without a choice a self-loop (labelled
        ``deadlock``, listed in ``MDP.deadlocks_fixed``); ``"error"`` refuses it.
    limit :
        Largest number of reachable states accepted (more: :class:`StateLimitError`).
    progress :
        Called after every chunk with (states expanded, states found).
    terminal :
        A predicate over a batch (a boolean per state): the states where it holds are
        not expanded, each gets one self-loop of action ``__terminal__`` instead.
    strategy :
        ``"auto"`` (default), ``"layered"`` or ``"box"`` (see the module docstring); all
        give the same model and the same errors.
    """
    if deadlocks not in ("error", "selfloop"):
        raise ValueError(f"deadlocks must be 'error' or 'selfloop', not {deadlocks!r}")
    if strategy not in ("auto", "layered", "box"):
        raise ValueError(f"strategy must be 'auto', 'layered' or 'box', not {strategy!r}")
    ex = _Explorer(generator, deadlocks, limit, progress, terminal)
    init = generator.initial_states(limit)
    if len(init) > limit:
        raise ex._limit_error()
    enc = generator.encoding
    used = "layered"
    out = None
    if strategy == "box" and enc.box_size > BOX_LIMIT:   # (its arrays are per valuation)
        strategy = "layered"
    if strategy == "box":
        try:
            out, index_name = ex.box(init)
            used = "box"
        except _GiveUp:
            out = None
    elif strategy == "auto":
        try:
            out, index_name = ex.layered(init, allow_switch=enc.box_size <= BOX_LIMIT)
        except _Switch:
            try:
                out, index_name = ex.box(init)
                used = "box"
            except _GiveUp:
                out = None
    if out is None:
        layers_before = ex.layers
        ex.layers = 0
        out, index_name = ex.layered(init, allow_switch=False)
        ex.layers += layers_before
    mdp = ex.assemble(out, len(init))
    stats = ExploreStats(ex.layers, ex.chunks, enc.total_bits, index_name, enc.words, used)
    logger.debug("built %d states, %d choices, %d transitions (%s: %d layers, %d chunks), "
                 "%d-bit keys in %d words, %s index", mdp.n_states, mdp.n_choices,
                 mdp.n_transitions, used, ex.layers, ex.chunks, enc.total_bits, enc.words,
                 index_name)
    return mdp, stats
