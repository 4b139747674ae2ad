"""The reachability engine (:func:`checker.reach.reachability`): one entry, its methods
agreeing with each other and with a linear program, sound bounds, policies that attain
the values, and ``--ltl`` and ``--prop`` giving the same values and bounds.

* Every method (``policy``, ``topological``, ``interval``, ``auto``), maximum and
  minimum, on random MDPs and Markov chains: the graph-decided sets of
  :func:`checker.graph.prob01` against a brute-force fixpoint, the values against an
  LP (HiGHS), every method's bounds around the LP's value and overlapping each other's.
* ``policy=True``: the induced chain of the returned policy attains the values (a
  dense solve), for every method.
* The one certification and the one iteration cap: a perturbed solution gets a wider
  certified δ whose bounds still overlap the exact solution's; policy iteration
  stopped after one step is still sound.
* ``ltlmdp check --ltl`` and ``--prop`` on the shared reference set: the same calls to
  the engine and identical values and bounds, around the exact answer.
"""

from __future__ import annotations

import contextlib
import io
import json
from fractions import Fraction

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

import checker.reach as reach
from benchmarks.instances import random_labelled_mdp
from checker.graph import prob01
from ltlmdp.cli import main
from ltlmdp.mdp import MDP
from test_checker_common import random_model


def _models():
    """Small random MDPs (with end components, unreachable parts, traps) and Markov chains."""
    for seed in range(25):
        rng = np.random.default_rng(seed)
        m, _, _ = random_model(rng, n=int(rng.integers(3, 12)), atoms=("a", "b"))
        yield f"mdp{seed}", m, m.labels["a"]
    for seed in range(8):
        m = random_labelled_mdp(int(np.random.default_rng(seed).integers(20, 60)), rng=seed,
                                actions=3, branching=2)
        yield f"trap{seed}", m, m.labels["a"]
    for seed in range(8):
        rng = np.random.default_rng(100 + seed)
        m, _, _ = random_model(rng, n=10, atoms=("a", "b"), max_choices=1)
        yield f"dtmc{seed}", m, m.labels["a"]


def _avoid_surely(m: MDP, target: np.ndarray) -> np.ndarray:
    """States from which some scheduler never enters *target* (a loop over states)."""
    z = ~target.copy()
    while True:
        keep = z.copy()
        for s in np.flatnonzero(z):
            rows = range(m.row_starts[s], m.row_starts[s + 1])
            keep[s] = any(z[m.succ[m.indptr[c]:m.indptr[c + 1]]].all() for c in rows)
        if np.array_equal(keep, z):
            return z
        z = keep


def _can_reach(m: MDP, target: np.ndarray) -> np.ndarray:
    out = target.copy()
    while True:
        nxt = out.copy()
        for c in range(m.n_choices):
            if out[m.succ[m.indptr[c]:m.indptr[c + 1]]].any():
                nxt[m.choice_state[c]] = True
        if np.array_equal(nxt, out):
            return out
        out = nxt


def _lp(m: MDP, target: np.ndarray, minimize: bool) -> np.ndarray:
    """The optimal reachability probabilities by a linear program: the least fixpoint of
    the maximum (minimise the sum over x >= P_c x), the greatest one of the minimum with
    the states that can avoid the target surely fixed to 0."""
    n = m.n_states
    fixed = {int(s): 1.0 for s in np.flatnonzero(target)}
    if minimize:
        fixed.update({int(s): 0.0 for s in np.flatnonzero(_avoid_surely(m, target))})
    rows = [c for c in range(m.n_choices) if int(m.choice_state[c]) not in fixed]
    a = sp.lil_array((len(rows), n))
    for i, c in enumerate(rows):
        a[i, m.choice_state[c]] -= 1.0
        for t, p in zip(m.succ[m.indptr[c]:m.indptr[c + 1]], m.prob[m.indptr[c]:m.indptr[c + 1]]):
            a[i, t] += p
    # maximum: x_s >= P_c x, i.e. P_c x - x_s <= 0; minimum: x_s <= P_c x
    a_ub = a.tocsr() if not minimize else -a.tocsr()
    bounds = [(fixed[s], fixed[s]) if s in fixed else (0.0, 1.0) for s in range(n)]
    res = linprog(np.ones(n) if not minimize else -np.ones(n), A_ub=a_ub if rows else None,
                  b_ub=np.zeros(len(rows)) if rows else None, bounds=bounds, method="highs")
    assert res.status == 0, res.message
    return res.x


