"""Conformance suite of the discounted solvers: LP (cvxpy), policy iteration, value iteration.

Every method runs on the same cases (hand-made models with known answers,
seeded random sparse MDPs, hypothesis-drawn ones). The reference is policy
iteration's exact evaluation; each method must agree within its own stated
tolerance, and its policy, evaluated exactly, must be (eps-)optimal.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlmdp.errors import ModelError, ParameterError, PolicyError, SolverError
from ltlmdp.mdp import MDPBuilder
from synth.discounted import (
    DEFAULT_TOL,
    LP_START_SWEEPS,
    METHODS,
    STATUSES,
    bellman_residual,
    evaluate_policy,
    greedy_policy,
    random_mdp,
    solve_discounted,
)


def _scale(w, gamma):
    return max(1.0, float(np.max(np.abs(w))) / (1 - gamma))


def _value_tol(method, w, gamma):
    """The accuracy each method promises for its values."""
    if method == "vi":
        return DEFAULT_TOL["vi"] * _scale(w, gamma) / 2  # ||U - U*|| < eps / 2
    return 1e-9 * _scale(w, gamma)


def _two_state():
    b = MDPBuilder()
    s0, s1 = b.add_state(), b.add_state(labels=["g"])
    b.add_choice(s0, "stay", {s0: 1.0})
    b.add_choice(s0, "go", {s1: 1.0})
    b.add_choice(s1, "stay", {s1: 1.0})
    return b.build()


def _random_case(n, seed, gamma, locality=None):
    m = random_mdp(n, 4, 3, locality=locality, rng=seed)
    rng = np.random.default_rng(seed + 1000)
    w = np.where(m.labels["g"], 500.0, 0.0) - 500.0 * (rng.random(n) < 0.05)
    return m, w, gamma


CASES = {
    "random-50-g0.5": lambda: _random_case(50, 1, 0.5),
    "random-200-g0.9": lambda: _random_case(200, 2, 0.9),
    "random-300-g0.98-local": lambda: _random_case(300, 3, 0.98, locality=4),
    "random-100-g0.999": lambda: _random_case(100, 4, 0.999),
}


# --------------------------------------------------------------------- hand cases


@pytest.mark.parametrize("method", METHODS)
def test_two_state_known_answer(method):
    m = _two_state()
    w = np.array([0.0, 1.0])
    r = solve_discounted(m, w, 0.5, method=method)
    assert r.ok and r.method == method
    # U(s1) = 1 / (1 - 0.5) = 2, U(s0) = 0 + 0.5 * 2 = 1 (going beats staying at 0)
    np.testing.assert_allclose(r.values, [1.0, 2.0], atol=_value_tol(method, w, 0.5))
    assert r.policy.tolist() == [1, 2]
    assert r.policy.dtype == np.int64
    assert not r.values.flags.writeable and not r.policy.flags.writeable


def _tie_model():
    """State 0 has three choices: two identical ones (rows 0 and 1) and a worse one (row 2)."""
    b = MDPBuilder()
    s0, s1, s2 = b.add_state(), b.add_state(), b.add_state()
    b.add_choice(s0, "a", {s1: 0.5, s2: 0.5})
    b.add_choice(s0, "b", {s1: 0.5, s2: 0.5})
    b.add_choice(s0, "c", {s2: 1.0})
    b.add_choice(s1, "stay", {s1: 1.0})
    b.add_choice(s2, "stay", {s2: 1.0})
    return b.build(), np.array([0.0, 1.0, 0.0])


@pytest.mark.parametrize("method", METHODS)
def test_ties_take_the_lowest_index(method):
    m, w = _tie_model()
    a = solve_discounted(m, w, 0.9, method=method)
    b = solve_discounted(m, w, 0.9, method=method)
    assert a.policy[0] == 0
    np.testing.assert_array_equal(a.policy, b.policy)


def test_pi_keeps_the_current_choice_on_ties():
    m, w = _tie_model()
    r = solve_discounted(m, w, 0.9, method="pi", initial_policy=np.array([1, 3, 4]))
    assert r.policy[0] == 1  # equal to choice 0, so not switched
    r = solve_discounted(m, w, 0.9, method="pi", initial_policy=np.array([2, 3, 4]))
    assert r.policy[0] == 0  # strictly worse: switched to the lowest-index best


def test_greedy_policy_keeps_current_within_tolerance():
    m, w = _tie_model()
    u = evaluate_policy(m, w, 0.9, np.array([0, 3, 4]))
    assert greedy_policy(m, u, 0.9).tolist() == [0, 3, 4]
    assert greedy_policy(m, u, 0.9, current=np.array([1, 3, 4])).tolist() == [1, 3, 4]


# ----------------------------------------------------------------- random cases


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    m, w, gamma = CASES[request.param]()
    ref = solve_discounted(m, w, gamma, method="pi")
    assert ref.status == "optimal"
    return m, w, gamma, ref


@pytest.mark.parametrize("method", METHODS)
def test_methods_agree(case, method):
    m, w, gamma, ref = case
    r = solve_discounted(m, w, gamma, method=method)
    assert r.ok, r.status
    tol = _value_tol(method, w, gamma)
    np.testing.assert_allclose(r.values, ref.values, rtol=0, atol=tol)
    # the returned policy, evaluated exactly, is optimal (VI: eps-optimal)
    u = evaluate_policy(m, w, gamma, r.policy)
    eps = (DEFAULT_TOL["vi"] if method == "vi" else 1e-9) * _scale(w, gamma)
    assert np.all(u >= ref.values - eps)
    assert r.residual <= (DEFAULT_TOL["vi"] * _scale(w, gamma) if method == "vi"
                          else 1e-9 * _scale(w, gamma))
    assert r.residual == pytest.approx(bellman_residual(m, w, gamma, r.values), abs=1e-6)


def test_lp_greedy_policy_has_the_lp_value(case):
    m, w, gamma, ref = case
    r = solve_discounted(m, w, gamma, method="lp")
    assert r.lp_values is not None and r.lp_policy is not None
    scale = _scale(w, gamma)
    u = evaluate_policy(m, w, gamma, r.lp_policy)
    np.testing.assert_allclose(u, r.lp_values, rtol=0, atol=1e-6 * scale)
    # raw LP values against the exact optimum: Clarabel's accuracy
    np.testing.assert_allclose(r.lp_values, ref.values, rtol=0, atol=1e-6 * scale)
    assert r.lp_value_gap <= 1e-6 * scale
    # lp and pi report policies of equal value
    np.testing.assert_allclose(evaluate_policy(m, w, gamma, r.policy), ref.values,
                               rtol=0, atol=1e-9 * scale)


def test_lp_with_another_installed_solver():
    import cvxpy as cp

    if "HIGHS" not in cp.installed_solvers():
        pytest.skip("HiGHS is not installed for cvxpy")
    m, w, gamma = _random_case(80, 7, 0.95)
    ref = solve_discounted(m, w, gamma, method="pi")
    r = solve_discounted(m, w, gamma, method="lp", solver="highs")
    assert r.ok and r.solver == "HIGHS"
    np.testing.assert_allclose(r.values, ref.values, atol=1e-9 * _scale(w, gamma))


def test_clarabel_accuracy_on_10k_states():
    m, w, gamma = _random_case(10_000, 11, 0.98, locality=5)
    ref = solve_discounted(m, w, gamma, method="pi")
    r = solve_discounted(m, w, gamma, method="lp", solver="CLARABEL")
    assert r.ok
    rel = np.max(np.abs(r.lp_values - ref.values)) / np.max(np.abs(ref.values))
    assert rel <= 1e-6
    np.testing.assert_allclose(r.values, ref.values, atol=1e-9 * _scale(w, gamma))


def _trap_case():
    """A random model with absorbing good and bad traps (the harness's): their values are
    fixed by graph, w / (1 - gamma)."""
    from benchmarks.instances import random_labelled_mdp

    m = random_labelled_mdp(300, rng=4)
    w = np.where(m.labels["a"], 500.0, 0.0) - np.where(m.labels["b"], 500.0, 0.0)
    return m, w, 0.98


def test_lp_presolve_fixes_closed_sets_of_one_reward():
    from synth.discounted import lp_presolve

    m, w, gamma = _trap_case()
    fixed, values = lp_presolve(m, w, gamma)
    traps = m.labels["a"] | m.labels["b"]
    np.testing.assert_array_equal(fixed, traps)  # the others reach both kinds of trap
    np.testing.assert_array_equal(values[traps], w[traps] / (1 - gamma))
    ref = solve_discounted(m, w, gamma, method="pi")
    np.testing.assert_allclose(values[fixed], ref.values[fixed], rtol=1e-12)


def test_lp_reports_its_optimality_evidence_and_the_pi_cross_check():
    m, w, gamma = _trap_case()
    r = solve_discounted(m, w, gamma, method="lp")
    rep = r.summary()["lp"]
    assert rep["solver"] == "HIGHS-WARM" and rep["status"] == "optimal"  # auto's choice
    assert rep["simplex_iterations"] >= 0 and 0 <= rep["start_sweeps"] <= LP_START_SWEEPS
    assert rep["fixed_states"] == int((m.labels["a"] | m.labels["b"]).sum())
    assert rep["variables"] == m.n_states - rep["fixed_states"]
    assert rep["constraints"] == int((~(m.labels["a"] | m.labels["b"]))[m.choice_state].sum())
    assert 0 <= rep["duality_gap"] <= 1e-7 and 0 <= rep["primal_residual"] <= 1e-7
    assert 0 <= rep["dual_residual"] <= 1e-6
    assert rep["objective"] == pytest.approx(rep["dual_objective"], rel=1e-7)
    # the cross-check by policy iteration: the polished policy is PI's optimum
    ref = solve_discounted(m, w, gamma, method="pi")
    assert r.summary()["lp_value_gap"] == r.lp_value_gap <= 1e-6 * _scale(w, gamma)
    np.testing.assert_allclose(r.values, ref.values, rtol=0, atol=1e-9 * _scale(w, gamma))


@pytest.mark.parametrize("solver", ["HIGHS-IPM", "HIGHS-PDLP", "HIGHS-SIMPLEX", "HIGHS-WARM",
                                    "CLARABEL"])
def test_lp_with_each_highs_algorithm(solver):
    m, w, gamma = _random_case(120, 9, 0.95)
    ref = solve_discounted(m, w, gamma, method="pi")
    r = solve_discounted(m, w, gamma, method="lp", solver=solver)
    assert r.ok and r.solver == solver == r.summary()["lp"]["solver"]
    assert r.lp_value_gap <= 1e-6 * _scale(w, gamma)
    np.testing.assert_allclose(r.values, ref.values, rtol=0, atol=1e-9 * _scale(w, gamma))


def _scc_case(seed):
    """A random model of several strongly connected blocks in a chain (block k's choices
    reach blocks k and k + 1 only), with rewards of both signs: the LP's values must be
    the same whatever its solver and whatever the simplex starts from."""
    rng = np.random.default_rng(seed)
    blocks, size = 5, 40
    b = MDPBuilder()
    states = b.add_states(blocks * size)
    for s in states:
        k = s // size
        for _ in range(int(rng.integers(1, 4))):
            lo, hi = k * size, min((k + 2) * size, blocks * size)
            succ = rng.choice(np.arange(lo, hi), size=3, replace=False)
            p = rng.random(3) + 0.1
            b.add_choice(s, "a", dict(zip(succ.tolist(), (p / p.sum()).tolist())))
    w = np.where(rng.random(blocks * size) < 0.1, 500.0, 0.0) - 500.0 * (rng.random(blocks * size) < 0.05)
    return b.build(), w, 0.98


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_warm_simplex_pivots_to_the_optimum_from_a_poor_start(monkeypatch, seed):
    """Without value-iteration sweeps the dual simplex starts from the basis of the first
    choice of every state, which is not optimal here: it must pivot, by itself, to the
    optimum that Clarabel's LP and policy iteration find."""
    import checker.discounted as d  # (the engine synth.discounted imports)

    m, w, gamma = _scc_case(seed)
    scale = _scale(w, gamma)
    ref = solve_discounted(m, w, gamma, method="pi")
    first = evaluate_policy(m, w, gamma, m.row_starts[:-1].astype(np.int64))
    assert np.max(ref.values - first) > 1e-3 * scale  # the start is far from optimal
    clarabel = solve_discounted(m, w, gamma, method="lp", solver="CLARABEL")
    monkeypatch.setattr(d, "LP_START_SWEEPS", 0)
    r = solve_discounted(m, w, gamma, method="lp", solver="HIGHS-WARM")
    rep = r.summary()["lp"]
    assert rep["start_sweeps"] == 0 and rep["simplex_iterations"] > 0
    assert rep["status"] == "optimal" and rep["duality_gap"] <= 1e-12
    assert rep["primal_residual"] <= 1e-12 and rep["dual_residual"] <= 1e-9
    # the simplex's own values (not the polished ones) against both references
    np.testing.assert_allclose(r.lp_values, ref.values, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r.lp_values, clarabel.lp_values, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(evaluate_policy(m, w, gamma, r.lp_policy), ref.values,
                               rtol=0, atol=1e-9 * scale)


def test_warm_simplex_iteration_limit_is_not_an_answer(monkeypatch):
    import checker.discounted as d  # (the engine synth.discounted imports)

    m, w, gamma = _scc_case(1)
    monkeypatch.setattr(d, "LP_START_SWEEPS", 0)
    r = solve_discounted(m, w, gamma, method="lp", solver="HIGHS-WARM",
                         solver_options={"simplex_iteration_limit": 1})
    assert r.status == "max_iterations" and not r.ok and len(r.policy) == 0
    with pytest.raises(ParameterError, match="HiGHS has no option"):
        solve_discounted(m, w, gamma, method="lp", solver="HIGHS-WARM",
                         solver_options={"no_such_option": 1})


def test_auto_lp_solver_by_structure():
    from benchmarks.instances import random_labelled_mdp
    from ltlmdp.models.gridworld import gridworld
    from checker.discounted import _lp_structure_solver
    from synth.discounted import (LP_SOLVER_EXPANDER, LP_SOLVER_EXPANDER_SMALL,
                                  LP_SOLVER_PLANAR, LP_SOLVER_WARM)

    def choice(m, w, free):
        return _lp_structure_solver(m, w, 0.98, free)

    def traps(m):
        return (np.where(m.labels["a"], 500.0, 0.0) - np.where(m.labels["b"], 500.0, 0.0),
                ~(m.labels["a"] | m.labels["b"]))

    # a grid with one rewarded corner: 100 sweeps leave most states unreached
    grid = gridworld(120)
    w = np.zeros(grid.n_states)
    w[-1] = 500.0
    assert choice(grid, w, np.ones(grid.n_states, bool))[0] == LP_SOLVER_PLANAR
    # the same grid rewarded everywhere in a stripe: every state reached, the warm simplex
    w = np.where(np.arange(grid.n_states) % 10 == 0, 500.0, 0.0)
    name, start = choice(grid, w, np.ones(grid.n_states, bool))
    assert name == LP_SOLVER_WARM and start is not None and len(start[0]) == grid.n_states
    big = random_labelled_mdp(45_000, rng=1)                # long-range random transitions
    assert choice(big, *traps(big)) == (LP_SOLVER_EXPANDER, None)
    mid = random_labelled_mdp(8_000, rng=1)
    assert choice(mid, *traps(mid)) == (LP_SOLVER_EXPANDER_SMALL, None)
    small = random_labelled_mdp(3_000, rng=1)               # its LU is cheap
    assert choice(small, *traps(small))[0] == LP_SOLVER_WARM


def _chain(n, gamma=0.98):
    """A corridor to a reward 500 at its end: "slow" (index 0) advances with probability 0.79,
    "fast" with 0.8, else they stay. "fast" is strictly better everywhere, by about 1% of
    the state's value, while the values fall to 1e-17 of the scale 1500 steps out."""
    b = MDPBuilder()
    states = b.add_states(n)
    for s in states[:-1]:
        b.add_choice(s, "slow", {s + 1: 0.79, s: 0.21})
        b.add_choice(s, "fast", {s + 1: 0.8, s: 0.2})
    b.add_choice(states[-1], "stay", {states[-1]: 1.0})
    w = np.zeros(n)
    w[-1] = 500.0
    return b.build(), w, gamma


def test_pi_decides_by_each_states_own_error_bars_far_from_the_reward():
    m, w, gamma = _chain(1500)
    r = solve_discounted(m, w, gamma, method="pi")
    fast = m.row_starts[:-2] + 1
    assert r.values[0] < 1e-15 * r.values[-1]  # far below one tolerance of 1e-11 x scale
    np.testing.assert_array_equal(r.policy[:-1], fast)  # what exact arithmetic gives
    assert r.extra["undecided_states"] == 0 == r.summary()["undecided_states"]
    # a tolerance of 1e-11 x scale calls the far choices tied and keeps "slow" there
    old, _ = __import__("checker.discounted", fromlist=["_greedy"])._greedy(
        m, gamma * (m.matrix @ r.values), 1e-11 * _scale(w, gamma), m.row_starts[:-1])
    assert np.count_nonzero(old[:-1] != fast) > 300


def test_undecided_states_counts_ties_of_different_choices_only():
    from synth.discounted import undecided_states

    b = MDPBuilder()
    s0, s1, s2 = b.add_states(3)
    b.add_choice(s0, "a", {s1: 1.0})
    b.add_choice(s0, "b", {s2: 1.0})        # another distribution, the same value
    b.add_choice(s0, "c", {s1: 1.0})        # the same distribution as "a"
    b.add_choice(s1, "x", {s1: 1.0})
    b.add_choice(s2, "x", {s2: 1.0})
    m = b.build()
    w = np.array([0.0, 1.0, 1.0])
    r = solve_discounted(m, w, 0.9, method="pi")
    assert r.policy[0] == 0 and r.extra["undecided_states"] == 1
    q = m.matrix @ r.values
    eq = np.full(m.n_choices, 1e-12)
    assert undecided_states(m, q, eq, r.policy) == 1
    assert undecided_states(m, q, eq, r.policy, ignore=np.array([True, False, False])) == 0
    w2 = np.array([0.0, 1.0, 0.5])                     # "b" now clearly worse
    assert solve_discounted(m, w2, 0.9, method="pi").extra["undecided_states"] == 0


def test_direct_and_iterative_evaluation_agree():
    m, w, gamma = _random_case(3000, 5, 0.999)  # uniform successors: LU fill-in is large
    pol = m.row_starts[:-1].astype(np.int64) + np.arange(m.n_states) % 4
    a = evaluate_policy(m, w, gamma, pol, evaluation="direct")
    b = evaluate_policy(m, w, gamma, pol, evaluation="iterative")
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-11 * _scale(w, gamma))
    r1 = solve_discounted(m, w, gamma, method="pi", evaluation="direct")
    r2 = solve_discounted(m, w, gamma, method="pi", evaluation="iterative")
    np.testing.assert_array_equal(r1.policy, r2.policy)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 30), actions=st.integers(1, 4),
       gamma=st.sampled_from([0.3, 0.9, 0.99]))
