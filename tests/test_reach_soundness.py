"""The bounds of the reachability engine are proven, and the exact fallback.

* Every method, maximum and minimum, without the exact solve: the bounds hold the exact
  value of the model as read (its float probabilities as rationals, each choice divided
  by their exact sum) at every state,
  against an oracle written here (every memoryless policy evaluated in Fractions), on
  random MDPs and Markov chains and on ill-conditioned families: rings whose exits have
  probability 2^-k (expected time 2^k), long rings, chains, end components among the
  maybe states, and haddad-monmege (QComp), built to defeat value iteration.
* The exact fallback (:mod:`checker.exact`): haddad-monmege's ``P=? [F "Target"]`` is
  0.7 with tight bounds for N = 20, 100, 300 through the command line, and its
  expected steps equal QComp's exact references; the limits stop a solve honestly.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import checker.exact as exact
import checker.reach as reach
from clirun import run_cli
from ltlmdp.errors import SolverError
from ltlmdp.mdp import MDP
from ltlmdp.prism import read_prism
from test_checker_common import random_model

HM = Path(__file__).parent / "data" / "qcomp-dtmc" / "haddad-monmege"


# ------------------------------------------------------------------ the oracle
def _rows(m: MDP, c: int) -> list[tuple[int, Fraction]]:
    """Choice *c* of the model as read: its float probabilities as rationals, divided by
    their exact sum (a distribution)."""
    lo, hi = int(m.indptr[c]), int(m.indptr[c + 1])
    ps = [Fraction(float(p)) for p in m.prob[lo:hi]]
    total = sum(ps, Fraction(0))
    return [(int(t), p / total) for t, p in zip(m.succ[lo:hi], ps)]


def _gauss(a: list[list[Fraction]], b: list[Fraction]) -> list[Fraction]:
    """Dense Gauss-Jordan elimination in Fractions."""
    n = len(b)
    a = [row[:] + [b[i]] for i, row in enumerate(a)]
    for col in range(n):
        piv = next(r for r in range(col, n) if a[r][col] != 0)
        a[col], a[piv] = a[piv], a[col]
        p = a[col][col]
        a[col] = [x / p for x in a[col]]
        for r in range(n):
            if r != col and a[r][col] != 0:
                f = a[r][col]
                a[r] = [x - f * y for x, y in zip(a[r], a[col])]
    return [a[i][n] for i in range(n)]


def _chain_value(m: MDP, policy: list[int], target: np.ndarray) -> list[Fraction]:
    """The exact probability of reaching *target* in the chain of *policy* (a choice row
    per state), from the float probabilities taken as rationals."""
    n = m.n_states
    succ = [_rows(m, policy[s]) for s in range(n)]
    good = set(np.flatnonzero(target).tolist())
    while True:   # the states that reach the target (positive probabilities)
        more = {s for s in range(n) if s not in good and any(t in good for t, _ in succ[s])}
        if not more:
            break
        good |= more
    rest = [s for s in good if not target[s]]
    pos = {s: i for i, s in enumerate(rest)}
    a = [[Fraction(int(i == j)) for j in range(len(rest))] for i in range(len(rest))]
    b = [Fraction(0)] * len(rest)
    for s in rest:
        for t, p in succ[s]:
            if target[t]:
                b[pos[s]] += p
            elif t in pos:
                a[pos[s]][pos[t]] -= p
    x = _gauss(a, b) if rest else []
    out = [Fraction(int(bool(target[s]))) for s in range(n)]
    for s in rest:
        out[s] = x[pos[s]]
    return out


def _oracle(m: MDP, target: np.ndarray, minimize: bool) -> list[Fraction]:
    """The optimal reachability probability at every state: the best over all memoryless
    deterministic policies (they attain it, for the maximum and the minimum)."""
    n = m.n_states
    counts = np.diff(m.row_starts)
    total = int(np.prod(counts))
    assert total <= 5000, total
    best: list[Fraction] | None = None
    for code in range(total):
        policy, c = [], code
        for s in range(n):
            policy.append(int(m.row_starts[s]) + c % int(counts[s]))
            c //= int(counts[s])
        val = _chain_value(m, policy, target)
        if best is None:
            best = val
        else:
            best = [min(a, b) if minimize else max(a, b) for a, b in zip(best, val)]
    assert best is not None
    return best


def _assert_holds(r: reach.ReachResult, truth: list[Fraction], what) -> None:
    for s, x in enumerate(truth):
        lo, hi = Fraction(float(r.lower[s])), Fraction(float(r.upper[s]))
        assert lo <= x <= hi, (what, s, float(x), float(r.lower[s]), float(r.upper[s]))
        assert r.lower[s] <= r.values[s] <= r.upper[s], (what, s)


def _model(rows: list[list[dict[int, float]]], target: list[int]) -> tuple[MDP, np.ndarray]:
    """An MDP from its choices (one dict of successor -> probability per choice)."""
    rs, ip, succ, prob = [0], [0], [], []
    for choices in rows:
        for d in choices:
            succ += list(d)
            prob += list(d.values())
            ip.append(len(succ))
        rs.append(rs[-1] + len(choices))
    m = MDP.from_arrays(rs, ip, succ, prob, actions=["a"] * (len(ip) - 1), initial=0)
    tgt = np.zeros(len(rows), dtype=bool)
    tgt[target] = True
    return m, tgt


def _all_methods(m: MDP, tgt: np.ndarray, truth: dict[bool, list[Fraction]], name: str,
                 *, exact_solve: bool = False) -> None:
    for minimize, want in truth.items():
        for method in reach.METHODS:
            r = reach.reachability(m, tgt, minimize=minimize, method=method,
                                   exact=exact_solve)
            _assert_holds(r, want, (name, method, minimize))


# ------------------------------------------------------------- random models
def test_the_bounds_hold_the_exact_values_of_random_models():
    checked = 0
    for seed in range(60):
        rng = np.random.default_rng(1000 + seed)
        n = int(rng.integers(3, 8))
        m, _, _ = random_model(rng, n=n, atoms=("a", "b"), max_choices=2 if n > 5 else 3)
        if int(np.prod(np.diff(m.row_starts))) > 3000:
            continue
        tgt = m.labels["a"]
        truth = {False: _oracle(m, tgt, False), True: _oracle(m, tgt, True)}
        _all_methods(m, tgt, truth, f"random{seed}")
        checked += 1
    assert checked >= 40


def test_the_bounds_hold_with_exits_of_probability_two_to_the_minus_k():
    """A ring of 4 states that leaves only with probability 2^-k per step (1/4 of it to
    the target): the expected time is 2^k, the value 1/4 everywhere. Floating point
    proves tight bounds up to about k = 30; beyond, the bounds widen (to [0, 1] when
    nothing else is proven), and the exact solve gives 1/4 exactly."""
    for k in (4, 20, 30, 45, 60, 80):
        ex = 2.0 ** -k
        ring = [[{(i + 1) % 4: 1.0 - ex, 4: ex / 4, 5: 3 * ex / 4}] for i in range(4)]
        m, tgt = _model(ring + [[{4: 1.0}], [{5: 1.0}]], [4])
        want = [Fraction(1, 4)] * 4 + [Fraction(1), Fraction(0)]
        _all_methods(m, tgt, {False: want}, f"ring2^-{k}")
        r = reach.reachability(m, tgt)   # (tight: by floating point, else exactly)
        assert r.lower[0] <= 0.25 <= r.upper[0] and r.upper[0] - r.lower[0] <= 0.25e-9, k
        if k >= 60:
            assert r.method == "exact" and r.exact == "solved", k
            assert r.values[0] == r.lower[0] == r.upper[0] == 0.25, k


def test_the_bounds_hold_on_long_rings_and_chains():
    """A ring of 2,000 states leaving with 2^-12 per step (value 1/4 everywhere), and a
    chain of 300 states walking back and forth (gambler's ruin with 1/2: value
    (i + 1) / 301): slow to mix, exact answers known."""
    n = 2000
    ex = 2.0 ** -12
    ring = [[{(i + 1) % n: 1.0 - ex, n: ex / 4, n + 1: 3 * ex / 4}] for i in range(n)]
    m, tgt = _model(ring + [[{n: 1.0}], [{n + 1: 1.0}]], [n])
    for method in reach.METHODS:
        r = reach.reachability(m, tgt, method=method, exact=False)
        assert np.all(r.lower[:n] <= 0.25) and np.all(r.upper[:n] >= 0.25), method
        assert np.all(r.upper[:n] - r.lower[:n] <= 1e-9), method
    n = 300   # states 0..n-1 walk; n: the target, n + 1: the failure
    walk = [[{(i + 1 if i + 1 < n else n): 0.5, (i - 1 if i > 0 else n + 1): 0.5}] for i in range(n)]
    m, tgt = _model(walk + [[{n: 1.0}], [{n + 1: 1.0}]], [n])
    want = [Fraction(i + 1, n + 1) for i in range(n)]
    for method in reach.METHODS:
        r = reach.reachability(m, tgt, method=method, exact=False)
        lo = [Fraction(float(x)) for x in r.lower[:n]]
        hi = [Fraction(float(x)) for x in r.upper[:n]]
        assert all(a <= x <= b for a, x, b in zip(lo, want, hi)), method


def test_the_bounds_hold_with_end_components_among_the_maybe_states():
    """Rings that are end components (each state may stay, or walk on, or leave to the
    target or a failure with 2^-k), Pmax and Pmin: the upper bound of the maximum is
    proven on the quotient of the end components."""
    for k in (3, 10, 25):
        ex = 2.0 ** -k
        rows = []
        for i in range(3):
            rows.append([{i: 1.0},                                   # stay
                         {(i + 1) % 3: 1.0 - ex, 3: ex / 2, 4: ex / 2},   # walk or leave
                         {4: 0.5, 3: 0.25, (i + 2) % 3: 0.25}])     # risky
        m, tgt = _model(rows + [[{3: 1.0}], [{4: 1.0}]], [3])
        truth = {False: _oracle(m, tgt, False), True: _oracle(m, tgt, True)}
        _all_methods(m, tgt, truth, f"ec2^-{k}")
        # tight: in floating point while the expected time is small, else exactly
        r = reach.reachability(m, tgt, exact=k > 10)
        assert r.upper[0] - r.lower[0] <= 1e-9 * r.values[0], (k, r.lower[0], r.upper[0])


def test_the_bounds_hold_on_haddad_monmege_without_the_exact_solve():
    """Value iteration's adversary (QComp's haddad-monmege): the float answer is off,
    but its bounds hold the exact value; far enough (N = 100) nothing tight is proven
    in floating point and the bounds say so."""
    for n in (5, 20, 100):
        m = read_prism(HM / "haddad-monmege.pm", {"N": n, "p": 0.7})
        tgt = np.asarray(m.labels["Target"])
        s = m.initial
        # from x = N the walk returns to N unless 2^-(N-1) wins on either side, so the
        # value there is p (as read: the float 0.7; the rows sum to 1 exactly); the
        # oracle where it is small enough to run
        want = _exact_reach(m, tgt)[s] if n <= 20 else Fraction(0.7)
        assert want == Fraction(0.7)
        for method in reach.METHODS:
            r = reach.reachability(m, tgt, method=method, exact=False)
            assert Fraction(float(r.lower[s])) <= want <= Fraction(float(r.upper[s])), (n, method)
            if n == 5:
                assert r.upper[s] - r.lower[s] <= 1e-12, method


def _exact_reach(m: MDP, tgt: np.ndarray) -> list[Fraction]:
    """A Markov chain's exact reachability probabilities (the oracle's one policy)."""
    return _chain_value(m, [int(c) for c in m.row_starts[:-1]], tgt)


# ----------------------------------------------------------- the exact solve
def test_haddad_monmege_is_exactly_the_reference_through_the_command_line():
    ref = json.loads((HM / "index.json").read_text())
    cases = {}
    for f in ref["files"]:
        for inst in f["open-parameter-values"]:
            n = next(v["value"] for v in inst["values"] if v["name"] == "N")
            cases[n] = {r["property"]: r["value"] for r in inst["results"]}
    assert set(cases) == {20, 100, 300}
    for n, results in sorted(cases.items()):
        argv = ["check", str(HM / "haddad-monmege.pm"), "--const", f"N={n},p=0.7", "--prop",
                'P=? [F "Target"]', "--json"]
        rc, out, err = run_cli(argv)
        assert rc == 0, err
        (p,) = json.loads(out)["properties"]
        want = float(results["target"])
        lo, hi = p["bounds"]
        assert abs(p["value"] - want) <= 1e-12 and lo <= want <= hi and hi - lo <= 1e-12, (n, p)
        rc, out, err = run_cli(["check", str(HM / "haddad-monmege.pm"), "--const",
                                f"N={n},p=0.7", "--ltl", 'F "Target"', "--json"])
        assert rc == 0, err
        d = json.loads(out)
        assert d["method"] == "exact" and d["exact"] == "solved", (n, d["method"], d["exact"])
        assert d["pmax_bounds"][0] <= want <= d["pmax_bounds"][1]


def test_the_expected_steps_of_haddad_monmege_are_exact():
    """``solve_exact`` as the expected-reward objective will use it: ``(I - P) x = 1`` over
    the states that are not done, equal to QComp's exact references."""
    ref = json.loads((HM / "index.json").read_text())
    for f in ref["files"]:
        for inst in f["open-parameter-values"]:
            n = next(v["value"] for v in inst["values"] if v["name"] == "N")
            want = next(r["value"] for r in inst["results"] if r["property"] == "exp_steps")
            m = read_prism(HM / "haddad-monmege.pm", {"N": n, "p": 0.7})
            done = np.asarray(m.labels["Done"])
            ms = np.flatnonzero(~done)
            p = sp.csr_array(m.matrix)[ms][:, ms]
            x = exact.solve_exact(p, [1.0] * len(ms))
            assert x[int(np.searchsorted(ms, m.initial))] == want, n