def _induced(m: MDP, policy: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Probability of reaching *target* in the chain of the policy (dense solve)."""
    n = m.n_states
    p = np.zeros((n, n))
    for s in range(n):
        c = int(policy[s])
        for t, q in zip(m.succ[m.indptr[c]:m.indptr[c + 1]], m.prob[m.indptr[c]:m.indptr[c + 1]]):
            p[s, t] += q
    # states that reach the target in the chain's graph
    reach_ = target.copy()
    while True:
        nxt = reach_ | (p[:, reach_] > 0).any(axis=1)
        if np.array_equal(nxt, reach_):
            break
        reach_ = nxt
    x = np.where(target, 1.0, 0.0)
    tr = reach_ & ~target
    if tr.any():
        idx = np.flatnonzero(tr)
        a = np.eye(len(idx)) - p[np.ix_(idx, idx)]
        x[idx] = np.linalg.solve(a, p[np.ix_(idx, np.flatnonzero(target))].sum(axis=1))
    return x


@pytest.mark.parametrize("minimize", [False, True])
def test_methods_agree_with_a_linear_program_and_with_each_other(minimize):
    checked = 0
    for name, m, tgt in _models():
        want = _lp(m, tgt, minimize and m.n_choices != m.n_states)
        p0, p1 = prob01(m, tgt, minimize=minimize)
        # the graph sets against brute force
        if minimize and m.n_choices != m.n_states:
            assert np.array_equal(p0, _avoid_surely(m, tgt)), name
        else:
            assert np.array_equal(p0, ~_can_reach(m, tgt)), name
        assert np.allclose(want[p0], 0.0, atol=1e-9) and np.allclose(want[p1], 1.0, atol=1e-9), name
        results = {meth: reach.reachability(m, tgt, minimize=minimize, method=meth)
                   for meth in reach.METHODS}
        maybe = ~p0 & ~p1
        for meth, r in results.items():
            assert np.array_equal(r.prob0, p0) and np.array_equal(r.prob1, p1), (name, meth)
            assert np.all(r.values[p0] == 0.0) and np.all(r.values[p1] == 1.0)
            assert np.all(r.lower <= r.values) and np.all(r.values <= r.upper)
            assert np.all(r.lower[maybe] > 0.0) and np.all(r.upper[maybe] < 1.0), (name, meth)
            assert np.allclose(r.values, want, atol=1e-8), (name, meth)
            assert np.all(r.lower <= want + 1e-8) and np.all(r.upper >= want - 1e-8), (name, meth)
            assert r.method in ("policy", "topological", "interval")
            if meth != "auto":
                assert r.method == meth
        # sound bounds of every method contain the one true value: they overlap pairwise
        lo = np.max([r.lower for r in results.values()], axis=0)
        hi = np.min([r.upper for r in results.values()], axis=0)
        assert np.all(lo <= hi), name
        checked += int(maybe.any())
    assert checked >= 20


@pytest.mark.parametrize("method", reach.METHODS)
def test_the_policy_attains_the_values(method):
    """With policy=True the induced chain of the policy reaches the target with the
    values (maximum), and for the minimum the policy attains the minimum too."""
    for name, m, tgt in _models():
        for minimize in (False, True):
            r = reach.reachability(m, tgt, minimize=minimize, method=method, policy=True)
            pol = np.asarray(r.policy)
            assert np.all(m.choice_state[pol] == np.arange(m.n_states))
            got = _induced(m, pol, tgt)
            assert np.allclose(got[~tgt], r.values[~tgt], atol=1e-8), (name, method, minimize)


def test_a_markov_chain_has_one_answer():
    for name, m, tgt in _models():
        if m.n_choices != m.n_states:
            continue
        a, b = reach.reachability(m, tgt), reach.reachability(m, tgt, minimize=True)
        assert np.array_equal(a.values, b.values) and np.array_equal(a.lower, b.lower), name


def test_certification_widens_with_the_error_and_stays_sound():
    """One certification: the exact solution certifies within 1e-12, a solution off by
    1e-6 within about that (wider than 1e-7, its bounds still around the exact
    solution's), one off by 0.5 only with bounds that still hold the values."""
    m = random_labelled_mdp(200, rng=4, actions=3, branching=2)
    tgt = m.labels["a"]
    exact = reach.reachability(m, tgt, method="policy")
    p0, p1 = exact.prob0, exact.prob1
    maybe = ~p0 & ~p1
    ms = np.flatnonzero(maybe)
    m_idx = np.full(m.n_states, -1, dtype=np.int64)
    m_idx[ms] = np.arange(len(ms))
    mch = np.flatnonzero(maybe[m.choice_state])
    b, p, _ = reach._maybe_system(m, maybe, p1, mch, m_idx)
    grp = m_idx[m.choice_state[mch]]
    system = reach._System(b, p, grp, np.searchsorted(grp, np.arange(len(ms))))
    cur = np.searchsorted(mch, exact.policy[ms])
    v = exact.values[ms]
    terms = np.diff(m.indptr)[mch]
    d, lo, hi = reach._certify(system, v, cur, minimize=False, terms=terms)
    assert d <= 1e-12 and np.all(lo <= v) and np.all(v <= hi)
    # the exact solution's bounds hold the values: every other certificate overlaps them
    lo0, hi0 = exact.lower[ms], exact.upper[ms]
    rng = np.random.default_rng(0)
    off = np.clip(v + rng.uniform(-1e-6, 1e-6, len(v)), 0.0, 1.0)
    d, lo, hi = reach._certify(system, off, cur, minimize=False, terms=terms)
    assert 1e-7 <= d <= 1e-4 and np.all(lo <= hi0) and np.all(lo0 <= hi)
    d, lo, hi = reach._certify(system, np.clip(v + 0.5, 0.0, 1.0), cur, minimize=False,
                               terms=terms)
    assert d >= 0.1 and np.all(lo <= hi0) and np.all(lo0 <= hi)


def test_the_iteration_cap_keeps_the_bounds_sound(monkeypatch):
    monkeypatch.setattr(reach, "MAX_PI_ITERATIONS", 1)
    monkeypatch.setattr(reach, "WARM_SWEEPS", 0)   # (its first policy is often optimal)
    capped = 0
    for name, m, tgt in _models():
        for minimize in (False, True):
            want = _lp(m, tgt, minimize and m.n_choices != m.n_states)
            r = reach.reachability(m, tgt, minimize=minimize, method="policy")
            assert r.iterations <= 1
            assert np.all(r.lower <= want + 1e-8) and np.all(r.upper >= want - 1e-8), name
            capped += int(not np.allclose(r.values, want, atol=1e-8))
    assert capped > 0   # the cap did stop some before the optimum


def _rings(blocks: int, size: int, eps: float = 1e-3) -> MDP:
    """A chain of *blocks* rings of *size* states: each state walks to a neighbour, or
    leaves to a random state of the next ring (the goal after the last) or to a bad sink
    with *eps* each, or stays (a self-loop: every ring is an end component). The
    maximum of reaching the goal from ring b is exactly 2 ** -(blocks - b)."""
    rng = np.random.default_rng(0)
    n = blocks * size + 2
    goal, bad = n - 2, n - 1
    rs, ip, succ, prob = [0], [0], [], []
    for b in range(blocks):
        for i in range(size):
            s = b * size + i
            nxt = (b + 1) * size + int(rng.integers(size)) if b + 1 < blocks else goal
            w = (1 - 2 * eps) / 2
            succ += [b * size + (i - 1) % size, b * size + (i + 1) % size, nxt, bad]
            prob += [w, w, eps, eps]
            ip.append(len(succ))
            succ.append(s)
            prob.append(1.0)
            ip.append(len(succ))
            rs.append(rs[-1] + 2)
    return _with_sinks(rs, ip, succ, prob, goal, bad)


def _with_sinks(rs: list, ip: list, succ: list, prob: list, goal: int, bad: int) -> MDP:
    """The model of the rows so far (row starts, transition pointers, successors,
    probabilities) with its last two states, *goal* (labelled "goal") and *bad*,
    absorbing."""
    for s in (goal, bad):
        succ.append(s)
        prob.append(1.0)
        ip.append(len(succ))
        rs.append(rs[-1] + 1)
    return MDP.from_arrays(rs, ip, succ, prob, actions=["a"] * (len(ip) - 1),
                           labels={"goal": np.arange(bad + 1) == goal}, initial=0)


def test_end_components_give_up_interval_iteration_early():
    """Rings that are end components keep interval iteration's upper iterate at 1: each
    ring goes to policy iteration once the gap has not fallen for 100 steps, long
    before the step budget (also far from the goal, where the values are so small that
    the lower iterate stops moving at once), and the values are the exact ones."""
    blocks, size = 60, 20
    m = _rings(blocks, size)
    r = reach.reachability(m, m.labels["goal"])
    assert r.method == "topological" and r.iterations >= blocks
    assert r.sweeps <= blocks * 300 < blocks * reach.II_ITERATIONS
    exact = 2.0 ** -(blocks - np.arange(blocks * size) // size)
    assert np.allclose(r.values[:-2], exact, rtol=1e-9, atol=0)
    assert np.all(r.lower[:-2] <= exact * (1 + 1e-12)) and np.all(r.upper[:-2] >= exact * (1 - 1e-12))


def test_unknown_method_is_refused():
    m, _, _ = random_model(np.random.default_rng(0))
    with pytest.raises(ValueError, match="unknown reachability method 'vi'"):
        reach.reachability(m, m.labels["a"], method="vi")


# --------------------------------------------------------- --ltl and --prop
def _run(argv) -> dict:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(argv) == 0, argv
    return json.loads(buf.getvalue())


def _entries(shared, small: bool):
    entries = json.loads((shared / "manifest.json").read_text())
    return [e for e in entries if (e["states"] <= 30_000) == small]


def _same_engine(shared, entries, monkeypatch) -> tuple[int, int, int]:
    """Each entry's formula (the path of its PRISM property) as ``--ltl`` and as
    ``--prop``, for Pmax and Pmin: the engine calls of both (product states, target
    states, arguments, the method it used) and their answers. Returns how many runs had
    the same automaton, how many the same engine calls, and how many in all."""
    import checker.automaton as automaton

    calls: list[tuple] = []
    chosen: list[tuple] = []
    real, real_choose = reach.reachability, automaton.choose_automaton

    def spy(mdp, target, *, minimize=False, method="auto", policy=False):
        r = real(mdp, target, minimize=minimize, method=method, policy=policy)
        calls.append((mdp.n_states, int(np.count_nonzero(target)), minimize, method, policy,
                      r.method))
        return r

    def spy_choose(model, spec, **kw):
        c = real_choose(model, spec, **kw)
        # props names an atom by its PRISM text, "a" as 'a'; a compound like !"a" stays one atom
        aps = tuple(a[1:-1] if a[:1] == a[-1:] == "'" else a for a in c.automaton.aps)
        chosen.append((c.form, aps, np.asarray(c.automaton.delta).tolist(), c.automaton.n_pairs))
        return c

    monkeypatch.setattr(reach, "reachability", spy)
    monkeypatch.setattr(automaton, "choose_automaton", spy_choose)
    same = identical = total = 0
    for e in entries:
        model = str(shared / e["drn"])
        path = e["drn_property"].split("[", 1)[1].rsplit("]", 1)[0]
        for pmin in (False, True):
            calls.clear()
            chosen.clear()
            ltl = _run(["check", model, "--ltl", path, "--json"] + (["--pmin"] if pmin else []))
            prop = ("Pmin=? [" if pmin else "Pmax=? [") + path + "]"
            (res,) = _run(["check", model, "--prop", prop, "--json"])["properties"]
            key = "pmin" if pmin else "pmax"
            got = (res["value"], res["bounds"])
            want = (ltl[key], ltl[f"{key}_bounds"])
            assert len(chosen) == 2 and calls, (e["name"], pmin)
            n = len(calls) // 2
            total += 1
            if chosen[0] == chosen[1]:   # the same automaton: the same product, engine, answer
                same += 1
                assert calls[:n] == calls[n:] and len(calls) == 2 * n, (e["name"], pmin, calls)
            if calls[:n] == calls[n:] and len(calls) == 2 * n:
                identical += 1
                assert got == want, (e["name"], pmin, got, want)
            else:   # another automaton (props merged a propositional subformula into one atom)
                assert chosen[0] != chosen[1] and any("'" in a for a in chosen[1][1]), e["name"]
                assert got[1][0] <= want[1][1]
                assert want[1][0] <= got[1][1], (e["name"], pmin, got, want)
            if not pmin:   # around the exact answer
                exact = float(Fraction(e["pmax_exact"]))
                lo, hi = want[1]
                assert lo <= exact <= hi, e["name"]
    return same, identical, total


def test_ltl_and_prop_run_the_same_engine_on_the_shared_set(bench_data, monkeypatch):
    entries = _entries(bench_data, small=True)
    assert len(entries) >= 20
    same, identical, total = _same_engine(bench_data, entries, monkeypatch)
    # the strict case (the same automaton, hence the same product) is met, and every other
    # run is one where props merged a propositional subformula into one atom
    assert same > 0 and identical >= same, (same, identical, total)


@pytest.mark.slow
def test_ltl_and_prop_run_the_same_engine_on_the_larger_shared_models(bench_data,
                                                                      monkeypatch):
    entries = _entries(bench_data, small=False)
    assert entries
    same, identical, total = _same_engine(bench_data, entries, monkeypatch)
    assert identical >= same


def test_the_warm_policy_keeps_states_whose_greedy_rows_never_leave_on_the_proper_one():
    # one state: a loop of cost 1 (looks cheaper than leaving at 100 for 99 steps of value
    # iteration from 0) and a row that leaves at cost 100; then a second state that leaves
    # at once under both rows, where the greedy row is taken
    P = sp.csr_array(np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))
    system = reach._System(np.array([1.0, 100.0, 5.0, 3.0]), P, np.array([0, 0, 1, 1]),
                           np.array([0, 2]))
    proper = np.array([1, 2])
    assert reach._warm_policy(system, proper, True, 50).tolist() == [1, 3]
    assert reach._warm_policy(system, proper, True, 0).tolist() == [1, 2]
    # for the maximum the greedy loop is kept out the same way
    system = system._replace(b=np.array([0.0, 0.5, 0.2, 0.3]))
    assert reach._warm_policy(system, proper, False, 50).tolist() == [1, 3]


def test_rmin_with_a_cheap_looking_loop_is_the_cost_of_leaving(monkeypatch):
    from checker.rewards import reachability_reward
    from ltlmdp.mdp import MDPBuilder

    monkeypatch.setattr(reach, "BIG_COMPONENT", 1)   # policy iteration on the whole system

    b = MDPBuilder()
    b.add_states(2)
    b.add_choice(0, "loop", {0: 1.0})
    b.add_choice(0, "go", {1: 1.0})
    b.add_choice(1, "x", {1: 1.0})
    m = b.build()
    r = reachability_reward(m, np.array([False, True]), np.array([1.0, 100.0, 0.0]),
                            minimize=True)
    assert r.method == "policy"
    assert r.values[0] == 100.0 and r.lower[0] <= 100.0 <= r.upper[0]


def _deep_chain(n: int, p: float, ring: int = 1) -> MDP:
    """A Markov chain of *n* states in groups of *ring*: state s moves on (to the next
    group's first state, the goal after the last) with *p*, to a bad sink with
    ``(1 - p) / 2`` and to the next state of its own group with the rest (a cycle of
    *ring* states: one component per group). The probability of the goal from the
    start of group g of G is ``(2p / (1 + p)) ** (G - g)``."""
    goal, bad = n, n + 1
    rs, ip, succ, prob = [0], [0], [], []
    for s in range(n):
        g, i = divmod(s, ring)
        nxt = (g + 1) * ring if (g + 1) * ring < n else goal
        stay = g * ring + (i + 1) % ring
        succ += [nxt, bad, stay]
        prob += [p, (1 - p) / 2, (1 - p) / 2]
        ip.append(len(succ))
        rs.append(rs[-1] + 1)
    return _with_sinks(rs, ip, succ, prob, goal, bad)


@pytest.mark.parametrize("ring", [1, 5, reach.CHAIN_TINY + 1])
def test_a_deep_chain_of_tiny_components_is_solved_at_once(ring):
    """A Markov chain whose maybe states lie in thousands of layers of tiny components goes
    to one solve of all of them ("policy"), with the topological method's values and
    exact bounds; with a component larger than CHAIN_TINY it stays layered."""
    groups = 600
    m = _deep_chain(groups * ring, 0.97, ring)
    r = reach.reachability(m, m.labels["goal"])
    layered = reach.reachability(m, m.labels["goal"], method="topological")
    assert r.method == ("topological" if ring > reach.CHAIN_TINY else "policy")
    starts = np.arange(groups) * ring
    q = 2 * 0.97 / (1 + 0.97)
    exact = q ** (groups - np.arange(groups))
    for res in (r, layered):
        assert np.allclose(res.values[starts], exact, rtol=1e-11, atol=0)
        assert np.all(res.lower[starts] <= exact * (1 + 1e-12))
        assert np.all(res.upper[starts] >= exact * (1 - 1e-12))
    assert np.allclose(r.values, layered.values, rtol=1e-11, atol=1e-300)
