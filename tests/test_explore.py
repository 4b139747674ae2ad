"""The explorer on its own: a toy state generator written here (no PRISM), the key layout,
the indices, both strategies, errors and wide keys.

The toy is a walk on ``x : 0..N`` with a "phase" ``y : 0..3`` that stays 0 (so most of
the box is unreachable) and optional padding variables of 40 bits each (constant, to make
the keys several words wide). Choice ``up`` (x < N): x+1 or stay, 1/2 each; choice
``down`` (x > 0, x divisible by 3): x-1. A reference explorer written state by state
in plain Python gives the expected model.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from ltlmdp.errors import ModelError, StateLimitError
from ltlmdp.explore import (Batch, ChoiceBlock, Encoding, Expansion, LenientFailure, Variable,
                            explore)
from ltlmdp.explore import encoding as encoding_module
from ltlmdp.explore import explorer as explorer_module
from ltlmdp.explore.index import DenseIndex, HashIndex, WideHashIndex


class Walk:
    """The toy generator (see the module docstring)."""

    def __init__(self, n: int, *, kind: str = "mdp", pads: int = 0, poison: set[tuple[int, int]] = (),
                 unsure: set[tuple[int, int]] = (), stop_at: int | None = None) -> None:
        self.n = n
        self.kind = kind
        self.source = "walk.toy"
        vs = [Variable("x", 0, n), Variable("y", 0, 3)] + [Variable(f"p{i}", 0, 2 ** 40)
                                                           for i in range(pads)]
        self.encoding = Encoding(vs)
        self.pads = pads
        self.action_names = ["up", "down"]
        self.label_names = ("top",)
        self.state_reward_names = ("dist",)
        self.action_reward_names = ("cost",)
        self.definitions = {"N": str(n)}
        self.poison = set(poison)      # (x, y): breaks the semantics (strict: an error)
        self.unsure = set(unsure)      # (x, y): cannot be expanded leniently (LenientFailure)
        self.stop_at = stop_at         # x of the states with no choice at all

    def initial_states(self, limit: int) -> np.ndarray:
        cols = [np.array([0]), np.array([0])] + [np.array([12345 + i]) for i in range(self.pads)]
        return self.encoding.encode(cols, 1)

    def _with_x(self, keys: np.ndarray, x: np.ndarray) -> np.ndarray:
        w, sh, m = self.encoding.field(0)
        out = keys.copy()
        out[:, w] = (out[:, w] & ~np.int64(m << sh)) | (x.astype(np.int64) << sh)
        return out

    def expand(self, batch: Batch, *, lenient: bool = False) -> Expansion:
        x, y = batch.columns[0], batch.columns[1]
        bad = np.zeros(len(batch), dtype=bool)
        for px, py in self.poison:
            hit = np.flatnonzero((x == px) & (y == py))
            if len(hit) and not lenient:
                raise ModelError(f"poisoned state ({batch.describe(int(hit[0]))})", source=self.source)
            bad[hit] = True
        for px, py in self.unsure:
            hit = np.flatnonzero((x == px) & (y == py))
            if len(hit):
                if lenient:
                    raise LenientFailure(int(hit[0]))
                raise ModelError(f"cannot evaluate at ({batch.describe(int(hit[0]))})", source=self.source)
        live = ~bad
        if self.stop_at is not None:
            live &= x != self.stop_at
        up = np.flatnonzero(live & (x < self.n))
        k = batch.keys[up]
        K = np.stack([self._with_x(k, x[up] + 1), k], axis=1)
        blocks = [ChoiceBlock.padded(up, 0, K, np.full((len(up), 2), 0.5))]
        down = np.flatnonzero(live & (x > 0) & (x % 3 == 0))
        kd = self._with_x(batch.keys[down], x[down] - 1)[:, None, :]
        blocks.append(ChoiceBlock.padded(down, 1, kd, np.ones((len(down), 1))))
        return Expansion(blocks, bad if lenient else None)

    def labels(self, batch: Batch) -> dict[str, np.ndarray]:
        return {"top": batch.columns[0] == self.n}

    def state_rewards(self, batch: Batch) -> dict[str, np.ndarray]:
        return {"dist": (self.n - batch.columns[0]).astype(float)}

    def action_rewards(self, batch, state, action) -> dict[str, np.ndarray]:
        return {"cost": np.where(action == 0, 1.0, 2.0) + batch.columns[0][state]}

    def error(self, message: str) -> Exception:
        return ModelError(message, source=self.source)


def reference(n: int, kind: str = "mdp", stop_at: int | None = None):
    """The walk explored state by state: (x of each state in order, rows per state as lists of
    (action, {succ: prob}))."""
    order, num = [0], {0: 0}
    rows = []
    queue = deque([0])
    while queue:
        x = queue.popleft()
        choices = []
        if x != stop_at:
            if x < n:
                choices.append(("up", [(x + 1, 0.5), (x, 0.5)]))
            if x > 0 and x % 3 == 0:
                choices.append(("down", [(x - 1, 1.0)]))
        if not choices:
            choices.append(("__deadlock__", [(x, 1.0)]))
        for _, entries in choices:
            for s, _p in entries:
                if s not in num:
                    num[s] = len(order)
                    order.append(s)
                    queue.append(s)
        dist = []
        for a, entries in choices:
            d: dict[int, float] = {}
            for s, p in entries:
                d[num[s]] = d.get(num[s], 0.0) + p
            dist.append((a, d))
        if kind == "dtmc" and len(dist) > 1:
            merged: dict[int, float] = {}
            for _, d in dist:
                for s, p in d.items():
                    merged[s] = merged.get(s, 0.0) + p / len(dist)
            dist = [("+".join(sorted({a for a, _ in dist}, key=["up", "down"].index)), merged)]
        rows.append(dist)
    return order, rows


def model_rows(m):
    out = []
    names = m.choice_names()
    for s in range(m.n_states):
        dist = []
        for c in m.choices_of(s):
            succ, prob = m.successors(c)
            assert list(succ) == sorted(succ)           # sorted, no duplicates
            dist.append((names[c], dict(zip(succ.tolist(), prob.tolist()))))
        out.append(dist)
    return out


def same(a, b) -> None:
    for name in ("row_starts", "indptr", "succ", "prob", "choice_action", "initial_states"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.action_names == b.action_names
    assert np.array_equal(a.valuations.values, b.valuations.values)
    assert set(a.labels) == set(b.labels) and all(np.array_equal(a.labels[k], b.labels[k]) for k in a.labels)
    for d in ("state_rewards", "action_rewards"):
        ra, rb = getattr(a, d), getattr(b, d)
        assert set(ra) == set(rb) and all(np.array_equal(ra[k], rb[k]) for k in ra)
    assert a.deadlocks_fixed == b.deadlocks_fixed


@pytest.mark.parametrize("kind", ["mdp", "dtmc"])
@pytest.mark.parametrize("strategy", ["layered", "box"])
def test_the_walk_is_the_reference_model(kind, strategy):
    n = 10
    m, stats = explore(Walk(n, kind=kind), strategy=strategy)
    assert stats.strategy == strategy
    order, rows = reference(n, kind)
    assert m.valuations.column("x").tolist() == order
    assert model_rows(m) == rows
    assert m.labels["top"].tolist() == [x == n for x in order]
    assert m.state_rewards["dist"].tolist() == [float(n - x) for x in order]
    assert m.initial_states.tolist() == [0] and m.labels["init"].sum() == 1
    assert m.valuations.definitions["N"] == str(n)


def test_deadlocks_get_a_self_loop_or_are_refused_alike():
    for strategy in ("layered", "box"):
        m, _ = explore(Walk(9, stop_at=7), strategy=strategy)
        order, rows = reference(9, stop_at=7)
        assert model_rows(m) == rows and m.deadlocks_fixed == (order.index(7),)
        assert m.labels["deadlock"].sum() == 1
    msgs = set()
    for strategy in ("layered", "box"):
        with pytest.raises(ModelError, match="has no enabled command: a deadlock") as err:
            explore(Walk(9, stop_at=7), deadlocks="error", strategy=strategy)
        msgs.add(str(err.value))
    assert len(msgs) == 1 and "x=7, y=0" in msgs.pop()


@pytest.mark.parametrize("pads", [0, 2, 4])
def test_keys_of_several_words_give_the_same_model(pads):
    g = Walk(200, pads=pads)
    assert g.encoding.words == {0: 1, 2: 2, 4: 4}[pads]   # 8 + 2 + 41 bits, then 41 a word
    a, sa = explore(g, strategy="layered")
    c, _ = explore(Walk(200, pads=pads))
    same(a, c)
    assert sa.words == g.encoding.words
    ref, _ = explore(Walk(200), strategy="layered")
    for name in ("row_starts", "indptr", "succ", "prob", "choice_action"):
        assert np.array_equal(getattr(a, name), getattr(ref, name)), name
    for i in range(pads):
        assert a.valuations.column(f"p{i}").tolist() == [12345 + i] * a.n_states


def test_the_box_on_keys_of_several_words(monkeypatch):
    # (a box small enough for the box strategy never needs two words of 62 bits: with words
    # of 8 bits it does)
    monkeypatch.setattr(encoding_module, "WORD_BITS", 8)
    g = Walk(200, kind="dtmc")
    assert g.encoding.words == 2
    a, sa = explore(g, strategy="layered")
    b, sb = explore(Walk(200, kind="dtmc"), strategy="box")
    assert (sa.strategy, sb.strategy, sa.index) == ("layered", "box", "hash-wide")
    same(a, b)
    order, rows = reference(200, "dtmc")
    assert model_rows(b) == rows


def test_auto_switches_to_the_box_on_a_deep_narrow_model_only():
    _, deep = explore(Walk(3000))
    assert deep.strategy == "box" and deep.layers == explorer_module.BOX_MIN_LAYERS
    _, shallow = explore(Walk(60))
    assert shallow.strategy == "layered"


def test_errors_only_for_reachable_states_and_the_same_in_both_strategies():
    # y stays 0: states with y = 2 are in the box but never reached
    quiet = Walk(300, poison={(5, 2), (299, 3)}, unsure={(7, 1)})
    a, sa = explore(quiet, strategy="box")
    assert sa.strategy == "box"
    same(a, explore(Walk(300), strategy="layered")[0])
    msgs = set()
    for strategy in ("layered", "box", "auto"):
        with pytest.raises(ModelError, match="poisoned state") as err:
            explore(Walk(300, poison={(250, 0), (40, 0), (41, 2)}), strategy=strategy)
        msgs.add(str(err.value))
    assert msgs == {"walk.toy: poisoned state (x=40, y=0)"}     # the first in exploration order


def test_too_many_lenient_failures_fall_back_to_the_layered_search(monkeypatch):
    monkeypatch.setattr(explorer_module, "LENIENT_RETRIES", 2)
    g = Walk(50, unsure={(1, 1), (2, 1), (3, 1), (4, 1)})     # all unreachable
    m, stats = explore(g, strategy="box")
    assert stats.strategy == "layered"
    same(m, explore(Walk(50), strategy="layered")[0])


def test_the_state_limit_is_the_same_error_in_both_strategies():
    msgs = set()
    for strategy in ("layered", "box"):
        with pytest.raises(StateLimitError, match="more than 20 reachable states") as err:
            explore(Walk(100), limit=20, strategy=strategy)
        msgs.add(str(err.value))
    assert len(msgs) == 1
    assert explore(Walk(100), limit=101)[0].n_states == 101


def test_terminal_states_are_not_expanded():
    def stop(batch):
        return batch.columns[0] >= 4
    for strategy in ("layered", "box"):
        m, _ = explore(Walk(20), terminal=stop, strategy=strategy)
        assert m.valuations.column("x").tolist() == [0, 1, 2, 3, 4]
        assert m.choice_names()[-1] == "__terminal__" and m.successors(m.n_choices - 1)[0].tolist() == [4]


@pytest.mark.parametrize("numpy_bfs", [True, False])
def test_the_box_search_in_numpy_and_in_scipy(monkeypatch, numpy_bfs):
    monkeypatch.setattr(explorer_module, "_scipy_loaded", lambda: not numpy_bfs)
    ref, _ = explore(Walk(300, kind="dtmc"), strategy="layered")
    m, stats = explore(Walk(300, kind="dtmc"), strategy="box")
    assert stats.strategy == "box"
    same(ref, m)


def test_the_numpy_search_is_scipys_breadth_first_order():
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import breadth_first_order

    rng = np.random.default_rng(5)
    for n in (1, 2, 30, 400):
        deg = rng.integers(0, 4, n)
        indptr = np.concatenate([[0], np.cumsum(deg)])
        indices = rng.integers(0, n, int(deg.sum()))      # repeats and self-loops too
        want = breadth_first_order(csr_array((np.ones(len(indices)), indices, indptr), shape=(n, n)),
                                   0, directed=True, return_predecessors=False)
        assert explorer_module._bfs_numpy(indptr, indices, 0, n).tolist() == want.tolist()
    assert explorer_module._bfs_numpy(np.array([0, 1, 1]), np.array([1]), 0, 0) is None


def test_small_chunks_give_the_same_model(monkeypatch):
    ref, _ = explore(Walk(40, kind="dtmc"), strategy="layered")
    monkeypatch.setattr(explorer_module, "CHUNK", 3)
    monkeypatch.setattr(explorer_module, "PROBE", 2)
    for strategy in ("layered", "box"):
        m, stats = explore(Walk(40, kind="dtmc"), strategy=strategy)
        same(ref, m)
        assert stats.chunks > 10


# ----------------------------------------------------------------- encoding
def test_the_encoding_packs_first_fit_and_round_trips():
    vs = [Variable("a", 0, 2 ** 40), Variable("b", -3, 3), Variable("c", 0, 2 ** 30),
          Variable("d", 0, 1, True), Variable("e", 5, 5), Variable("f", 0, 2 ** 21)]
    enc = Encoding(vs)
    assert enc.bits.tolist() == [41, 3, 31, 1, 0, 22]
    assert enc.word.tolist() == [0, 0, 1, 0, 0, 1]     # c does not fit beside a and b: word 1
    assert enc.words == 2 and enc.total_bits == 98
    rng = np.random.default_rng(3)
    cols = [rng.integers(v.low, v.high + 1, 500) for v in vs]
    keys = enc.encode(cols)
    assert keys.shape == (500, 2) and (keys >= 0).all()
    for i, v in enumerate(vs):
        got = enc.column(keys, i)
        assert got.tolist() == (cols[i].astype(bool) if v.is_bool else cols[i]).tolist()
    assert enc.describe(keys[0]) == ", ".join(
        f"{v.name}={('true' if cols[i][0] else 'false') if v.is_bool else int(cols[i][0])}"
        for i, v in enumerate(vs))
    with pytest.raises(ValueError, match="needs 63 bits"):
        Encoding([Variable("big", 0, 2 ** 62 + 5)])


def test_box_numbers_are_lexicographic_and_invert():
    enc = Encoding([Variable("x", 1, 3), Variable("b", 0, 1, True), Variable("z", -1, 0)])
    assert enc.box_size == 12
    keys = enc.box_keys(0, 12)
    vals = enc.values(keys).tolist()
    assert vals == sorted(vals) and len({tuple(v) for v in vals}) == 12
    assert enc.box_index(keys).tolist() == list(range(12))
    assert enc.box_keys_of(np.array([11, 0])).tolist() == keys[[11, 0]].tolist()


# ------------------------------------------------------------------ indices
@pytest.mark.parametrize("kind", ["dense", "hash", "wide"])
def test_indices_number_new_keys_in_order_of_first_appearance(kind):
    rng = np.random.default_rng(11)
    idx = {"dense": lambda: DenseIndex(12), "hash": lambda: HashIndex(3),
           "wide": lambda: WideHashIndex(3, 3)}[kind]()
    ref: dict = {}
    for _ in range(30):
        n = int(rng.integers(1, 400))
        if kind == "wide":
            keys = rng.integers(0, 6, size=(n, 3))
            keys[:, 1] <<= 40
        else:
            keys = rng.integers(0, 1 << 12, size=n)
        keys[rng.integers(0, n, size=n // 3)] = keys[0]       # duplicates
        before = len(ref)
        ids, new = idx.get_or_add(keys, before)
        expect_new = []
        for k in map(lambda r: tuple(np.atleast_1d(r).tolist()), keys):
            if k not in ref:
                ref[k] = len(ref)
                expect_new.append(k)
        assert [tuple(np.atleast_1d(r).tolist()) for r in new] == expect_new
        assert ids.tolist() == [ref[tuple(np.atleast_1d(r).tolist())] for r in keys]
        look = idx.lookup(keys)
        assert look.tolist() == ids.tolist()
    unknown = (np.full((4, 3), 5) if kind == "wide" else np.array([4095, 4094, 4093, 4092]))
    got = idx.lookup(unknown)
    for k, i in zip(unknown, got.tolist()):
        assert i == ref.get(tuple(np.atleast_1d(k).tolist()), -1)


def test_first_copies_without_an_ordered_write():
    from ltlmdp.explore.index import _first_of_each

    pos = np.arange(6)
    # keys a b a c b a: winners as an in-order write gives them, and as another order might
    assert _first_of_each(np.array([0, 1, 0, 3, 1, 0]), pos, 6).tolist() == [1, 1, 0, 1, 0, 0]
    assert _first_of_each(np.array([5, 4, 5, 3, 4, 5]), pos, 6).tolist() == [1, 1, 0, 1, 0, 0]
