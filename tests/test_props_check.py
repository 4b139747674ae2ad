"""Checking PRISM properties: the engine (checker.props, checker.bounded, checker.reach)
against Storm's exact values on random programs (its sound engine on the larger ones),
against itself (each route against another that computes the same), and on hand-made
cases with known answers."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest

import checker.reach as reach_module
from benchmarks.instances import random_labelled_mdp
from checker.bounded import bounded_until, next_probability
from checker.graph import can_reach, prob0e
from checker.maxprob import max_reachability
from checker.props import PropertyChecker, absorbing, check_properties
from checker.reach import reachability as reachability_scc
from ltlmdp.io import example_path
from ltlmdp.mdp import MDPBuilder
from ltlmdp.prism import build, check, parse_model, read_prism
from ltlmdp.prism.props import parse_properties, resolve, terminal_for
from prism_gen import random_program


def results(model, text: str, **kw):
    return check_properties(model, resolve(parse_properties(text), model), **kw)


def value(model, text: str, **kw):
    (r,) = results(model, text, **kw)
    assert r.error is None, r.error
    return r.value


def per_state(model, prop: str) -> dict[int, float]:
    """The value of a P operator at every initial state (printall over "init")."""
    r = value(model, f'filter(printall, {prop}, "init")')
    return {s: v for s, v in r}


# ------------------------------------------------------------------ hand-made
def chain_mdp():
    """0 -a-> {1: 1/2, 2: 1/2}, 0 -b-> 3; 1 loops; 2 -> {0: 1/2, 3: 1/2}; 3 loops."""
    b = MDPBuilder()
    b.add_states(4)
    for name in ("goal", "bad"):
        b.declare_label(name)
    b.label(1, "goal")
    b.label(3, "bad")
    b.add_choice(0, "a", {1: 0.5, 2: 0.5})
    b.add_choice(0, "b", {3: 1.0})
    b.add_choice(1, "x", {1: 1.0})
    b.add_choice(2, "x", {0: 0.5, 3: 0.5})
    b.add_choice(3, "x", {3: 1.0})
    return b.build()


def test_known_values_on_a_small_mdp():
    m = chain_mdp()
    assert value(m, 'Pmax=? [ F "goal" ]') == pytest.approx(2 / 3, abs=1e-12)
    assert value(m, 'Pmin=? [ F "goal" ]') == 0.0
    assert value(m, 'Pmax=? [ F<=1 "goal" ]') == pytest.approx(0.5)
    assert value(m, 'Pmax=? [ F<=3 "goal" ]') == pytest.approx(0.5 + 0.5 * 0.5 * 0.5)
    assert value(m, 'Pmax=? [ G !"bad" ]') == pytest.approx(0.5 / (1 - 0.25), abs=1e-12)
    assert value(m, 'Pmax=? [ X "bad" ]') == 1.0
    assert value(m, 'Pmin=? [ X "bad" ]') == 0.0
    assert value(m, 'P>=0.6 [ F "goal" ]') is False          # Pmin = 0 < 0.6
    assert value(m, 'P<=0.7 [ F "goal" ]') is True           # Pmax = 2/3 <= 0.7
    assert value(m, '1 - Pmax=? [ F "goal" ]') == pytest.approx(1 / 3, abs=1e-12)
    # atoms name labels on a model without variables; an unquoted label name too
    assert value(m, "Pmax=? [ F goal ]") == pytest.approx(2 / 3, abs=1e-12)


def test_p_query_needs_a_dtmc_and_comparisons_need_decidable_bounds():
    m = chain_mdp()
    (r,) = results(m, 'P=? [ F "goal" ]')
    assert r.error is not None and "needs a DTMC" in r.error and not r.not_supported
    dice = read_prism(example_path("dice.pm"))
    assert value(dice, "P=? [ F s=7 & d=6 ]") == pytest.approx(1 / 6, abs=1e-12)
    assert value(dice, "Pmax=? [ F s=7 & d=6 ]") == pytest.approx(1 / 6, abs=1e-12)
    (r,) = results(dice, "P>=1/6 [ F s=7 & d=6 ]")       # exactly on the bound
    assert r.error is not None and "do not decide" in r.error
    assert value(dice, "P>=0.16666 [ F s=7 & d=6 ]") is True
    assert value(dice, "P<0.1666667 [ F s=7 & d=6 ]") is True


def test_step_bounds_as_prism_defines_them():
    dice = read_prism(example_path("dice.pm"))
    # F[a,b], F=k, F>k, G>=k, U[a,b], R and W through U
    assert value(dice, "P=? [ F<=3 s=7 ]") == pytest.approx(value(dice, "P=? [ F[0,3] s=7 ]"))
    assert value(dice, "P=? [ F=3 s=7 ]") == pytest.approx(value(dice, "P=? [ F[3,3] s=7 ]"))
    assert value(dice, "P=? [ F>2 s=7 ]") == pytest.approx(value(dice, "P=? [ F>=3 s=7 ]"))
    assert value(dice, "P=? [ G<=4 s<7 ]") == pytest.approx(1 - value(dice, "P=? [ F<=4 s=7 ]"))
    assert value(dice, "P=? [ false R<=4 s<7 ]") == pytest.approx(value(dice, "P=? [ G<=4 s<7 ]"))
    for text, why in [("P=? [ F<0 s=7 ]", "negative"), ("P=? [ F[3,1] s=7 ]", "empty interval"),
                      ("P=? [ F<=1.5 s=7 ]", "not an integer"), ("P=? [ X<=2 s=7 ]", "no step bound")]:
        (r,) = results(dice, text)
        assert r.error is not None and why in r.error, (text, r.error)


def test_a_lone_bounded_operator_and_its_expansion_agree():
    """Value iteration for the lone operator, nested X in the LTL route (``& true``
    makes the path formula not a lone operator)."""
    for seed in range(4):
        m = random_labelled_mdp(30, rng=seed)
        for q in ("Pmax", "Pmin"):
            for path in ('F<=4 "a"', '"b" U[1,3] "a"', 'G<=3 !"b"', 'F>=2 "a"', 'X "a"',
                         '!"a" W<=3 "b"'):
                lone = per_state(m, f"{q}=? [ {path} ]")
                expanded = per_state(m, f"{q}=? [ ({path}) & true ]")
                assert lone.keys() == expanded.keys()
                for s in lone:
                    assert lone[s] == pytest.approx(expanded[s], abs=1e-9), (seed, q, path)


def test_the_reachability_route_and_the_ltl_route_agree():
    for seed in range(6):
        m = random_labelled_mdp(40, rng=seed)
        for q in ("Pmax", "Pmin"):
            for path in ('F "a"', '"b" U "a"', 'G !"a"', '"b" W "a"', '"a" R "b"'):
                direct = value(m, f"{q}=? [ {path} ]")
                via_ltl = value(m, f"{q}=? [ ({path}) & true ]")
                assert direct == pytest.approx(via_ltl, abs=1e-9), (seed, q, path)


def test_several_initial_states_as_prism_treats_them():
    from dataclasses import replace

    m = chain_mdp()

    m2 = replace(m, initial_states=np.array([0, 2], dtype=np.int64))
    # a number: the range over the initial states; a Boolean: true in all of them
    (r,) = results(m2, 'Pmax=? [ F "goal" ]')
    v0, v2 = 2 / 3, 1 / 3
    assert r.filter == "range" and r.value[0] == pytest.approx(v2) and r.value[1] == pytest.approx(v0)
    assert value(m2, 'P<=0.5 [ F "goal" ]') is False        # false at state 0
    assert value(m2, 'filter(exists, P<=0.5 [ F "goal" ], "init")') is True
    assert value(m2, 'filter(min, Pmax=? [ F "goal" ], "init")') == pytest.approx(v2)
    assert value(m2, 'filter(avg, Pmax=? [ F "goal" ], "init")') == pytest.approx((v0 + v2) / 2)
    assert value(m2, 'filter(count, Pmax=? [ F "goal" ] > 0.5, "init")') == 1
    (r,) = results(m2, 'filter(state, Pmax=? [ F "goal" ], "init")')
    assert r.error is not None and "exactly one state" in r.error
    # first: the first of the filter's states (by index without variables)
    assert value(m2, 'filter(first, Pmax=? [ F "goal" ], "init")') == pytest.approx(v0)
    assert value(m2, 'filter(argmax, Pmax=? [ F "goal" ], true)') == [1]


def test_first_is_the_smallest_valuation():
    robot = read_prism(example_path("robot.nm"), {"N": 4})
    val = robot.valuations
    rows = [tuple(val.values[s]) for s in range(robot.n_states)]
    want = min(range(robot.n_states), key=lambda s: rows[s])
    chk = PropertyChecker(robot)
    assert chk._first(np.arange(robot.n_states)) == want


def test_fairness_changes_pmin_of_the_baier_example():
    text = """mdp