def test_hypothesis_methods_agree(seed, n, actions, gamma):
    m = random_mdp(n, actions, 2, rng=seed)
    w = np.random.default_rng(seed).normal(size=n) * 10
    ref = solve_discounted(m, w, gamma, method="pi")
    for method in ("lp", "vi"):
        r = solve_discounted(m, w, gamma, method=method)
        assert r.ok
        np.testing.assert_allclose(r.values, ref.values, rtol=0, atol=_value_tol(method, w, gamma))


# ------------------------------------------------------------ statuses and errors


def test_vi_iteration_limit_is_reported():
    m, w, gamma = _random_case(50, 1, 0.99)
    r = solve_discounted(m, w, gamma, method="vi", max_iterations=3)
    assert r.status == "max_iterations" and not r.ok and r.iterations == 3
    assert r.status in STATUSES


def test_lp_unfinished_solve_is_not_an_answer():
    m, w, gamma = _random_case(200, 1, 0.99)
    r = solve_discounted(m, w, gamma, method="lp", solver="CLARABEL",
                         solver_options={"max_iter": 1})
    assert not r.ok
    assert r.status in {"max_iterations", "inaccurate", "solver_error"}
    assert len(r.policy) == 0  # nothing to use by mistake


def test_bad_inputs():
    m = _two_state()
    with pytest.raises(ParameterError, match="gamma"):
        solve_discounted(m, np.zeros(2), 1.0)
    with pytest.raises(ModelError, match="one per state"):
        solve_discounted(m, np.zeros(3), 0.9)
    with pytest.raises(ParameterError, match="did you mean 'pi'"):
        solve_discounted(m, np.zeros(2), 0.9, method="pii")
    with pytest.raises(ParameterError, match="not installed"):
        solve_discounted(m, np.zeros(2), 0.9, method="lp", solver="NOPE")
    with pytest.raises(PolicyError, match="state 0"):
        evaluate_policy(m, np.zeros(2), 0.9, np.array([2, 2]))



