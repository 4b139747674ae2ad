"""The product construction against a plain explicit one on random inputs."""

import numpy as np
import pytest

from ltlmdp.automata.rabin import RabinAutomaton
from ltlmdp.errors import LabelError, StateLimitError
from ltlmdp.mdp import MDP
from ltlmdp.product import build_product, concat_ranges, state_letters


def random_mdp(rng, n, aps=("a", "b")) -> MDP:
    counts = rng.integers(1, 4, size=n)
    row_starts = np.concatenate([[0], np.cumsum(counts)])
    nc = int(row_starts[-1])
    lens = rng.integers(1, min(n, 3) + 1, size=nc)
    indptr = np.concatenate([[0], np.cumsum(lens)])
    succ = np.concatenate([rng.choice(n, size=k, replace=False) for k in lens])
    raw = rng.random(indptr[-1]) + 0.1
    prob = raw / np.repeat(np.add.reduceat(raw, indptr[:-1]), lens)
    labels = {a: rng.random(n) < 0.4 for a in aps}
    return MDP.from_arrays(row_starts, indptr, succ, prob, labels=labels,
                           initial=int(rng.integers(n)),
                           actions=[f"x{i % 3}" for i in range(nc)])


def random_automaton(rng, nq, aps=("a", "b")) -> RabinAutomaton:
    table = rng.integers(0, nq, size=(nq, 2 ** len(aps)))
    pairs = [(rng.random(nq) < 0.3, [rng.random(nq) < 0.5]) for _ in range(2)]
    return RabinAutomaton.from_table(aps, table, int(rng.integers(nq)), pairs)


def explicit_product(m: MDP, aut: RabinAutomaton):
    """Reference: a dictionary-based search, entering-label convention."""
    letters = state_letters(m, aut.aps)
    start = (m.initial, int(aut.delta[aut.initial, letters[m.initial]]))
    index = {start: 0}
    order = [start]
    edges = {}
    k = 0
    while k < len(order):
        s, q = order[k]
        rows = []
        for c in m.choices_of(s):
            succ, prob = m.successors(c)
            row = []
            for t, p in zip(succ.tolist(), prob.tolist()):
                tgt = (t, int(aut.delta[q, letters[t]]))
                if tgt not in index:
                    index[tgt] = len(order)
                    order.append(tgt)
                row.append((tgt, p))
            rows.append((c, row))
        edges[(s, q)] = rows
        k += 1
    return order, edges


@pytest.mark.parametrize("seed", range(25))
def test_product_matches_explicit_construction(seed):
    rng = np.random.default_rng(seed)
    m = random_mdp(rng, int(rng.integers(1, 25)))
    aut = random_automaton(rng, int(rng.integers(1, 6)))
    prod = build_product(m, aut)
    order, edges = explicit_product(m, aut)
    got = list(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()))
    assert sorted(got) == sorted(order)
    assert got[0] == order[0] and prod.initial == 0
    pm = prod.mdp
    for p, (s, q) in enumerate(got):
        rows = edges[(s, q)]
        assert list(prod.choice_origin[pm.row_starts[p]:pm.row_starts[p + 1]]) == [c for c, _ in rows]
        for c_prod, (c, row) in zip(pm.choices_of(p), rows):
            succ, prob = pm.successors(c_prod)
            want = [(prod.index(*tgt), pr) for tgt, pr in row]
            assert list(zip(succ.tolist(), prob.tolist())) == want
            assert pm.choice_names()[c_prod] == m.choice_names()[c]
    for i, pair in enumerate(prod.pairs):
        assert np.array_equal(pair.fin, aut.pairs[i].fin[prod.state_aut])
        assert np.array_equal(pair.inf[0], aut.pairs[i].inf[0][prod.state_aut])
    for a in m.labels:
        assert np.array_equal(pm.labels[a], m.labels[a][prod.state_mdp])


def test_index_maps_back_and_reports_unreachable():
    rng = np.random.default_rng(3)
    m = random_mdp(rng, 12)
    aut = random_automaton(rng, 4)
    prod = build_product(m, aut)
    ids = prod.index(prod.state_mdp, prod.state_aut)
    assert np.array_equal(ids, np.arange(prod.n_states))
    reached = set(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()))
    missing = [(s, q) for s in range(12) for q in range(4) if (s, q) not in reached]
    for s, q in missing:
        assert prod.index(s, q) == -1


def test_unknown_label_is_named():
    rng = np.random.default_rng(0)
    m = random_mdp(rng, 4, aps=("goal",))
    aut = random_automaton(rng, 2, aps=("gaol",))
    with pytest.raises(LabelError, match="'gaol'.*did you mean 'goal'"):
        build_product(m, aut)


def test_state_limit():
    rng = np.random.default_rng(1)
    m = random_mdp(rng, 40)
    aut = random_automaton(rng, 5)
    with pytest.raises(StateLimitError):
        build_product(m, aut, limit=3)


