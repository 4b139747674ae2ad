"""Expected rewards (:mod:`checker.rewards`, :mod:`checker.discounted` through
:mod:`checker.props`): the graph cases (infinite, zero), the end components of zero
reward, exact values against fractions computed by hand, bounds that contain them,
``Infinity`` in the output, comparisons and filters."""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest

from checker.discounted import discounted_value
from checker.rewards import (choice_rewards, cumulative_reward, expected_time,
                             instantaneous_reward, reachability_reward, total_reward)
from clirun import run_cli
from ltlmdp.mdp import MDPBuilder
from ltlmdp.prism import read_prism
from ltlmdp.prism.props import parse_properties, resolve
from checker.props import check_properties


def mdp(rows, n):
    """rows: (state, action, {succ: prob}) in state order."""
    b = MDPBuilder()
    b.add_states(n)
    for s, a, succ in rows:
        b.add_choice(s, a, succ)
    return b.build()


def contains(res, state, exact):
    lo, hi = float(res.lower[state]), float(res.upper[state])
    return lo <= exact <= hi


def test_the_minimum_is_the_infimum_over_schedulers_that_reach_the_target():
    """A zero-reward end component {0, 1}: the least fixpoint from 0 is 0 there, but a
    scheduler that stays never reaches the goal (infinite reward): the infimum over
    those that do is 1 (leave from state 1 at cost 1), not 0."""
    m = mdp([(0, "loop", {0: 1.0}), (0, "right", {1: 1.0}), (0, "far", {2: 1.0}),
             (1, "left", {0: 1.0}), (1, "exit", {2: 1.0}),
             (2, "x", {2: 1.0})], 3)
    r = np.array([0.0, 0.0, 5.0, 0.0, 1.0, 0.0])
    goal = np.array([False, False, True])
    res = reachability_reward(m, goal, r, minimize=True)
    assert res.values.tolist() == [1.0, 1.0, 0.0]
    assert contains(res, 0, 1.0) and res.upper[0] - res.lower[0] < 1e-9
    # the maximum: a scheduler can loop forever without reaching the goal
    assert math.isinf(reachability_reward(m, goal, r).values[0])
    # with a probabilistic exit from the component and a positive cost on one loop
    m = mdp([(0, "loop", {0: 1.0}), (0, "right", {1: 1.0}),
             (1, "left", {0: 1.0}), (1, "try", {1: 0.5, 2: 0.5}), (1, "pay", {2: 1.0}),
             (2, "x", {2: 1.0})], 3)
    r = np.array([0.0, 0.0, 0.0, 1.0, 3.0, 0.0])
    res = reachability_reward(m, goal, r, minimize=True)
    assert res.values[0] == pytest.approx(2.0, abs=1e-12) and contains(res, 0, 2.0)


def test_infinite_where_the_target_is_missed_with_positive_probability():
    # 0 -> goal or trap with 1/2 each: a DTMC, infinite even with zero rewards
    m = mdp([(0, "a", {1: 0.5, 2: 0.5}), (1, "x", {1: 1.0}), (2, "x", {2: 1.0})], 3)
    goal = np.array([False, True, False])
    res = reachability_reward(m, goal, np.zeros(3))
    assert math.isinf(res.values[0]) and math.isinf(res.lower[0]) and res.values[1] == 0.0
    assert bool(res.infinite[0]) and bool(res.infinite[2]) and not res.infinite[1]