def test_pi_on_a_consensus_product_stops_in_a_few_evaluations(bench_data):
    """coin4_K2's product has values of 1e-29 beside values of 1e3: error bars taken
    from an LU solve entry by entry, unverified, were below the LU's own error there,
    and PI switched choices on noise until its limit of 1000 evaluations (pair 0 of
    the parity automaton); with verified bounds it stops after a few."""
    import json

    from ltlmdp.automata.translate import candidate_automata
    from ltlmdp.io import load_model
    from ltlmdp.product import build_product
    from synth.rabin_reward import rabin_rewards

    e = next(x for x in json.loads((bench_data / "manifest.json").read_text())
             if x["name"] == "coin4_K2")
    model = load_model(bench_data / e["drn"])
    aut = candidate_automata(e["ltl_spot"], plain=True)["parity"]
    prod = build_product(model, aut)
    for pair in range(len(aut.pairs)):
        w = rabin_rewards(prod, pair)
        r = solve_discounted(prod.mdp, w, 0.98, method="pi")
        assert r.status == "optimal", pair
        assert r.iterations <= 10, (pair, r.iterations)


def test_auto_falls_back_when_highs_finds_the_warm_start_dual_infeasible(monkeypatch):
    """On largergrid-reach's product HiGHS factorised the (dual feasible) start basis into
    duals of 1e218: "auto" must then solve the LP by factorisation and say so; the warm
    solver named on its own gives no answer."""
    import checker.discounted as d  # (the engine synth.discounted imports)

    m, w, gamma = _scc_case(2)
    monkeypatch.setattr(d, "_lp_highs_warm", lambda *a, **k: (
        None, None, "solver_error", {"simplex_iterations": 0, "start_sweeps": 7}))
    ref = solve_discounted(m, w, gamma, method="pi")
    r = solve_discounted(m, w, gamma, method="lp")
    rep = r.summary()["lp"]
    assert rep["fallback_from"] == "HIGHS-WARM" and rep["solver"] in ("CLARABEL", "HIGHS-IPM")
    assert r.ok and "simplex_iterations" not in rep
    np.testing.assert_allclose(r.lp_values, ref.values, rtol=0, atol=1e-6 * _scale(w, gamma))
    r = solve_discounted(m, w, gamma, method="lp", solver="HIGHS-WARM")
    assert not r.ok and r.status == "solver_error" and len(r.policy) == 0