module M s : [1..5];
  [] s=1 -> (s'=2); [] s=2 -> (s'=2); [] s=2 -> 0.5:(s'=3) + 0.5:(s'=4);
  [] s=3 -> (s'=5); [] s=4 -> (s'=5); [] s=5 -> (s'=5);
endmodule
label "a" = s=3; label "b" = s=2 | s=5;
"""
    m, _ = build(check(parse_model(text), {}))
    prop = 'Pmin=? [ F ("a" & (X "b")) ]'
    assert value(m, prop) == 0.0                 # an unfair scheduler loops at s=2
    assert value(m, prop, fair=True) == pytest.approx(0.5)
    assert value(m, 'Pmin=? [ F s=5 ]') == 0.0
    assert value(m, 'Pmin=? [ F s=5 ]', fair=True) == 1.0


def test_not_supported_and_nested_operators():
    dice = read_prism(example_path("dice.pm"))
    res = results(dice, 'P=? [ F P>0.5 [ F s=7 ] ]; E [ F<=3 s=7 ]; P=? [ F s=7 ]; '
                        'R=? [ F s=7 ]')
    assert [r.not_supported for r in res] == [False, True, False, False]
    assert res[0].value == pytest.approx(1.0)      # P>0.5 [ F s=7 ] holds everywhere
    assert "bounded operator F<=3 inside E" in res[1].error   # as in PRISM
    assert res[2].value == pytest.approx(1.0)
    assert res[3].value == pytest.approx(11 / 3)   # rewards: tests/test_rewards.py


# ------------------------------------------------------------------- solvers
def test_reachability_by_components_matches_policy_iteration():
    for seed in range(120):
        rng = np.random.default_rng(seed)
        m = random_labelled_mdp(int(rng.integers(5, 120)), rng=seed,
                                actions=int(rng.integers(1, 4)), branching=int(rng.integers(1, 4)))
        tgt = m.labels["a" if seed % 2 else "b"]
        a, b = max_reachability(m, tgt), reachability_scc(m, tgt)
        assert np.array_equal(a.prob0, b.prob0) and np.array_equal(a.prob1, b.prob1)
        assert np.allclose(a.values, b.values, atol=1e-9), seed
        assert np.all(b.lower <= a.upper + 1e-12) and np.all(b.upper >= a.lower - 1e-12)
        # the minimum against one minus the maximum of avoiding the target surely
        mm = absorbing(m, tgt)
        comp = max_reachability(mm, prob0e(mm, tgt))
        c = reachability_scc(mm, tgt, minimize=True)
        assert np.allclose(c.values, 1 - comp.values, atol=1e-9), seed
        assert np.all(c.lower <= 1 - comp.lower + 1e-12) and np.all(c.upper >= 1 - comp.upper - 1e-12)


def test_the_policy_iteration_fallback_of_components(monkeypatch):
    monkeypatch.setattr(reach_module, "II_ITERATIONS", 0)
    for seed in range(40):
        m = random_labelled_mdp(60, rng=seed, actions=3, branching=2)
        a, b = max_reachability(m, m.labels["a"]), reachability_scc(m, m.labels["a"])
        assert np.allclose(a.values, b.values, atol=1e-9) and b.delta <= 1e-9, seed
        # the minimum by its own policy iteration: one minus the maximum of avoiding surely
        tgt = m.labels["a"]
        mm = absorbing(m, tgt)
        comp = max_reachability(mm, prob0e(mm, tgt))
        c = reachability_scc(mm, tgt, minimize=True)
        assert np.allclose(c.values, 1 - comp.values, atol=1e-9) and c.delta <= 1e-9, seed
        assert np.all(c.lower <= 1 - comp.values + 1e-12) and np.all(c.upper >= 1 - comp.values - 1e-12)


def test_large_components_are_solved_at_once(monkeypatch):
    """When big components hold most maybe states, the maximum and the minimum skip the
    layers (policy iteration on all of them at once) and give the same values and sound
    bounds."""
    calls = []
    mins = 0
    whole = reach_module._whole
    monkeypatch.setattr(reach_module, "_whole", lambda *a: calls.append(1) or whole(*a))
    monkeypatch.setattr(reach_module, "BIG_COMPONENT", 5)
    for seed in range(30):
        m = random_labelled_mdp(80, rng=seed, actions=3, branching=2)
        tgt = m.labels["a"]
        a = max_reachability(m, tgt)
        n_calls = len(calls)
        b = reachability_scc(m, tgt)
        assert np.array_equal(a.prob0, b.prob0) and np.array_equal(a.prob1, b.prob1)
        assert np.allclose(a.values, b.values, atol=1e-12), seed
        assert np.all(b.lower <= a.values + 1e-12) and np.all(b.upper >= a.values - 1e-12)
        assert b.delta <= 1e-9
        maybe = ~a.prob0 & ~a.prob1
        if maybe.any():  # the policy is optimal for the values found
            q = m.matrix @ b.values
            assert np.allclose(q[b.policy[maybe]], b.values[maybe], atol=1e-9)
        calls_max = 1 if maybe.any() and reach_module._few_large(
            _scc_sizes(m, maybe), int(maybe.sum())) else 0
        assert len(calls) == n_calls + calls_max
        # the minimum too, with the values of the component-by-component solve
        n_calls = len(calls)
        mab = absorbing(m, tgt)
        lo = reachability_scc(mab, tgt, minimize=True)
        by_layers = reach_module.reachability(mab, tgt, minimize=True, method="topological")
        assert np.allclose(lo.values, by_layers.values, atol=1e-12), seed
        assert np.all(lo.lower <= by_layers.upper + 1e-12)
        assert np.all(by_layers.lower <= lo.upper + 1e-12)
        maybe_min = ~lo.prob0 & ~lo.prob1
        calls_min = 1 if maybe_min.any() and reach_module._few_large(
            _scc_sizes(mab, maybe_min), int(maybe_min.sum())) else 0
        assert len(calls) == n_calls + calls_min
        mins += calls_min
    assert len(calls) >= 10 and mins >= 5


def _scc_sizes(m, maybe):
    from scipy.sparse import csgraph
    import scipy.sparse as sp

    ms = np.flatnonzero(maybe)
    t_state = np.repeat(m.choice_state, np.diff(m.indptr))
    inner = maybe[t_state] & maybe[m.succ]
    loc = np.full(m.n_states, -1)
    loc[ms] = np.arange(len(ms))
    g = sp.csr_array((np.ones(int(inner.sum())), (loc[t_state[inner]], loc[m.succ[inner]])),
                     shape=(len(ms), len(ms)))
    _n, comp = csgraph.connected_components(g, directed=True, connection="strong")
    return np.bincount(comp)


def test_bounds_stay_strictly_inside_where_the_graph_has_not_decided():
    # reaching the goal has probability 1 - 2^-60: rounding makes it 1.0, the bounds must not
    b = MDPBuilder()
    b.add_states(3)
    b.declare_label("goal")
    b.label(1, "goal")
    b.add_choice(0, "x", {1: 1 - 2.0 ** -60, 2: 2.0 ** -60})
    b.add_choice(1, "x", {1: 1.0})
    b.add_choice(2, "x", {2: 1.0})
    m = b.build()
    r = reachability_scc(m, m.labels["goal"])
    assert not r.prob1[0] and r.lower[0] < 1.0
    (res,) = results(m, 'P>=1 [ F "goal" ]')    # not decidable in floating point: an error
    assert res.error is not None and "do not decide" in res.error


def test_bounded_until_against_unrolling():
    """Bounded until by value iteration against a direct recursion over the steps."""
    for seed in range(30):
        rng = np.random.default_rng(seed)
        m = random_labelled_mdp(15, rng=seed, actions=2, branching=2)
        a, bm = m.labels["a"] | (rng.random(m.n_states) < 0.5), m.labels["b"]
        lo, hi = int(rng.integers(0, 3)), int(rng.integers(3, 6))
        for minimize in (False, True):
            got = bounded_until(m, a, bm, lo, hi, minimize=minimize).values

            def rec(s, i):
                if i >= lo and bm[s]:
                    return 1.0
                if i == hi or not a[s]:
                    return 0.0
                vals = [sum(p * rec(t, i + 1) for t, p in zip(*m.successors(c)))
                        for c in m.choices_of(s)]
                return min(vals) if minimize else max(vals)

            want = [rec(s, 0) for s in range(m.n_states)]
            assert np.allclose(got, want, atol=1e-12), (seed, minimize)
        nxt = next_probability(m, bm).values
        want = [max(sum(p for t, p in zip(*m.successors(c)) if bm[t]) for c in m.choices_of(s))
                for s in range(m.n_states)]
        assert np.allclose(nxt, want)


def test_prob0e_by_frontiers_matches_the_fixpoint():
    def fixpoint(mdp, target):
        forced = target.copy()
        while True:
            hit = np.bincount(mdp.transition_source[forced[mdp.succ]], minlength=mdp.n_choices) > 0
            new = forced | (np.bincount(mdp.choice_state[hit], minlength=mdp.n_states)
                            == np.diff(mdp.row_starts))
            if np.array_equal(new, forced):
                return ~forced
            forced = new

    for seed in range(100):
        rng = np.random.default_rng(seed)
        m = random_labelled_mdp(int(rng.integers(3, 80)), rng=seed, actions=int(rng.integers(1, 4)))
        assert np.array_equal(prob0e(m, m.labels["a"]), fixpoint(m, m.labels["a"].copy()))


def test_terminal_states_do_not_change_reachability_values():
    """A model built without expanding the decided states gives the same answers."""
    for seed in range(8):
        gen = random_program(seed)
        prog = check(parse_model(gen.text), gen.constants)
        q = "P" if gen.dtmc else "Pmax"
        text = f'{q}=? [ F "l1" ]; {q if gen.dtmc else "Pmin"}=? [ "l2" U "l1" ]'
        pf = parse_properties(text)
        stop = terminal_for(pf)(prog)
        full, _ = build(prog)
        cut, _ = build(prog, terminal=stop)
        assert cut.n_states <= full.n_states
        a = check_properties(full, resolve(pf, full))
        b = check_properties(cut, resolve(pf, cut))
        for x, y in zip(a, b):
            assert x.error is None and y.error is None
            assert np.allclose(np.atleast_1d(x.value), np.atleast_1d(y.value), atol=1e-9), gen.text
    # a property that looks past its targets is built in full (E, A and nested operators
    # too: they are checked at states after the targets)
    prog = check(parse_model(random_program(0).text), random_program(0).constants)
    assert terminal_for(parse_properties('Pmax=? [ F "l1" ]'))(prog) is not None
    for text in ['Pmax=? [ G F "l1" ]', 'Pmax=? [ F "l1" ]; E [ F "l1" ]',
                 'Pmax=? [ F "l1" ]; A [ G "l2" ]', 'Pmax=? [ F P>0.5 [ X "l1" ] ]',
                 'Pmax=? [ F "l1" & P>=1 [ G "l2" ] ]']:
        assert terminal_for(parse_properties(text))(prog) is None, text


# ----------------------------------------------------------------- Storm
#: Storm's exact engine on models of more states than this can take minutes (rational
#: numbers grow: a 771-state DTMC of seed 31 takes over 15 s for one LTL property); those
#: are compared with Storm's sound engine (interval iteration) instead, within 1e-6
STORM_EXACT_STATES = 400


def _storm(path, constants, text_storm):
    """Storm's model and results: exact arithmetic, or the sound engine on larger models;
    the tolerance that goes with them."""
    import stormpy

    prog = stormpy.parse_prism_program(str(path))
    if constants:
        prog = stormpy.instantiate_constants(prog, ",".join(f"{k}={v}" for k, v in constants.items()))[0]
    options = stormpy.BuilderOptions(build_full=True)
    options.set_build_state_valuations()
    model = stormpy.build_model(prog, options=options)
    exact = model.nr_states <= STORM_EXACT_STATES
    if exact:
        model = stormpy.build_model[stormpy.Rational](prog, options=options)
    env = stormpy.environments.exact() if exact else stormpy.environments.sound()
    out = []
    for t in text_storm:
        prop = stormpy.parse_properties(t, prog)[0]
        out.append(stormpy.model_checking(model, prop, environment=env, only_initial_states=False))
    return model, out, (1e-9 if exact else 1e-6)


def _valuation(model, s):
    return {k: int(v) for k, v in json.loads(str(model.state_valuations.to_json(s))).items()}


def storm_cross_check(tmp_path, seed):
    pytest.importorskip("stormpy")
    gen = random_program(seed)
    path = tmp_path / f"p{seed}.{'pm' if gen.dtmc else 'nm'}"
    path.write_text(gen.storm_text)
    ours, _ = build(check(parse_model(gen.text, source=str(path)), gen.constants))
    qs = ["P"] if gen.dtmc else ["Pmax", "Pmin"]
    props = []
    for q in qs:
        props += [(f'{q}=? [ F "l1" ]', f'{q}=? [ F "l1" ]'),
                  (f'{q}=? [ "l2" U "l1" ]', f'{q}=? [ "l2" U "l1" ]'),
                  (f'{q}=? [ G "l2" ]', f'{q}=? [ G "l2" ]'),
                  (f'{q}=? [ F<=3 "l1" ]', f'{q}=? [ F<=3 "l1" ]'),
                  (f'{q}=? [ "l2" U<=2 "l1" ]', f'{q}=? [ "l2" U<=2 "l1" ]'),
                  (f'{q}=? [ F[2,4] "l1" ]', f'{q}=? [ F[2,4] "l1" ]'),
                  (f'{q}=? [ X "l3" ]', f'{q}=? [ X "l3" ]')]
        if not gen.init_block:   # Storm 2.0's LTL checker and several initial states: see test_prism_storm
            props += [(f'{q}=? [ G F "l1" ]', f'{q}=? [ (G (F "l1")) ]'),
                      (f'{q}=? [ (F G !"l2") | (G F "l3") ]', f'{q}=? [ ((F (G !"l2")) | (G (F "l3"))) ]'),
                      (f'{q}=? [ G (!"l2" | (F "l1")) ]', f'{q}=? [ (G (!"l2" | (F "l1"))) ]')]
    storm, results_, tol = _storm(path, gen.constants, [s for _, s in props])
    # Storm drops the variables its simplification finds constant: match on the others
    by_val = {}
    for t in storm.initial_states:
        val = _valuation(storm, t)
        by_val[tuple(sorted(val.items()))] = t
    names = sorted(_valuation(storm, storm.initial_states[0]))
    for (ours_text, _), res in zip(props, results_):
        got = per_state(ours, ours_text)
        assert len(got) == len(storm.initial_states), gen.text
        for s, v in got.items():
            want = ours.valuations.of(s)
            t = by_val[tuple((k, int(want[k])) for k in names)]
            exact = Fraction(str(res.get_value(t)))
            assert abs(v - float(exact)) <= tol, (ours_text, v, exact, gen.text)


@pytest.mark.parametrize("seed", range(5))
def test_random_programs_agree_with_storm(tmp_path, seed):
    storm_cross_check(tmp_path, seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5, 105))
def test_many_random_programs_agree_with_storm(tmp_path, seed):
    storm_cross_check(tmp_path, seed)


def test_absorbing_returns_the_model_when_its_states_are_absorbing_already(monkeypatch):
    import checker.props as props_module

    b = MDPBuilder()
    b.add_states(4)
    b.add_choice(0, "x", {1: 0.5, 2: 0.5})
    b.add_choice(0, "y", {3: 1.0})
    b.add_choice(1, "x", {1: 1.0})                  # absorbing
    b.add_choice(2, "x", {2: 0.5, 0: 0.5})          # a self-loop among others: not absorbing
    b.add_choice(3, "x", {3: 1.0})
    b.add_choice(3, "y", {3: 1.0})                  # two choices: not one self-loop choice
    m = b.build()
    mask = np.array([False, True, False, False])
    assert absorbing(m, mask) is m
    for other in ([False, True, True, False], [False, False, False, True], [True, False, False, False]):
        a = absorbing(m, np.array(other))
        assert a is not m
        for s in np.flatnonzero(other):             # one self-loop choice each
            (c,) = a.choices_of(int(s))
            assert a.successors(c)[0].tolist() == [s]
    # the same answers as the copy it would have made
    monkeypatch.setattr(props_module, "_already_absorbing", lambda *a: False)
    copy = absorbing(m, mask)
    assert copy is not m and copy.n_choices == m.n_choices
    assert np.array_equal(copy.succ, m.succ) and np.array_equal(copy.prob, m.prob)
    assert np.allclose(max_reachability(copy, mask).values, [1.0, 1.0, 1.0, 0.0])


# ------------------------------------------------- E, A and nested operators
def test_path_quantifiers_on_prism_s_nonprobabilistic_tests_as_dtmc_and_as_mdp(bench_data):
    """PRISM's lec17dtmc.pm.nonprob.props against its RESULT lines, on the DTMC and on the
    same model as an MDP (PRISM runs the file with -mdp too): E and A are graph questions,
    the same for both."""
    from dataclasses import replace

    from benchmarks.prism_suite import SUITE, expected_results
    from ltlmdp.prism.props import read_properties

    folder = SUITE / "dtmcs" / "ltl"
    dtmc = read_prism(folder / "lec17dtmc.pm")
    mdp = replace(dtmc, kind="mdp")
    props = folder / "lec17dtmc.pm.nonprob.props"
    pf = read_properties(props)
    exps = expected_results(props.read_text(), [p.pos.line for p in pf.properties])
    checked = 0
    for model in (dtmc, mdp):
        for p, es, r in zip(pf.properties, exps, check_properties(model, resolve(pf, model))):
            (e,) = es
            if e.kind == "error":
                assert r.not_supported and "not supported" in e.text, (p.text, r.error)
                continue
            assert r.error is None and r.value is e.value, (model.kind, p.text, r.error, r.value)
            checked += 1
    assert checked == 2 * 67


def test_nested_comparison_that_the_bounds_cannot_decide_names_the_state():
    dice = read_prism(example_path("dice.pm"))
    # P [ F s=7 & d=6 ] is 1/6 at the initial state: its bounds straddle 1/6
    (r,) = results(dice, 'P>=0.5 [ F (P>=1/6 [ F s=7 & d=6 ]) ]')
    assert not r.not_supported and "at state 0 [s=0 & d=0]" in r.error
    assert "do not decide" in r.error
    # one that they do decide (PRISM's close_bounds.prism: 0.16666 < 1/6)
    assert value(dice, 'P>=0.5 [ F (P>=0.16666 [ F s=7 & d=6 ]) ]') is True
    assert value(dice, 'filter(count, P>=0.16666 [ F s=7 & d=6 ], true)') == \
        value(dice, 'filter(count, P>0 [ F s=7 & d=6 ] & P>=0.16666 [ F d=6 ], true)')


def test_a_nested_query_inside_a_path_formula_is_bad_input():
    from ltlmdp.errors import PrismError

    dice = read_prism(example_path("dice.pm"))
    for text, word in [("P=? [ F P=? [ F s=7 ] ]", "P"), ('P=? [ G R=? [ F s=7 ] ]', "R"),
                       ("E [ F Pmax=? [ F s=7 ] ]", "P")]:
        with pytest.raises(PrismError, match=f"needs a truth value: give the nested {word} "):
            resolve(parse_properties(text), dice)
    # compared with a number, a query is a truth value (> 0.2 at s=2: 1/3, s=6: 2/3 and
    # s=7 & d=6; s=2 is reached from s=0 with probability 1/2)
    assert value(dice, "P=? [ F (P=? [ F s=7 & d=6 ] > 0.2) ]") == pytest.approx(1 / 2)


def test_nested_operators_bottom_up_on_the_dice():
    """Hand-checked: d=6 can still be thrown from s=0, 2, 6 (and holds at s=7 & d=6)."""
    dice = read_prism(example_path("dice.pm"))
    six = value(dice, 'filter(printall, P>0 [ F d=6 ], true)')
    val = dice.valuations
    assert [s for s, v in six if v] == [s for s in range(dice.n_states)
                                        if val.of(s)["s"] in (0, 2, 6)
                                        or (val.of(s)["s"] == 7 and val.of(s)["d"] == 6)]
    # G of the nested operator: the run must never leave those states (0 -> 2 with 1/2,
    # then 2 -> 6 -> 2 ... until d=6: 1/3 from s=2)
    g = value(dice, 'P=? [ G P>0 [ F d=6 ] ]')
    assert g == pytest.approx(1 / 6)
    assert value(dice, 'P=? [ P>0 [ F d=6 ] U d=6 ]') == pytest.approx(1 / 6)
    # E/A inside P and P inside E/A
    assert value(dice, 'P=? [ F A [ G d=6 ] ]') == pytest.approx(1 / 6)
    assert value(dice, 'E [ G P>0 [ F d=6 ] ]') is True
    assert value(dice, 'A [ F P>=1 [ G d=6 ] ]') is False
