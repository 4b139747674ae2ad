"""Reward-bounded reachability (:mod:`checker.reward_bounded`) against Storm's exact answers.

Two oracles, both Storm in exact arithmetic, every state of the model initial:

- Storm's own reward-bounded until (its ``MultiDimensionalRewardUnfolding``) for
  ``"a" U{"r"}<=k "b"`` / ``<k`` and ``F{"r"}>=k "b"`` / ``>k`` (Storm refuses a lower
  bound with a left operand other than ``true``). Storm 2.0 answers 1 at an initial state
  that satisfies neither operand of a reward-bounded until (its memory structure sends
  such a state to "satisfied"), and non-zero values for ``U{"r"}<0``: the comparison is
  made on the states of the left or right operand, and the bound 0 with ``<`` is left to
  the second oracle.
- the model times the accumulated reward, built here (:func:`storm_rewards.unfolded_drn`),
  with Storm's unbounded until on it: every relation, negative and zero bounds, and
  lower bounds with a left operand.

The QComp instances with reward-bounded results (firewire's ``deadline``, eajs's
``ProbUtil``) are checked against the exact references of their ``index.json``: the
small ones here, the others (up to 872,410 states) under ``-m slow``.
"""

from __future__ import annotations

import json
import math
import sys
from fractions import Fraction

import numpy as np
import pytest

from checker.reward_bounded import MAX_LEVELS, reward_bounded_reachability
from ltlmdp.errors import PropertyError
from ltlmdp.mdp import MDPBuilder
from storm_rewards import random_reward_model, storm_unfolded, storm_values

TOL = 1e-9


def _agree(v, lo, hi, exact, where=None):
    exact = np.array([float(x) for x in exact])
    sel = np.ones(len(v), dtype=bool) if where is None else where
    assert np.all(np.abs(v[sel] - exact[sel]) <= TOL), (v[sel], exact[sel])
    assert np.all(lo[sel] <= exact[sel] + 1e-12) and np.all(exact[sel] <= hi[sel] + 1e-12)
    assert np.all(lo <= v) and np.all(v <= hi) and np.all(lo >= 0) and np.all(hi <= 1)


def _storm_case(tmp_path, seed: int) -> int:
    """Checks every relation, max and min, against Storm; returns how many it compared."""
    rng = np.random.default_rng(seed)
    compared = 0
    m = random_reward_model(rng, dtmc=seed % 3 == 0)
    n = m.mdp.n_states
    a, b = m.labels["a"], m.labels["b"]
    for rel in ("<=", "<", ">=", ">"):
        for minimize in (False, True):
            k = int(rng.integers(1 if rel == "<" else 0, 7))
            op = "Pmin=?" if minimize else "Pmax=?"
            if rel in ("<=", "<"):
                left, prop = a, f'{op} [ "a" U{{"r"}}{rel}{k} "b" ]'
            else:
                left, prop = np.ones(n, dtype=bool), f'{op} [ F{{"r"}}{rel}{k} "b" ]'
            exact = storm_values(tmp_path, m, prop, as_mdp=True)
            v, lo, hi = reward_bounded_reachability(m.mdp, left, b, m.choice_reward, k, rel,
                                                    minimize=minimize)
            _agree(v, lo, hi, exact, left | b)
            assert np.all(v[~(left | b)] == 0.0)
            compared += 1
    return compared


def _unfolded_case(tmp_path, seed: int, big: bool = False) -> int:
    """As :func:`_storm_case`, against Storm on the unfolded model; returns how many."""
    rng = np.random.default_rng(seed)
    compared = 0
    if big:   # rewards mostly 0: large components and end components of reward-0 choices
        m = random_reward_model(rng, n=int(rng.integers(20, 50)), dtmc=seed % 4 == 0,
                                state_values=(0, 0, 0, 0, 1), action_values=(0, 0, 0, 0, 0, 1, 2),
                                label_p=0.6, absorbing_p=0.05)
    else:
        m = random_reward_model(rng, dtmc=seed % 3 == 0)
    a, b = m.labels["a"], m.labels["b"]
    for rel in ("<=", "<", ">=", ">"):
        for minimize in (False, True):
            k = int(rng.integers(-1, 7))
            exact = storm_unfolded(tmp_path, m, a, b, k, rel, minimize)
            v, lo, hi = reward_bounded_reachability(m.mdp, a, b, m.choice_reward, k, rel,
                                                    minimize=minimize)
            _agree(v, lo, hi, exact)
            compared += 1
    return compared


