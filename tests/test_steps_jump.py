"""Step-bounded rewards (``C<=k``, ``I=k``, ``C<=k discount=g``) for large ``k``: the jump
over the remaining steps of :meth:`checker.rewards._Steps.run` against Storm's exact
values and against the plain iteration of every step, and chains it must not jump
(a period that does not divide :data:`checker.rewards._JUMP_EVERY`)."""

from __future__ import annotations

import sys
from fractions import Fraction

import numpy as np
import pytest

from checker import rewards as rw
from checker.discounted import random_mdp
from ltlmdp.mdp import MDPBuilder
from storm_rewards import random_reward_model, storm_values

#: Storm's exact value may lie this far (relative) outside our bounds: they bound the
#: model of the rounded probabilities, rows rescaled to sum to 1 (as tests/test_rewards_storm)
SLACK = Fraction(1, 10**12)


def _contains(lo: float, hi: float, ref: Fraction) -> bool:
    return Fraction(lo) <= ref * (1 + SLACK) + SLACK and ref * (1 - SLACK) - SLACK <= Fraction(hi)


@pytest.fixture
def long_integers():
    """Storm's exact values after thousands of steps have more digits than Python reads
    from text by default."""
    old = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)
    yield
    sys.set_int_max_str_digits(old)


def test_the_jump_keeps_storms_exact_value_inside_the_bounds(tmp_path, monkeypatch,
                                                             long_integers):
    """Blocks of 32 steps (so that the jump happens within a thousand), MDPs (max and min)
    and DTMCs, cumulative, instantaneous and discounted cumulative rewards."""
    pytest.importorskip("stormpy")
    monkeypatch.setattr(rw, "_JUMP_EVERY", 32)
    jumped = total = 0
    for seed in range(10):
        rng = np.random.default_rng(1000 + seed)
        dtmc = seed % 3 == 0
        model = random_reward_model(rng, n=int(rng.integers(4, 10)), dtmc=dtmc)
        k = 1001 + seed
        q = "=" if dtmc else ("max=" if seed % 2 else "min=")
        minimize = q == "min="
        r, w = model.choice_reward.astype(float), model.state_reward.astype(float)
        cases = [
            (f"R{q}? [ C<={k} ]", rw.cumulative_reward(model.mdp, r, k, minimize=minimize)),
            (f"R{q}? [ I={k} ]", rw.instantaneous_reward(model.mdp, w, k, minimize=minimize)),
            (f"R{q}? [ C<={k} discount=99/100 ]",
             rw.cumulative_reward(model.mdp, r, k, minimize=minimize, discount=0.99)),
        ]
        for prop, res in cases:
            ref = storm_values(tmp_path, model, prop)
            for s, want in enumerate(ref):
                assert _contains(float(res.lower[s]), float(res.upper[s]), want), \
                    (seed, prop, s, float(res.lower[s]), float(res.upper[s]), float(want))
                assert abs(float(res.values[s]) - float(want)) <= 1e-9 * max(1.0, abs(float(want))), \
                    (seed, prop, s, float(res.values[s]), float(want))
            jumped += res.iterations < k
            total += 1
    # most of these chains settle (aperiodic, or of a period dividing 32) and jump
    assert jumped >= total // 2, (jumped, total)


def test_most_random_models_jump_and_the_jump_agrees_with_every_step(monkeypatch):
    """Random MDPs of 300 states (rewards of both signs), k = 30,011: the jump's bounds
    and those of all steps both contain the exact value, so they meet; the jump's value
    lies within both bounds' widths of the plain one. The models of absorbing states
    (several gains: the block differences of states differ for ever) and the slowly mixing
    local one do not jump within k; the others do."""
    k = 30_011
    jumps = 0
    for seed in range(6):
        m = random_mdp(300, 3, 3, locality=None if seed % 2 else 4, absorbing=seed % 3, rng=seed)
        rng = np.random.default_rng(seed)
        r = rng.integers(-3, 6, size=m.n_choices).astype(float)
        minimize = seed % 2 == 1
        fast = rw.cumulative_reward(m, r, k, minimize=minimize)
        with monkeypatch.context() as mp:
            mp.setattr(rw, "_JUMP_EVERY", 10**12)
            plain = rw.cumulative_reward(m, r, k, minimize=minimize)
        assert plain.iterations == k
        jumps += fast.iterations < k
        lo = np.maximum(fast.lower, plain.lower)
        hi = np.minimum(fast.upper, plain.upper)
        assert np.all(lo <= hi), seed
        assert np.all(np.abs(fast.values - plain.values) <= fast.delta + plain.delta), seed
        # (the jump is taken only when it costs less than the remaining steps' rounding)
        assert fast.delta <= 2 * plain.delta, (seed, fast.delta, plain.delta)
    assert jumps >= 3, jumps


def _cycle(n: int) -> object:
    b = MDPBuilder()
    b.add_states(n)
    for s in range(n):
        b.add_choice(s, "next", {(s + 1) % n: 1.0})
    return b.build()


@pytest.mark.parametrize("period", [7, 961])
def test_a_cycle_whose_period_does_not_divide_the_block_is_stepped_to_the_end(period):
    """Reward 1 at state 0 of a cycle: ``C<=k`` at state s counts the visits of state 0
    among the first k states from s, exactly; the block differences never settle, so no
    jump is taken."""
    m = _cycle(period)
    r = np.zeros(m.n_choices)
    r[0] = 1.0
    k = 20_000 + 3
    res = rw.cumulative_reward(m, r, k)
    assert res.iterations == k
    for s in range(period):
        first = (period - s) % period          # the first step at state 0
        want = 0 if first >= k else (k - 1 - first) // period + 1
        assert res.lower[s] <= want <= res.upper[s]
        assert res.values[s] == want


def test_a_cycle_whose_period_divides_the_block_jumps_exactly():
    """Period 8 divides the block: every block adds the same 120 visits, the jump is
    taken and the counts stay exact."""
    period = 8
    m = _cycle(period)
    r = np.zeros(m.n_choices)
    r[0] = 1.0
    k = 1_000_000 + 5
    res = rw.cumulative_reward(m, r, k)
    assert res.iterations < 5 * rw._JUMP_EVERY
    for s in range(period):
        first = (period - s) % period
        want = (k - 1 - first) // period + 1
        assert res.lower[s] <= want <= res.upper[s], (s, res.lower[s], want, res.upper[s])
        assert abs(res.values[s] - want) <= 1e-9 * want
