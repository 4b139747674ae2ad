"""Correctness of the fast paths added for large instances (issue 8): each one
against the straightforward computation it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from ltlmdp.io.drn import _fallback_numbers, read_drn


def _tokens(texts: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    buf = b" ".join(texts) + b"\n"
    ts, pos = [], 0
    for t in texts:
        ts.append(pos)
        pos += len(t) + 1
    ts = np.array(ts, dtype=np.int64)
    te = ts + np.array([len(t) for t in texts], dtype=np.int64)
    return np.frombuffer(buf, dtype=np.uint8), ts, te


@pytest.mark.parametrize("seed", range(4))
def test_fallback_numbers_grouped_equals_float(seed):
    rng = np.random.default_rng(seed)
    pool = [repr(float(x)).encode() for x in rng.random(20)]
    pool += [b"1e-3", b"2.5E+0", b"0.19999999999999996", b"0.123456789012345678901234",
             b"7", b"0.3333333333333333", b"1.0000000000000002"]
    texts = [pool[i] for i in rng.integers(0, len(pool), 500)]
    buf, ts, te = _tokens(texts)
    got = _fallback_numbers(buf, ts, te)
    assert got is not None
    assert got.tolist() == [float(t) for t in texts]


def test_fallback_numbers_rejects_a_non_number_among_many():
    texts = [b"0.19999999999999996"] * 100 + [b"zz"]
    buf, ts, te = _tokens(texts)
    assert _fallback_numbers(buf, ts, te) is None


def test_drn_with_many_long_decimals_reads_exact_doubles():
    rng = np.random.default_rng(7)
    n = 200
    lines = ["@type: MDP", "@nr_states", str(n), "@model"]
    expect = []
    for s in range(n):
        lines.append(f"state {s}" + (" init" if s == 0 else ""))
        p = float(rng.choice([0.1, 0.2, 1 / 3, 0.7]))
        q = 1.0 - p
        lines += ["\taction a", f"\t\t{s} : {p!r}", f"\t\t{(s + 1) % n} : {q!r}"]
        expect += [p, q]
    m = read_drn("\n".join(lines) + "\n")
    assert m.prob.tolist() == expect


# ------------------------------------------------------------------ product
from test_product import explicit_product, random_automaton, random_mdp  # noqa: E402

from ltlmdp.product import build_product  # noqa: E402


def _canonical(prod):
    """The product as a set of ((s, q), choice origin, ((s', q'), p) ...) rows, numbering-free."""
    pm = prod.mdp
    pair = list(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()))
    rows = set()
    for p in range(prod.n_states):
        for c in pm.choices_of(p):
            succ, prob = pm.successors(c)
            rows.add((pair[p], int(prod.choice_origin[c]),
                      tuple((pair[t], x) for t, x in zip(succ.tolist(), prob.tolist()))))
    return pair[0], rows


@pytest.mark.parametrize("method", ["full", "bfs"])
@pytest.mark.parametrize("seed", range(20))
def test_product_methods_match_explicit_construction(seed, method):
    rng = np.random.default_rng(100 + seed)
    m = random_mdp(rng, int(rng.integers(1, 40)))
    aut = random_automaton(rng, int(rng.integers(1, 7)))
    prod = build_product(m, aut, method=method)
    order, edges = explicit_product(m, aut)
    pair = list(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()))
    assert sorted(pair) == sorted(order) and pair[0] == order[0]
    want = {((s, q), c, tuple((tgt, p) for tgt, p in row))
            for (s, q), crow in edges.items() for c, row in crow}
    assert _canonical(prod)[1] == want
    assert np.array_equal(prod.index(prod.state_mdp, prod.state_aut), np.arange(prod.n_states))
    for i, pr in enumerate(prod.pairs):
        assert np.array_equal(pr.fin, aut.pairs[i].fin[prod.state_aut])
    if prod.mdp.succ is m.succ:  # isomorphic to the model: its numbering and its arrays
        assert np.array_equal(prod.state_mdp, np.arange(m.n_states))
        return
    # breadth-first numbering: graph distances from the initial state never decrease
    from scipy.sparse import csgraph

    d = csgraph.shortest_path(_state_graph(prod.mdp), indices=0, unweighted=True)
    assert np.all(np.diff(d) >= 0)


def _state_graph(mdp):
    import scipy.sparse as sp

    src = mdp.choice_state[mdp.transition_source]
    return sp.csr_array((np.ones(len(src)), (src, mdp.succ)), shape=(mdp.n_states,) * 2)


def test_product_methods_agree_on_a_gridworld():
    from ltlmdp.automata.translate import translate
    from ltlmdp.logic import parse
    from ltlmdp.models.gridworld import gridworld

    m = gridworld(12)
    aut = translate(parse("GF A & GF B & G !C"), degeneralize=True)
    a = build_product(m, aut, method="full")
    b = build_product(m, aut, method="bfs")
    assert _canonical(a) == _canonical(b)


# ------------------------------------------------------------------ graph
from checker import graph as G  # noqa: E402


@pytest.mark.parametrize("seed", range(10))
def test_segment_argmin_equals_the_sorting_version(seed):
    rng = np.random.default_rng(seed)
    sizes = rng.integers(1, 5, 50)
    group = np.repeat(np.arange(50), sizes)
    key = rng.integers(0, 4, len(group)).astype(float)
    key[rng.random(len(key)) < 0.1] = np.inf
    allowed = rng.random(len(key)) < 0.7
    fast = G.group_argmin(key, group, 50, allowed)
    # the generic path: the same groups, not contiguous any more after a permutation of ids
    perm = rng.permutation(50)
    slow = G.group_argmin(key, perm[group], 50, allowed)
    assert np.array_equal(fast, slow[perm])
    for g in range(50):
        idx = np.flatnonzero((group == g) & allowed)
        want = -1 if len(idx) == 0 else int(idx[np.argmin(key[idx])])
        assert fast[g] == want


@pytest.mark.parametrize("seed", range(10))
def test_bfs_depth_equals_unweighted_shortest_paths(seed):
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    rng = np.random.default_rng(seed)
    n = 60
    m = rng.integers(0, 150)
    g = sp.csr_array((np.ones(m), (rng.integers(0, n, m), rng.integers(0, n, m))), shape=(n, n))
    d = csgraph.shortest_path(g, indices=0, unweighted=True)
    want = np.where(np.isfinite(d), d, -1).astype(np.int64)
    assert np.array_equal(G._bfs_depth(g, 0), want)
