"""Graph analysis: SCCs against networkx, MECs and Prob0/Prob1 sets against brute force."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from checker import (
    attractor_distance,
    bottom_sccs,
    mec_decomposition,
    prob0a,
    prob0e,
    prob1a,
    prob1e,
    sccs,
    state_graph,
)
from ltlmdp import MDPBuilder
from test_checker_common import random_model


def _nx_graph(m):
    g = nx.DiGraph()
    g.add_nodes_from(range(m.n_states))
    for c in range(m.n_choices):
        s = int(m.choice_state[c])
        for t in m.successors(c)[0].tolist():
            g.add_edge(s, t)
    return g


def _partition(labels):
    out = {}
    for i, l in enumerate(labels.tolist()):
        out.setdefault(l, set()).add(i)
    return {frozenset(v) for v in out.values()}


@pytest.mark.parametrize("seed", range(15))
def test_sccs_and_bottom_sccs_match_networkx(seed):
    m, _, _ = random_model(np.random.default_rng(seed), n=10)
    g = _nx_graph(m)
    n, labels = sccs(m)
    want = {frozenset(c) for c in nx.strongly_connected_components(g)}
    assert _partition(labels) == want and n == len(want)
    n2, labels2, is_bottom = bottom_sccs(state_graph(m))
    cond = nx.condensation(g)
    want_bottom = {frozenset(cond.nodes[c]["members"]) for c in cond if cond.out_degree(c) == 0}
    got_bottom = {frozenset(np.flatnonzero(labels2 == k).tolist()) for k in np.flatnonzero(is_bottom)}
    assert got_bottom == want_bottom


def _is_ec(m, states: frozenset) -> bool:
    if not states:
        return False
    allowed = {}
    for s in states:
        cs = [c for c in m.choices_of(s) if set(m.successors(c)[0].tolist()) <= states]
        if not cs:
            return False
        allowed[s] = cs
    g = nx.DiGraph()
    g.add_nodes_from(states)
    for s, cs in allowed.items():
        for c in cs:
            for t in m.successors(c)[0].tolist():
                g.add_edge(s, t)
    return nx.is_strongly_connected(g)


def _brute_mecs(m, restrict):
    cand = [s for s in range(m.n_states) if restrict[s]]
    ecs = [frozenset(c) for r in range(1, len(cand) + 1) for c in itertools.combinations(cand, r)
           if _is_ec(m, frozenset(c))]
    return {e for e in ecs if not any(e < f for f in ecs)}


@pytest.mark.parametrize("seed", range(20))
def test_mec_decomposition_matches_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    m, _, _ = random_model(rng, n=6, max_choices=2)
    restrict = rng.random(m.n_states) < 0.8 if seed % 2 else np.ones(m.n_states, dtype=bool)
    dec = mec_decomposition(m, restrict)
    got = {frozenset(dec.members(k).tolist()) for k in range(dec.n_mecs)}
    assert got == _brute_mecs(m, restrict)
    # internal choices: exactly the choices staying inside their MEC
    for c in range(m.n_choices):
        s = int(m.choice_state[c])
        k = dec.mec_of_state[s]
        inside = k >= 0 and set(m.successors(c)[0].tolist()) <= set(dec.members(k).tolist())
        assert bool(dec.choices[c]) == inside


def _policies(m):
    return itertools.product(*[list(m.choices_of(s)) for s in range(m.n_states)])


def _chain_reach(m, pol, target):
    """Per state of the chain of *pol*: can it reach target; does it reach it w.p. 1."""
    g = nx.DiGraph()
    g.add_nodes_from(range(m.n_states))
    for s, c in enumerate(pol):
        if not target[s]:
            for t in m.successors(c)[0].tolist():
                g.add_edge(s, t)
    can = {s for s in range(m.n_states) if any(target[t] for t in nx.descendants(g, s) | {s})}
    sure = {s for s in range(m.n_states) if all(t in can for t in nx.descendants(g, s) | {s})}
    return can, sure


@pytest.mark.parametrize("seed", range(12))
def test_prob01_sets_match_brute_force_over_policies(seed):
    rng = np.random.default_rng(200 + seed)
    m, _, _ = random_model(rng, n=5, max_choices=2)
    target = rng.random(m.n_states) < 0.3
    n = m.n_states
    some_pos = np.zeros(n, bool)
    some_one = np.zeros(n, bool)
    some_zero = np.zeros(n, bool)
    all_one = np.ones(n, bool)
    for pol in _policies(m):
        can, sure = _chain_reach(m, pol, target)
        can_m = np.array([s in can for s in range(n)])
        sure_m = np.array([s in sure for s in range(n)])
        some_pos |= can_m
        some_one |= sure_m
        some_zero |= ~can_m
        all_one &= sure_m
    assert np.array_equal(prob0a(m, target), ~some_pos)
    assert np.array_equal(prob1e(m, target), some_one)
    assert np.array_equal(prob0e(m, target), some_zero)
    assert np.array_equal(prob1a(m, target), all_one)


def test_attractor_distance_on_a_line():
    b = MDPBuilder()
    s = list(b.add_states(4))
    for i in range(3):
        b.add_choice(s[i], "right", {s[i + 1]: 0.5, s[i]: 0.5})
        b.add_choice(s[i], "stay", {s[i]: 1.0})
    b.add_choice(s[3], "stay", {s[3]: 1.0})
    m = b.build()
    target = np.array([False, False, False, True])
    assert attractor_distance(m, target).tolist() == [3, 2, 1, 0]
    only_stay = np.array([c % 2 == 1 for c in range(m.n_choices)])
    assert attractor_distance(m, target, choices=only_stay).tolist() == [-1, -1, -1, 0]
    assert attractor_distance(m, target, restrict=np.array([True, False, True, True])).tolist() == [-1, -1, 1, 0]


def test_reachable_against_networkx():
    """Forward reachability (all choices, and one policy's rows) against networkx."""
    import networkx as nx

    from checker.graph import reachable
    from ltlmdp.util import reachable_nodes

    rng = np.random.default_rng(7)
    for _ in range(20):
        m, _, _ = random_model(rng, n=int(rng.integers(2, 15)))
        start = int(rng.integers(m.n_states))
        rows = m.row_starts[:-1] + (rng.random(m.n_states) * np.diff(m.row_starts)).astype(np.int64)
        mask = np.zeros(m.n_choices, dtype=bool)
        mask[rows] = True
        for choices in (None, mask):
            g = nx.DiGraph()
            g.add_nodes_from(range(m.n_states))
            for c in range(m.n_choices):
                if choices is None or choices[c]:
                    g.add_edges_from((int(m.choice_state[c]), int(t)) for t in m.successors(c)[0])
            want = np.zeros(m.n_states, dtype=bool)
            want[[start, *nx.descendants(g, start)]] = True
            np.testing.assert_array_equal(reachable(m, start, choices=choices), want)
            adj = nx.to_scipy_sparse_array(g, nodelist=range(m.n_states), format="csr")
            np.testing.assert_array_equal(reachable_nodes(adj, [start]), want)


def _chains(n_chains: int = 1000, length: int = 30):
    """Chains whose states move on or straight to the target T, each with probability 1/2
    (or stay); the last state of two chains in three reaches T or a dead end d: prob1e
    peels those chains one state per round from the end, the others stay."""
    from ltlmdp.mdp import MDP

    n = n_chains * length
    T, d = n, n + 1
    succ, prob, indptr, rows = [], [], [0], [0]
    for c in range(n_chains):
        for j in range(length):
            s = c * length + j
            if j < length - 1:
                succ += [s + 1, T]
            else:
                succ += [T, d] if c % 3 else [T]
            prob += [0.5, 0.5] if len(succ) - indptr[-1] == 2 else [1.0]
            indptr.append(len(succ))
            succ.append(s)           # and a self-loop: stay
            prob.append(1.0)
            indptr.append(len(succ))
            rows.append(len(indptr) - 1)
    for s in (T, d):
        succ.append(s)
        prob.append(1.0)
        indptr.append(len(succ))
        rows.append(len(indptr) - 1)
    return MDP.from_arrays(rows, indptr, succ, prob, labels={"t": np.arange(n + 2) == T})


def test_prob1e_on_compacted_submodels_matches_the_plain_fixpoint(monkeypatch):
    """prob1e compacts its rounds to the remaining states once they have halved: the same
    answer as the fixpoint on the whole model (30 rounds here, 667 states out per round)."""
    import checker.graph as graph
    from checker.graph import _submodel, can_reach, choices_inside, prob1e

    compactions = []
    real = graph._submodel
    monkeypatch.setattr(graph, "_submodel", lambda *a: compactions.append(1) or real(*a))
    m = _chains()
    target = m.labels["t"]
    u = can_reach(m, target)
    rounds = 0
    while True:  # the plain nested fixpoint
        rounds += 1
        r = can_reach(m, target, choices=choices_inside(m, u), restrict=u) & u
        if np.array_equal(r, u):
            break
        u = r
    assert rounds > 20
    got = prob1e(m, target)
    assert np.array_equal(got, u) and compactions
    safe = (np.arange(m.n_states - 2) // 30) % 3 == 0
    assert got[:-2].tolist() == safe.tolist() and got[-2] and not got[-1]
    keep = np.zeros(m.n_states, dtype=bool)
    keep[::2] = True
    sub, ids = _submodel(m, keep, choices_inside(m, keep))
    assert np.array_equal(ids, np.flatnonzero(keep)) and sub.n_states == len(ids)


def _ragged_model(rng, n: int):
    """Arrays of an MDP (graph only) with states without choices and choices without
    transitions, also at the very end: the edge cases of the segment reductions."""
    from ltlmdp.mdp import MDP

    rows = np.concatenate(([0], np.cumsum(rng.integers(0, 3, n))))
    lens = rng.integers(0, 3, rows[-1])
    if len(lens) and rng.random() < 0.5:
        lens[-1] = 0
    indptr = np.concatenate(([0], np.cumsum(lens)))
    succ = rng.integers(0, n, indptr[-1])
    return MDP(row_starts=rows, indptr=indptr, succ=succ, prob=np.ones(len(succ)),
               choice_action=np.zeros(rows[-1], dtype=np.int32), action_names=("a",),
               labels={}, initial=0)


def test_segment_helpers_match_their_plain_definitions():
    """The per-transition masks, segment counts and segment ORs built without int64
    temporaries equal np.repeat / a plain loop, with empty segments anywhere."""
    from checker.graph import _by_transition, _by_transition_of_state, _choice_any, \
        _segment_counts, _spread

    rng = np.random.default_rng(11)
    for _ in range(400):
        m = _ragged_model(rng, int(rng.integers(1, 9)))
        per_choice = rng.random(m.n_choices) < rng.random()
        per_state = rng.random(m.n_states) < rng.random()
        trans = rng.random(m.n_transitions) < 0.5
        lens = np.diff(m.indptr)
        assert np.array_equal(_by_transition(m, per_choice), np.repeat(per_choice, lens))
        t_start = m.indptr[m.row_starts]
        assert np.array_equal(_by_transition_of_state(m, per_state),
                              np.repeat(per_state, np.diff(t_start)))
        assert np.array_equal(_spread(per_choice, m.indptr), np.repeat(per_choice, lens))
        want_any = [bool(trans[m.indptr[c]:m.indptr[c + 1]].any()) for c in range(m.n_choices)]
        assert _choice_any(m, trans).tolist() == want_any
        got = _segment_counts(trans, m.indptr, np.empty(m.n_choices, dtype=np.int32))
        assert got.dtype == np.int32
        assert got.tolist() == [int(trans[m.indptr[c]:m.indptr[c + 1]].sum())
                                for c in range(m.n_choices)]


@pytest.mark.parametrize("block", [None, 3])
def test_forward_graph_and_submodel_match_a_plain_construction(monkeypatch, block):
    """The state graph of the kept transitions (plus the extra node) and the compacted
    sub-model have exactly the edges of a per-transition loop, also when the successors
    are copied in blocks that split states and choices."""
    import checker.graph as graph

    if block is not None:
        monkeypatch.setattr(graph, "_BLOCK", block)
    rng = np.random.default_rng(12)
    for _ in range(150):
        m = _ragged_model(rng, int(rng.integers(1, 9)))
        n = m.n_states
        keep = rng.random(m.n_transitions) < 0.6
        extra = rng.random(n) < 0.4
        src = np.repeat(np.arange(n), np.diff(m.indptr[m.row_starts]))
        for k in (None, keep):
            for x in (None, extra):
                g = graph._forward(m, k, int8=True, extra=x)
                want = [[] for _ in range(n + (x is not None))]
                for t in range(m.n_transitions):
                    if k is None or k[t]:
                        want[src[t]].append(int(m.succ[t]))
                if x is not None:
                    for s in np.flatnonzero(x):
                        want[s].append(n)
                got = [g.indices[g.indptr[i]:g.indptr[i + 1]].tolist() for i in range(g.shape[0])]
                assert got == want
        states = rng.random(n) < 0.6
        ok = graph.choices_inside(m, states, rng.random(m.n_choices) < 0.7)
        sub, ids = graph._submodel(m, states, ok)
        assert ids.tolist() == np.flatnonzero(states).tolist()
        new = {int(s): i for i, s in enumerate(ids)}
        want_rows = [[[new[int(t)] for t in m.successors(c)[0]] for c in range(m.row_starts[s],
                      m.row_starts[s + 1]) if ok[c]] for s in ids]
        got_rows = [[sub.successors(c)[0].tolist() for c in range(sub.row_starts[i],
                     sub.row_starts[i + 1])] for i in range(sub.n_states)]
        assert got_rows == want_rows and sub.succ.dtype == np.int32
        assert np.all(sub.prob > 0)