def test_total_reward_diverges_in_paying_end_components_and_bottom_sccs():
    # DTMC: 0 -> {1: paying BSCC, 2: free BSCC}
    m = mdp([(0, "a", {1: 0.5, 2: 0.5}), (1, "x", {1: 1.0}), (2, "x", {2: 1.0})], 3)
    assert total_reward(m, np.array([1.0, 0.0, 0.0])).values.tolist() == [1.0, 0.0, 0.0]
    assert total_reward(m, np.array([1.0, 2.0, 0.0])).values.tolist() == [math.inf, math.inf, 0.0]
    # MDP: the maximiser may stop in a free end component or leave it and collect more
    m = mdp([(0, "stay", {0: 1.0}), (0, "go", {1: 1.0}), (0, "risk", {2: 0.5, 0: 0.5}),
             (1, "x", {1: 1.0}), (2, "x", {2: 1.0})], 3)
    r = np.array([0.0, 4.0, 1.0, 0.0, 0.0])
    assert total_reward(m, r).values.tolist() == [4.0, 0.0, 0.0]
    assert total_reward(m, r, minimize=True).values.tolist() == [0.0, 0.0, 0.0]
    # a paying loop the maximiser can stay in: infinite; the minimiser leaves it
    r = np.array([2.0, 4.0, 1.0, 0.0, 0.0])
    mx, mn = total_reward(m, r), total_reward(m, r, minimize=True)
    assert math.isinf(mx.values[0]) and mn.values[0] == pytest.approx(2.0, abs=1e-12)
    assert contains(mn, 0, 2.0)


def test_dice_rewards_are_exact():
    """Knuth-Yao's die: expected coin flips 11/3; within k flips, by hand."""
    m = read_prism(__import__("ltlmdp.io", fromlist=["example_path"]).example_path("dice.pm"))
    r = choice_rewards(m, "coin_flips")
    for res in (reachability_reward(m, m.labels["done"], r), total_reward(m, r),
                expected_time(m, m.labels["done"])):
        assert abs(res.values[0] - 11 / 3) <= 1e-12 * 11 / 3 and contains(res, 0, 11 / 3)
    # P(still flipping after k flips) = 1, 1, 1, 1/4, 1/4, 1/16, ...: C<=5 = 1+1+1+1/4+1/4
    res = cumulative_reward(m, r, 5)
    assert res.values[0] == pytest.approx(3.5, abs=1e-15) and contains(res, 0, 3.5)
    inst = instantaneous_reward(m, np.array(m.valuations.column("d"), dtype=float), 3)
    # after 3 flips the die shows 1..6 with prob 1/8 each (3/4 done): E[d] = 21/8
    assert inst.values[0] == pytest.approx(21 / 8, abs=1e-15) and contains(inst, 0, 21 / 8)


@pytest.fixture
def dtmc_45_14(tmp_path):
    """A DTMC whose discounted reward is 45/14 at gamma 0.9 (Storm's value iteration gives
    3.2142849709 with its default precision)."""
    f = tmp_path / "d.pm"
    f.write_text("dtmc\nmodule M\n  s : [0..1] init 0;\n"
                 "  [] s=0 -> 62/81 : (s'=0) + 19/81 : (s'=1);\n  [] s=1 -> true;\nendmodule\n"
                 'rewards "r" s=0 : 1; endrewards\n')
    return f


def test_the_discounted_value_is_exact_and_bounded(dtmc_45_14):
    exact = Fraction(45, 14)
    rc, out, err = run_cli(["check", str(dtmc_45_14), "--prop", 'R{"r"}=? [ Cdiscount=0.9 ]',
                            "--json"])
    assert rc == 0, err
    (p,) = json.loads(out)["properties"]
    assert abs(p["value"] - float(exact)) <= 1e-9 * float(exact)
    lo, hi = p["bounds"]
    assert Fraction(lo) <= exact <= Fraction(hi) and hi - lo < 1e-9
    assert p["method"] == ["reward-discounted:lp:HIGHS-WARM+pi"]
    # PRISM 4.11's spelling is the same property
    rc, out, _ = run_cli(["check", str(dtmc_45_14), "--prop", 'R=? [ C{discount=0.9} ]', "--json"])
    assert json.loads(out)["properties"][0]["value"] == p["value"]


