"""Long-run average rewards and steady-state probabilities (:mod:`checker.longrun`) against
Storm's exact answers (``R{"r"}max=? [ LRA ]``, ``LRAmax=? [ "a" ]``, exact arithmetic:
Storm solves each MEC's gain by an LP), every state initial, on random MDPs and Markov
chains with state and action rewards; and the shapes that stress the method: many small
end components at once, periodic components, slowly mixing ones."""

from __future__ import annotations

import numpy as np
import pytest

from checker.longrun import GAIN_TOLERANCE, component_gains, long_run_average
from ltlmdp.mdp import MDP, MDPBuilder
from storm_rewards import random_reward_model, storm_values

TOL = 1e-9


def _agree(v, lo, hi, exact):
    exact = np.array([float(x) for x in exact])
    scale = np.maximum(1.0, np.abs(exact))
    assert np.all(np.abs(v - exact) <= TOL * scale), (v, exact)
    assert np.all(lo <= exact + 1e-12 * scale) and np.all(exact <= hi + 1e-12 * scale), (lo, exact, hi)
    assert np.all(lo <= v) and np.all(v <= hi)


def _storm_case(tmp_path, seed: int, n_max: int = 11) -> int:
    """The long-run reward and probability against Storm (max and min on an MDP); returns
    how many values it compared (2 on a DTMC, 4 on an MDP)."""
    rng = np.random.default_rng(seed)
    dtmc = seed % 3 == 0
    m = random_reward_model(rng, dtmc=dtmc, n=int(rng.integers(3, n_max)))
    compared = 0
    for minimize in ((False,) if dtmc else (False, True)):
        opt = "" if dtmc else ("min" if minimize else "max")
        exact = storm_values(tmp_path, m, f'R{{"r"}}{opt}=? [ LRA ]')
        _agree(*long_run_average(m.mdp, m.state_reward, m.action_reward, minimize=minimize), exact)
        exact = storm_values(tmp_path, m, f'LRA{opt}=? [ "a" ]')
        _agree(*long_run_average(m.mdp, m.labels["a"].astype(float), None, minimize=minimize), exact)
        compared += 2
    return compared