def test_solve_exact_against_dense_elimination():
    rng = np.random.default_rng(7)
    for trial in range(30):
        k = int(rng.integers(1, 12))
        rows, cols, vals = [], [], []
        b = []
        for i in range(k):
            deg = int(rng.integers(1, 4))
            w = rng.random(deg + 1)
            w /= w.sum()
            for j in range(deg):
                rows.append(i)
                cols.append(int(rng.integers(0, k)))   # (repeated columns are summed)
                vals.append(float(w[j]))
            b.append(float(w[deg]))
        p = sp.csr_array((vals, (rows, cols)), shape=(k, k))
        p.sum_duplicates()
        raw = sp.csr_array((np.array(vals), np.array(cols), np.searchsorted(rows, np.arange(k + 1))),
                           shape=(k, k))
        a = [[Fraction(int(i == j)) for j in range(k)] for i in range(k)]
        for i, j, v in zip(rows, cols, vals):
            a[i][j] -= Fraction(v)
        want = _gauss(a, [Fraction(x) for x in b])
        assert exact.solve_exact(raw, b) == want, trial
        v, lo, hi = exact.float_bounds(want)
        assert all(Fraction(float(a_)) <= x <= Fraction(float(c)) for a_, x, c in zip(lo, want, hi))
        assert all(hi_ <= np.nextafter(v_, np.inf) and lo_ >= np.nextafter(v_, -np.inf)
                   for v_, lo_, hi_ in zip(v, lo, hi))