@pytest.mark.storm
@pytest.mark.parametrize("seed", range(25))
def test_agrees_with_storms_reward_bounded_until(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _storm_case(tmp_path, seed) == 8


@pytest.mark.storm
@pytest.mark.slow
@pytest.mark.parametrize("seed", range(25, 400))
def test_agrees_with_storms_reward_bounded_until_many(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _storm_case(tmp_path, seed) == 8


@pytest.mark.storm
@pytest.mark.parametrize("seed", range(25))
def test_agrees_with_the_unfolded_model(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _unfolded_case(tmp_path, seed) == 8


@pytest.mark.storm
@pytest.mark.parametrize("seed", range(6))
def test_agrees_with_the_unfolded_model_on_large_reward_zero_components(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _unfolded_case(tmp_path, 1000 + seed, big=True) == 8


@pytest.mark.storm
@pytest.mark.slow
@pytest.mark.parametrize("seed", range(25, 300))
def test_agrees_with_the_unfolded_model_many(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _unfolded_case(tmp_path, seed) == 8
    assert _unfolded_case(tmp_path, 1000 + seed, big=True) == 8


# ------------------------------------------------------------------ QComp
def _reference(value) -> Fraction:
    if isinstance(value, dict):
        return Fraction(int(value["num"]), int(value["den"]))
    return Fraction(str(value))


def _qcomp(bench_data, family: str, prop: str):
    """(file, constants, reference, states) of each reward-bounded result of *family*."""
    sys.set_int_max_str_digits(0)
    idx = json.loads((bench_data / "qcomp" / family / "index.json").read_text())
    out = []
    for f in idx["files"]:
        for ov in f.get("open-parameter-values", []):
            for r in ov.get("results", []):
                if r["property"] == prop:
                    consts = {v["name"]: v["value"] for v in ov["values"]}
                    out.append((f["original-file"][0], consts, _reference(r["value"]),
                                ov["states"][0]["number"]))
    return out


def _firewire(bench_data, consts, ref):
    from ltlmdp.io import load_model

    m = load_model(bench_data / "qcomp" / "firewire" / "firewire.false.prism", constants=consts)
    s1, s2 = m.valuations.column("s1"), m.valuations.column("s2")
    target = ((s1 == 8) & (s2 == 7)) | ((s1 == 7) & (s2 == 8))
    v, lo, hi = reward_bounded_reachability(m, np.ones(m.n_states, dtype=bool), target,
                                            m.action_rewards["time"], consts["deadline"], "<=",
                                            minimize=True)
    return m, v, lo, hi


def _eajs(bench_data, file, consts, ref):
    from ltlmdp.io import load_model

    m = load_model(bench_data / "qcomp" / "eajs" / file,
                   constants={"energy_capacity": consts["energy_capacity"]})
    reward = m.action_rewards["utilityLocal"] + m.state_rewards.get(
        "utilityLocal", np.zeros(m.n_states))[m.choice_state]
    v, lo, hi = reward_bounded_reachability(m, np.ones(m.n_states, dtype=bool),
                                            m.labels["emptyBattery"], reward, consts["B"], ">=")
    return m, v, lo, hi


def _check_reference(m, v, lo, hi, ref: Fraction):
    s0 = m.initial
    exact = float(ref)
    assert v[s0] == exact or math.isclose(v[s0], exact, rel_tol=TOL, abs_tol=0.0), (v[s0], exact)
    assert Fraction(float(lo[s0])) <= ref <= Fraction(float(hi[s0])), (lo[s0], hi[s0], exact)
    if ref == 0:   # decided by graph: exactly 0
        assert v[s0] == lo[s0] == hi[s0] == 0.0


@pytest.mark.parametrize("deadline", [200, 400, 600, 800])
def test_firewire_deadline_delay_3(bench_data, deadline):
    cases = {c[1]["deadline"]: c for c in _qcomp(bench_data, "firewire", "deadline")
             if c[0] == "firewire.false.prism" and c[1]["delay"] == 3}
    _file, consts, ref, _states = cases[deadline]
    _check_reference(*_firewire(bench_data, consts, ref), ref)


@pytest.mark.slow
@pytest.mark.parametrize("deadline", [200, 400, 600, 800])
def test_firewire_deadline_delay_36(bench_data, deadline):
    cases = {c[1]["deadline"]: c for c in _qcomp(bench_data, "firewire", "deadline")
             if c[0] == "firewire.false.prism" and c[1]["delay"] == 36}
    _file, consts, ref, _states = cases[deadline]
    _check_reference(*_firewire(bench_data, consts, ref), ref)


def test_eajs_probutil_small(bench_data):
    (file, consts, ref, _states), = [c for c in _qcomp(bench_data, "eajs", "ProbUtil")
                                     if c[0] == "eajs.2.prism"]
    _check_reference(*_eajs(bench_data, file, consts, ref), ref)


@pytest.mark.slow
@pytest.mark.parametrize("n", [3, 4])
def test_eajs_probutil_large(bench_data, n):
    (file, consts, ref, _states), = [c for c in _qcomp(bench_data, "eajs", "ProbUtil")
                                     if c[0] == f"eajs.{n}.prism"]
    _check_reference(*_eajs(bench_data, file, consts, ref), ref)


def test_the_qcomp_results_up_to_a_million_states_are_all_covered(bench_data):
    fw = [c for c in _qcomp(bench_data, "firewire", "deadline") if c[0] == "firewire.false.prism"]
    ea = [c for c in _qcomp(bench_data, "eajs", "ProbUtil") if c[3] <= 1_000_000]
    assert sorted((c[1]["delay"], c[1]["deadline"]) for c in fw) == [
        (d, t) for d in (3, 36) for t in (200, 400, 600, 800)]
    assert sorted(c[0] for c in ea) == ["eajs.2.prism", "eajs.3.prism", "eajs.4.prism"]


# ------------------------------------------------------------------ shapes and input
def _chain(n_steps: int, reward: int):
    """0 -> 1 -> ... -> n_steps (the target), each step earning *reward*; the target absorbing."""
    b = MDPBuilder()
    b.add_states(n_steps + 1)
    for s in range(n_steps):
        b.add_choice(s, "go", {s + 1: 0.5, s: 0.5})
    b.add_choice(n_steps, "stay", {n_steps: 1.0})
    m = b.build()
    rew = np.full(m.n_choices, reward)
    rew[-1] = 0
    goal = np.zeros(m.n_states, dtype=bool)
    goal[-1] = True
    return m, rew, goal


def test_no_path_within_the_budget_is_exactly_zero():
    m, rew, goal = _chain(5, 1)
    every = np.ones(m.n_states, dtype=bool)
    v, lo, hi = reward_bounded_reachability(m, every, goal, rew, 4, "<=")
    assert v[0] == lo[0] == hi[0] == 0.0 and v[1] > 0
    v, lo, hi = reward_bounded_reachability(m, every, goal, rew, 5, "<=")
    assert v[0] == pytest.approx(0.5 ** 5, rel=1e-12)


def test_a_common_divisor_of_the_rewards_is_divided_out():
    m, rew, goal = _chain(4, 1)
    every = np.ones(m.n_states, dtype=bool)
    for rel, k in (("<=", 7), ("<", 7), (">=", 5), (">", 5)):
        one = reward_bounded_reachability(m, every, goal, rew, k, rel)
        three = reward_bounded_reachability(m, every, goal, 3 * rew, 3 * k + (1 if rel in ("<=", ">") else 0), rel)
        assert np.array_equal(one[0], three[0]), rel


def test_a_huge_budget_stops_where_the_levels_repeat():
    m, rew, goal = _chain(3, 1)
    every = np.ones(m.n_states, dtype=bool)
    v, lo, hi = reward_bounded_reachability(m, every, goal, rew, MAX_LEVELS - 1, "<=")
    assert v[0] == 1.0 and lo[0] <= 1.0 <= hi[0]
    with pytest.raises(PropertyError, match="levels"):
        reward_bounded_reachability(m, every, goal, rew, MAX_LEVELS, "<=")


def test_bad_rewards_and_bounds_are_clear_errors():
    m, rew, goal = _chain(2, 1)
    every = np.ones(m.n_states, dtype=bool)
    half = rew.astype(float)
    half[0] = 0.5
    with pytest.raises(PropertyError, match=r"0\.5.*not an integer") as exc:
        reward_bounded_reachability(m, every, goal, half, 2, "<=")
    assert exc.value.not_supported
    for bad in (-1.0, math.nan, math.inf):
        r = rew.astype(float)
        r[1] = bad
        with pytest.raises(PropertyError, match="reward"):
            reward_bounded_reachability(m, every, goal, r, 2, "<=")
    with pytest.raises(PropertyError, match="negative"):
        reward_bounded_reachability(m, every, goal, -rew, 2, "<=")
    with pytest.raises(PropertyError, match="not an integer"):
        reward_bounded_reachability(m, every, goal, rew, 2.5, "<=")
    with pytest.raises(ValueError, match="relation"):
        reward_bounded_reachability(m, every, goal, rew, 2, "==")
    with pytest.raises(ValueError, match="shape"):
        reward_bounded_reachability(m, every, goal, rew[:-1], 2, "<=")