@pytest.mark.storm
@pytest.mark.parametrize("seed", range(30))
def test_agrees_with_storm(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _storm_case(tmp_path, seed) == (2 if seed % 3 == 0 else 4)


@pytest.mark.storm
@pytest.mark.parametrize("seed", range(4))
def test_agrees_with_storm_on_larger_models(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _storm_case(tmp_path, 500 + seed, n_max=60) == (2 if (500 + seed) % 3 == 0 else 4)


@pytest.mark.storm
@pytest.mark.slow
@pytest.mark.parametrize("seed", range(30, 400))
def test_agrees_with_storm_many(tmp_path, seed):
    pytest.importorskip("stormpy")
    assert _storm_case(tmp_path, seed, n_max=11 if seed % 2 else 60) == (2 if seed % 3 == 0 else 4)


def test_many_small_end_components_at_once():
    from benchmarks.bench_reward_bounded import many_mecs

    m = many_mecs(3000, 3)
    sr, ar = m.state_rewards["r"], m.action_rewards["r"]
    r = sr[m.choice_state] + ar
    for minimize in (False, True):
        comp, internal, g, lo, hi = component_gains(m, r, minimize=minimize)
        assert len(g) == 3000 and np.all(hi - lo <= GAIN_TOLERANCE * np.maximum(1, np.abs(g)) * 10)
        # each ring of 3 states: enumerate its 8 memoryless policies exactly
        size = 3
        rr = r[:2 * 3000 * size].reshape(3000, size, 2)
        best = None
        for pol in range(8):
            ch = [(pol >> i) & 1 for i in range(size)]
            # chain on the ring: choice 0 -> next; choice 1 -> next/after 1/2
            P = np.zeros((size, size))
            for i, c in enumerate(ch):
                P[i, (i + 1) % size] += 1.0 if c == 0 else 0.5
                if c:
                    P[i, (i + 2) % size] += 0.5
            A = np.vstack([P.T - np.eye(size), np.ones(size)])
            pi = np.linalg.lstsq(A, np.r_[np.zeros(size), 1.0], rcond=None)[0]
            gain = (rr[:, np.arange(size), ch] * pi).sum(axis=1)
            best = gain if best is None else (np.minimum(best, gain) if minimize else np.maximum(best, gain))
        mec_first = comp[np.arange(0, 3000 * size, size)]
        assert np.allclose(g[mec_first], best, atol=1e-12, rtol=1e-12)
        v, vlo, vhi = long_run_average(m, sr, ar, minimize=minimize)
        assert np.all(vlo <= v) and np.all(v <= vhi) and float((vhi - vlo).max()) < 1e-8
        # a ring state can only leave... never: its value is its ring's gain
        assert np.allclose(v[:3000 * size], np.repeat(best, size), atol=1e-9)


def test_a_periodic_component_converges():
    """A deterministic cycle of 4 states (period 4): value iteration without the aperiodic
    self-loop would oscillate forever."""
    b = MDPBuilder()
    b.add_states(4)
    for s in range(4):
        b.add_choice(s, "next", {(s + 1) % 4: 1.0})
    b.add_choice(0, "skip", {2: 1.0})
    m = b.build()
    sr = np.array([4.0, 0.0, 1.0, 0.0])
    v, lo, hi = long_run_average(m, sr, None)
    assert np.allclose(v, 5 / 3) and np.all(hi - lo < 1e-10)     # 0 -> 2 -> 3 -> 0: (4 + 1 + 0) / 3
    v, lo, hi = long_run_average(m, sr, None, minimize=True)
    assert np.allclose(v, 5 / 4) and np.all(hi - lo < 1e-10)     # the whole cycle


def test_a_slowly_mixing_chain_is_exact():
    """A birth-death chain of 2000 states drifting back to 0 (a geometric stationary
    distribution): the gain of the reward 1 at state 1 is its mass."""
    n = 2000
    b = MDPBuilder()
    b.add_states(n)
    p = 0.45
    for s in range(n):
        up, down = min(s + 1, n - 1), max(s - 1, 0)
        dist = {up: p} if up != down else {up: 1.0}
        if up != down:
            dist[down] = dist.get(down, 0.0) + 1 - p
        b.add_choice(s, "a", dist)
    m = b.build()
    m = MDP.from_arrays(m.row_starts, m.indptr, m.succ, m.prob, kind="dtmc")
    sr = np.zeros(n)
    sr[1] = 1.0
    v, lo, hi = long_run_average(m, sr, None)
    P = m.matrix.toarray()     # (the stationary distribution by a dense solve)
    A = np.vstack([P.T - np.eye(n), np.ones(n)])
    exact = np.linalg.lstsq(A, np.r_[np.zeros(n), 1.0], rcond=None)[0][1]
    assert np.allclose(v, exact, rtol=1e-9) and np.all(lo <= exact * (1 + 1e-9)) and np.all(exact * (1 - 1e-9) <= hi)


def test_steady_state_of_a_chain_with_two_bottom_sccs():
    """From state 0: 1/3 into the cycle {1, 2} (a holds at 1), 2/3 into the absorbing 3 (a holds)."""
    m = MDP.from_arrays([0, 1, 2, 3, 4], [0, 2, 3, 4, 5], [1, 3, 2, 1, 3],
                        [1 / 3, 2 / 3, 1.0, 1.0, 1.0], kind="dtmc")
    a = np.array([0.0, 1.0, 0.0, 1.0])
    v, lo, hi = long_run_average(m, a, None)
    assert np.allclose(v, [1 / 6 + 2 / 3, 0.5, 0.5, 1.0], rtol=1e-12)
    assert np.all(lo <= v) and np.all(v <= hi)


def test_rewards_are_checked():
    m = MDP.from_arrays([0, 1], [0, 1], [0], [1.0])
    with pytest.raises(ValueError, match="shape"):
        long_run_average(m, np.zeros(2), None)
    with pytest.raises(ValueError, match="finite"):
        long_run_average(m, None, np.array([np.nan]))
    assert long_run_average(m, None, None)[0].tolist() == [0.0]