def test_discounted_minimum_and_action_rewards():
    m = mdp([(0, "a", {0: 0.5, 1: 0.5}), (0, "b", {1: 1.0}), (1, "x", {1: 1.0})], 2)
    state = np.array([1.0, 0.0])
    act = np.array([0.0, 3.0, 0.0])
    g = 0.5
    # max: a forever-ish: V = 1 + g (V/2) -> V = 4/3; b: 1 + 3 = 4 -> 4
    mx, _ = discounted_value(m, state, act, g)
    mn, _ = discounted_value(m, state, act, g, minimize=True)
    assert mx.values[0] == pytest.approx(4.0, abs=1e-12) and mx.lower[0] <= 4 <= mx.upper[0]
    assert mn.values[0] == pytest.approx(4 / 3, abs=1e-12)
    assert mn.lower[0] <= 4 / 3 <= mn.upper[0] and mn.lower[1] == 0.0


def _exact_discounted(m, w, wc, g, minimize):
    """The exact optimum of ``x = opt_c (w + wc + g P_c x)``, the rows normalised by their
    exact sums (:func:`checker.exact.policy_iteration_exact` with ``diag``: the constants
    multiplied by the sums over g so that only the probabilities are divided)."""
    from checker import exact as ex

    sign = -1 if minimize else 1
    G = Fraction(g)
    mat = m.matrix.tocsr()
    sums = ex.row_sums_exact(mat.indptr, mat.data)
    b = [sign * (Fraction(float(w[m.choice_state[c]])) + Fraction(float(wc[c])))
         for c in range(m.n_choices)]
    x, _pol, _it = ex.policy_iteration_exact(mat, [bi * s / G for bi, s in zip(b, sums)],
                                             m.row_starts[:-1], m.row_starts[:-1],
                                             minimize=False, diag=[s / G for s in sums])
    return [sign * t for t in x]


def test_discounted_bounds_of_signed_rewards_contain_the_exact_optimum():
    """Random MDPs with rewards of both signs and sizes, state and action rewards, several
    discounts, max and min: the bounds contain the exact rational optimum and the value
    is within 1e-9 of it (the certificate shifts the rewards to be nonnegative)."""
    rng = np.random.default_rng(1)
    for trial in range(60):
        n = int(rng.integers(2, 12))
        rows = []
        for s in range(n):
            for a in range(int(rng.integers(1, 4))):
                k = int(rng.integers(1, min(4, n) + 1))
                succ = rng.choice(n, size=k, replace=False)
                p = rng.random(k)
                p /= p.sum()
                rows.append((s, f"a{a}", {int(t): float(q) for t, q in zip(succ, p)}))
        m = mdp(rows, n)
        w = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
        wc = rng.normal(size=m.n_choices) * rng.integers(0, 2)
        g = float(rng.choice([0.3, 0.5, 0.9, 0.99, 0.999]))
        minimize = bool(rng.integers(0, 2))
        res, _how = discounted_value(m, w, wc, g, minimize=minimize)
        exact = _exact_discounted(m, w, wc, g, minimize)
        for i in range(n):
            assert Fraction(float(res.lower[i])) <= exact[i] <= Fraction(float(res.upper[i])), \
                (trial, i, float(exact[i]), res.lower[i], res.upper[i])
            assert abs(float(exact[i]) - res.values[i]) <= 1e-9 * max(1.0, abs(float(exact[i])))


def test_huge_expected_times_keep_relative_bounds():
    """A chain whose expected time doubles per state (as haddad-monmege's): from state i
    the walk goes on with 1/2 and restarts with 1/2; T from 0 is 2^(n+1) - 2."""
    n = 60
    rows = [(i, "a", {i + 1: 0.5, 0: 0.5}) for i in range(n)] + [(n, "x", {n: 1.0})]
    m = mdp(rows, n + 1)
    goal = np.zeros(n + 1, dtype=bool)
    goal[n] = True
    res = expected_time(m, goal)
    exact = 2.0 ** (n + 1) - 2
    assert abs(res.values[0] - exact) <= 1e-9 * exact
    assert res.lower[0] <= exact <= res.upper[0] and res.upper[0] - res.lower[0] <= 1e-6 * exact