def test_policy_iteration_exact_against_every_policy():
    for seed in range(20):
        rng = np.random.default_rng(300 + seed)
        m, _, _ = random_model(rng, n=6, atoms=("a", "b"), max_choices=3)
        tgt = m.labels["a"]
        for minimize in (False, True):
            want = _oracle(m, tgt, minimize)
            r = reach.reachability(m, tgt, minimize=minimize, exact=False)
            maybe = ~r.prob0 & ~r.prob1
            ms = np.flatnonzero(maybe)
            if not len(ms):
                continue
            m_idx = np.full(m.n_states, -1, dtype=np.int64)
            m_idx[ms] = np.arange(len(ms))
            mch = np.flatnonzero(maybe[m.choice_state])
            _b, p, _ = reach._maybe_system(m, maybe, r.prob1, mch, m_idx)
            b = [sum((Fraction(float(q)) for t, q in zip(m.succ[m.indptr[c]:m.indptr[c + 1]],
                                                         m.prob[m.indptr[c]:m.indptr[c + 1]])
                      if r.prob1[t]), Fraction(0)) for c in mch]
            diag = [sum((Fraction(float(q)) for q in m.prob[m.indptr[c]:m.indptr[c + 1]]),
                        Fraction(0)) for c in mch]   # (the rows normalised)
            grp = m_idx[m.choice_state[mch]]
            starts = np.searchsorted(grp, np.arange(len(ms)))
            cur = np.searchsorted(mch, r.policy[ms])
            x, pol, _it = exact.policy_iteration_exact(p, b, starts, cur, minimize=minimize,
                                                       diag=diag)
            assert x == [want[s] for s in ms], (seed, minimize)