def test_concat_ranges():
    starts, lens = np.array([5, 0, 9]), np.array([2, 0, 3])
    assert concat_ranges(starts, lens).tolist() == [5, 6, 9, 10, 11]
    assert concat_ranges(np.array([1]), np.array([0])).tolist() == []


def _chain_to_goal(initial: int = 0) -> MDP:
    """0 -> {1, 2}, 1 -> goal 3 or back to 0, 2 -> 3; goal 3 absorbing (labelled 'a')."""
    from ltlmdp.mdp import MDPBuilder

    b = MDPBuilder()
    b.add_states(4)
    b.declare_label("a")
    b.label(3, "a")
    b.add_choice(0, "x", {1: 0.5, 2: 0.5})
    b.add_choice(0, "y", {2: 1.0})
    b.add_choice(1, "x", {3: 0.25, 0: 0.75})
    b.add_choice(2, "x", {3: 1.0})
    b.add_choice(3, "x", {3: 1.0})
    b.set_initial(initial)
    return b.build()


@pytest.mark.parametrize("method", ["full", "bfs"])
def test_product_isomorphic_to_the_model_shares_its_arrays(method):
    from ltlmdp.automata.translate import translate

    m = _chain_to_goal()
    aut = translate("F a")
    prod = build_product(m, aut, method=method)
    # one pair per model state: the model's own numbering and arrays, nothing copied
    assert prod.n_states == m.n_states and prod.initial == 0
    assert prod.mdp.succ is m.succ and prod.mdp.prob is m.prob and prod.mdp.indptr is m.indptr
    assert prod.state_mdp.tolist() == [0, 1, 2, 3]
    assert prod.choice_origin.tolist() == list(range(m.n_choices))
    # the same product as the explicit construction
    order, edges = explicit_product(m, aut)
    pair = list(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()))
    assert sorted(pair) == sorted(order) and pair[0] == order[0]
    got = set()
    for p in range(prod.n_states):
        for c in prod.mdp.choices_of(p):
            succ, pr = prod.mdp.successors(c)
            got.add((pair[p], int(prod.choice_origin[c]),
                     tuple((pair[t], x) for t, x in zip(succ.tolist(), pr.tolist()))))
    assert got == {(sq, c, tuple(row)) for sq, crow in edges.items() for c, row in crow}
    for i, pr in enumerate(prod.pairs):
        assert np.array_equal(pr.fin, aut.pairs[i].fin[prod.state_aut])
        assert all(np.array_equal(x, y[prod.state_aut]) for x, y in zip(pr.inf, aut.pairs[i].inf))
    from checker.maxprob import max_probability

    assert abs(max_probability(prod).pmax - 1.0) < 1e-12


def test_product_not_shared_when_the_initial_state_is_not_first():
    from ltlmdp.automata.translate import translate

    m = _chain_to_goal(initial=1)
    prod = build_product(m, translate("F a"))
    assert prod.mdp.succ is not m.succ          # copied, breadth-first from state 1
    assert prod.initial == 0 and prod.state_mdp[0] == 1
    assert prod.n_states == m.n_states


@pytest.mark.parametrize("method", ["full", "bfs"])
def test_product_with_as_many_pairs_as_states_but_not_one_each_is_not_shared(method):
    """3 pairs on a 3-state model: state 0 with both automaton states, state 2 in none
    (unreachable); the product must not be taken for the model itself."""
    from ltlmdp.automata.translate import translate
    from ltlmdp.mdp import MDPBuilder

    b = MDPBuilder()
    b.add_states(3)
    b.declare_label("a")
    b.label(1, "a")
    b.add_choice(0, "x", {1: 1.0})
    b.add_choice(1, "x", {0: 1.0})
    b.add_choice(2, "x", {2: 1.0})
    m = b.build()
    aut = translate("F a")
    prod = build_product(m, aut, method=method)
    assert prod.n_states == 3 and prod.mdp.succ is not m.succ
    assert sorted(prod.state_mdp.tolist()) == [0, 0, 1]
    order, edges = explicit_product(m, aut)
    pair = list(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()))
    assert sorted(pair) == sorted(order) and pair[0] == order[0]


@pytest.mark.parametrize("initial", [[3, 0, 5], [0, 1], [2, 7, 4, 0]])
def test_full_and_bfs_products_agree_with_several_initial_states(initial):
    """The pair graph's search from an extra node (several initial pairs): the same pairs,
    the initial ones first in the model's order, as the breadth-first construction."""
    from ltlmdp.automata.translate import translate
    from ltlmdp.models.gridworld import gridworld

    g = gridworld(6)
    m = MDP.from_arrays(g.row_starts, g.indptr, g.succ, g.prob, actions=g.choice_action,
                        action_names=g.action_names, labels=dict(g.labels),
                        initial_states=initial)
    aut = translate("GF A & G !C", degeneralize=True)
    a = build_product(m, aut, method="full")
    b = build_product(m, aut, method="bfs")
    k = len(initial)
    for p in (a, b):
        assert p.state_mdp[:k].tolist() == initial
        assert p.mdp.initial_states.tolist() == list(range(k))
    pa = sorted(zip(a.state_mdp.tolist(), a.state_aut.tolist()))
    assert pa == sorted(zip(b.state_mdp.tolist(), b.state_aut.tolist()))
    assert a.mdp.n_transitions == b.mdp.n_transitions and a.n_states == b.n_states