MODEL = """mdp
module M
  s : [0..3];
  [go]   s=0 -> 0.5 : (s'=1) + 0.5 : (s'=2);
  [slow] s=0 -> (s'=1);
  [on]   s=1 -> (s'=3);
  [on]   s=2 -> 0.5 : (s'=3) + 0.5 : (s'=2);
  [done] s=3 -> true;
endmodule
rewards "time" true : 1; endrewards
init s=0 | s=2 endinit
"""


def test_comparisons_filters_infinity_and_several_initial_states(tmp_path):
    f = tmp_path / "m.nm"
    f.write_text(MODEL)
    m = read_prism(f)
    assert len(m.initial_states) == 2
    props = parse_properties(
        'Rmax=? [ F s=3 ]; Rmin=? [ F s=3 ]; R<=2.2 [ F s=3 ]; R>=1.9 [ F s=3 ]; '
        'filter(max, Rmax=? [ F s=3 ]); filter(state, Rmax=? [ F s=2 ], s=1); '
        'R<5 [ F s=2 ]; filter(avg, Tmin=? [ F s=3 ], s<=1)')
    res = check_properties(m, resolve(props, m))
    got = [r.value for r in res]
    # from 0: go = 1 + (1/2)(1) + (1/2)(2) = 2.5, slow = 2; from 2: 2
    assert got[0] == [pytest.approx(2.0), pytest.approx(2.5)] and res[0].filter == "range"
    assert got[1] == [pytest.approx(2.0), pytest.approx(2.0)]
    assert got[2] is False and got[3] is True      # R<=2.2: Rmax 2.5 at 0; R>=1.9: Rmin 2
    assert got[4] == pytest.approx(2.5)
    assert got[5] == math.inf                      # s=2 is never reached from s=1
    assert got[6] is False                         # Rmax of F s=2 is infinite at 0
    assert got[7] == pytest.approx((2.0 + 1.0) / 2)
    assert all(r.error is None for r in res)
    # in the CLI: Infinity printed as PRISM does, and as the string "Infinity" in JSON
    rc, out, _ = run_cli(["check", str(f), "--prop", "filter(state, Rmax=? [ F s=2 ], s=1)"])
    assert "Result: Infinity" in out and rc == 0
    rc, out, _ = run_cli(["check", str(f), "--prop", "Rmax=? [ F s=2 ]", "--json"])
    (p,) = json.loads(out)["properties"]
    assert p["value"] == ["Infinity", "Infinity"] or p["value"][1] == "Infinity"
    assert p["bounds"][1] == "Infinity"


def test_reward_errors_are_per_property(tmp_path):
    f = tmp_path / "m.nm"
    f.write_text(MODEL)
    pf = tmp_path / "m.props"
    pf.write_text('R{"nope"}max=? [ F s=3 ]; R{3}max=? [ C ]; R=? [ C ]; Rmax=? [ C<=2 ]')
    rc, out, err = run_cli(["check", str(f), "--props", str(pf)])
    lines = out.splitlines()
    assert 'no reward structure "nope"' in lines[0] and "index 3 is out of range" in lines[1]
    assert "R=? needs a DTMC" in lines[2] and "Result: [2, 2]" in lines[3]
    assert rc == 2 and "3 of 4 properties could not be checked" in err


def test_the_discounted_property_is_synths_objective():
    """``R{"moves"}max=? [ Cdiscount=0.98 ]`` on the shipped robot (1 per move, an action
    reward) is the discounted utility synth optimises, by the same code
    (checker.discounted), with bounds; the minimum (reach the charger, then charge for
    free) as minus synth's maximum of the negated rewards."""
    from ltlmdp.io import example_path
    from synth.discounted import solve_discounted

    m = read_prism(example_path("robot.nm"), {"N": 8})
    moves = np.asarray(m.action_rewards["moves"])
    zero = np.zeros(m.n_states)
    for query, sign in (("max", 1.0), ("min", -1.0)):
        rc, out, err = run_cli(["check", "example:robot.nm", "--const", "N=8", "--prop",
                                f'R{{"moves"}}{query}=? [ Cdiscount=0.98 ]', "--json"])
        assert rc == 0, err
        (p,) = json.loads(out)["properties"]
        lo, hi = p["bounds"]
        assert lo <= p["value"] <= hi and hi - lo <= 1e-9 * p["value"]
        for method in ("lp", "pi"):
            ref = solve_discounted(m, zero, 0.98, method=method, choice_rewards=sign * moves)
            assert ref.ok
            assert p["value"] == pytest.approx(sign * float(ref.values[m.initial]), rel=1e-12)
            assert lo <= sign * float(ref.values[m.initial]) <= hi
        if query == "max":
            assert p["value"] == pytest.approx(50.0, rel=1e-12)   # it can always move on
        else:
            assert 5.0 < p["value"] < 50.0