def test_the_exact_limits_stop_a_solve_honestly(monkeypatch):
    p = sp.csr_array(np.array([[0.0, 0.5, 0.0], [0.25, 0.0, 0.5], [0.0, 0.5, 0.0]]))
    b = [0.5, 0.0, 0.25]
    assert exact.solve_exact(p, b) == [Fraction(7, 10), Fraction(2, 5), Fraction(9, 20)]
    for lim, what in ((exact.ExactLimits(unknowns=2), "unknowns"),
                      (exact.ExactLimits(fill=4), "fill"),
                      (exact.ExactLimits(bits=2), "bits"),
                      (exact.ExactLimits(work=10.0), "work")):
        with pytest.raises(exact.ExactLimitError, match=what):
            exact.solve_exact(p, b, limits=lim)
    with pytest.raises(SolverError, match="singular"):
        exact.solve_exact(sp.csr_array(np.array([[0.0, 1.0], [1.0, 0.0]])), [0.0, 0.0])
    # through the engine: too large to try, said so, and the float bounds stay sound
    m = read_prism(HM / "haddad-monmege.pm", {"N": 40, "p": 0.7})
    tgt = np.asarray(m.labels["Target"])
    monkeypatch.setattr(exact, "DEFAULT_LIMITS", exact.ExactLimits(unknowns=10))
    r = reach.reachability(m, tgt)
    assert r.exact.startswith("too large") and r.method != "exact", r.exact
    s = m.initial
    assert r.lower[s] <= 0.7 <= r.upper[s]