def _pair_graph_shape(m, aut):
    """The automaton state per model state by the full pair graph (None: not isomorphic)."""
    from ltlmdp import product as P

    letters = state_letters(m, aut.aps)
    s0 = np.asarray(m.initial_states, dtype=np.int64)
    q0 = aut.delta[aut.initial, letters[s0]].astype(np.int64)
    keys, _, _ = P._reachable_full(m, aut.delta, letters, s0, q0)
    return P._shape_states(m, aut.n_states, keys), letters, int(q0[0])


def _absorbing_goal_chain(rng, n, p_back):
    """A chain 0 -> 1 -> ... -> n-1 with random jumps back; the last state is an absorbing
    goal labelled 'a' (so ``F a`` gives a product isomorphic to the model), plus a few
    random 'b' labels."""
    from ltlmdp.mdp import MDPBuilder

    b = MDPBuilder()
    b.add_states(n)
    b.declare_label("a")
    b.declare_label("b")
    b.label(n - 1, "a")
    for s in rng.choice(n, size=n // 3, replace=False).tolist():
        b.label(s, "b")
    for s in range(n - 1):
        back = int(rng.integers(0, s + 1))
        row = {s + 1: 1.0 - p_back, back: p_back} if back != s + 1 else {s + 1: 1.0}
        b.add_choice(s, "x", row)
    b.add_choice(n - 1, "x", {n - 1: 1.0})
    return b.build()


@pytest.mark.parametrize("seed", range(12))
def test_tree_shape_agrees_with_the_pair_graph(seed):
    """The breadth-first-tree test of isomorphism (pointer jumping, then every transition
    checked) gives the pair graph's answer: the same automaton state per model state when
    the product is the model, None when it is not (random models and automata, mostly
    not isomorphic; chains to an absorbing goal under F a, isomorphic, deep enough for
    many rounds of pointer jumping)."""
    from ltlmdp import product as P
    from ltlmdp.automata.translate import translate

    rng = np.random.default_rng(seed)
    cases = []
    for nq in (1, 2, 3):
        m = random_mdp(rng, int(rng.integers(2, 30)))
        cases.append((m, random_automaton(rng, nq)))
    n = int(rng.integers(50, 3000))
    cases.append((_absorbing_goal_chain(rng, n, 0.0 if seed % 3 == 0 else 0.3), translate("F a")))
    cases.append((_absorbing_goal_chain(rng, n, 0.3), translate("F b")))
    cases.append((_absorbing_goal_chain(rng, n, 0.3), translate("G !b")))
    isomorphic = 0
    for m, aut in cases:
        want, letters, q0 = _pair_graph_shape(m, aut)
        if m.initial != 0 or len(m.initial_states) != 1:
            assert P._tree_shape(m, aut.delta, letters, q0) is None
            continue
        got = P._tree_shape(m, aut.delta, letters, q0)
        if want is None:
            assert got is None
        else:
            isomorphic += 1
            assert got is not None and np.array_equal(got, want)
            prod = build_product(m, aut)
            assert prod.mdp.succ is m.succ and np.array_equal(prod.state_aut, want)
    assert isomorphic >= 1   # (the chain under F a at least)


def test_tree_shape_checks_transitions_block_by_block(monkeypatch):
    """A disagreement on the very last transition, checked in blocks of 7 transitions,
    is still found (the product is then not taken for the model)."""
    from ltlmdp import product as P
    from ltlmdp.automata.translate import translate
    from ltlmdp.mdp import MDPBuilder

    monkeypatch.setattr(P, "TREE_SHAPE_BLOCK", 7)
    n = 60
    b = MDPBuilder()
    b.add_states(n)
    b.declare_label("a")
    b.label(n - 1, "a")
    for s in range(n - 1):
        b.add_choice(s, "x", {s + 1: 1.0})
    b.add_choice(n - 1, "x", {0: 1.0})       # back from the goal: (0, q_after_a) too
    m = b.build()
    aut = translate("F a")
    want, letters, q0 = _pair_graph_shape(m, aut)
    assert want is None
    assert P._tree_shape(m, aut.delta, letters, q0) is None
    prod = build_product(m, aut)
    assert prod.n_states == 2 * n - 1 and prod.mdp.succ is not m.succ