def test_the_gridworld_products_discounted_value_is_synths():
    """The paper's grid world and GF A & GF B & G !C: the product with its pair's reward
    W (w_G 500, w_B -500) as a reward structure; Cdiscount at gamma 0.98 equals the value
    synth reports for the pair (signed rewards: the discounted forms take them)."""
    from dataclasses import replace

    from ltlmdp import build_product
    from ltlmdp.models.gridworld import gridworld
    from synth.rabin_reward import rabin_rewards, synthesize_pair
    from test_synth_rabin import gfa_gfb_gnotc

    prod = build_product(gridworld(), gfa_gfb_gnotc())
    w = rabin_rewards(prod, 0, 500.0, -500.0)
    model = replace(prod.mdp, state_rewards={"W": w})
    for method in ("lp", "pi"):
        pair = synthesize_pair(prod, 0, method=method, gamma=0.98)
        (r,) = check_properties(model, resolve(parse_properties('R{"W"}max=? [ Cdiscount=0.98 ]'),
                                               model))
        assert r.error is None and r.value == pytest.approx(pair.value_initial, rel=1e-12)
        assert r.bounds[0] <= pair.value_initial <= r.bounds[1]


def _layered_components(seed: int, layers: int = 4, per_layer: int = 5):
    """An MDP of many small cycles (2 or 3 states), several independent ones per layer,
    each choice leaving its cycle with positive probability for the next layer (the
    last layer for the target, state 0): every policy reaches the target surely."""
    rng = np.random.default_rng(seed)
    b = MDPBuilder()
    b.add_states(1)
    b.add_choice(0, "done", {0: 1.0})
    comps: list[list[list[int]]] = []
    for _ in range(layers):
        layer = []
        for _ in range(per_layer):
            size = int(rng.integers(2, 4))
            layer.append(list(b.add_states(size)))
        comps.append(layer)
    rewards = [0.0]
    for li, layer in enumerate(comps):
        later = [0] if li == len(comps) - 1 else [s for c in comps[li + 1] for s in c]
        for comp in layer:
            for i, s in enumerate(comp):
                for a in range(2):
                    nxt = comp[(i + 1 + a) % len(comp)]
                    out = int(rng.choice(later))
                    p_out = float(rng.choice([0.1, 0.25, 0.5]))
                    b.add_choice(s, f"a{a}", {nxt: 1.0 - p_out, out: p_out} if nxt != out
                                 else {nxt: 1.0})
                    rewards.append(float(rng.integers(1, 10)))
    m = b.build()
    target = np.zeros(m.n_states, dtype=bool)
    target[0] = True
    return m, target, np.array(rewards)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("minimize", [False, True])
def test_layers_of_several_cycles_solved_together_match_one_system(seed, minimize, monkeypatch):
    import checker.rewards as rw
    from checker.rewards import reachability_reward

    m, target, r = _layered_components(seed)
    by_layers = reachability_reward(m, target, r, minimize=minimize)
    assert by_layers.method == "topological"
    monkeypatch.setattr(rw, "_components", lambda system: None)
    whole = reachability_reward(m, target, r, minimize=minimize)
    assert whole.method == "policy"
    np.testing.assert_allclose(by_layers.values, whole.values, rtol=1e-12)
    assert np.all(by_layers.lower <= whole.values * (1 + 1e-12))
    assert np.all(whole.values <= by_layers.upper * (1 + 1e-12))