def test_the_exact_solve_of_an_mdp_gives_an_optimal_policy():
    """Pmax and Pmin of MDPs whose bounds floating point cannot make tight (exits of
    2^-70: 1 - 2^-70 is 1.0 in floating point, and the rows sum to 1 only once divided
    by their sums), solved exactly: the values are the oracle's and the policy attains
    them. For Pmax each state may also stay (an end component among the maybe states)."""
    ex = 2.0 ** -70
    for minimize in (False, True):
        rows = []
        for i in range(3):
            rows.append(([] if minimize else [{i: 1.0}])
                        + [{(i + 1) % 3: 1.0 - ex, 3: ex / 2, 4: ex / 2},
                           {(i + 1) % 3: 1.0 - ex, 3: ex / 4, 4: 3 * ex / 4}])
        m, tgt = _model(rows + [[{3: 1.0}], [{4: 1.0}]], [3])
        want = _oracle(m, tgt, minimize)
        assert want[0] == (Fraction(1, 4) if minimize else Fraction(1, 2))
        _all_methods(m, tgt, {minimize: want}, "2^-70")
        r = reach.reachability(m, tgt, minimize=minimize, policy=True)
        assert r.method == "exact" and r.exact == "solved", minimize
        _assert_holds(r, want, minimize)
        assert r.values[0] == float(want[0]) == r.lower[0] == r.upper[0]
        got = _chain_value(m, [int(c) for c in r.policy], tgt)
        assert got[:3] == want[:3], minimize
