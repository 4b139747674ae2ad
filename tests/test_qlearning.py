"""The model-free learners (synth.qlearning) and ``learn --method``: the mode construction, the
greedy controller, exact certification, and seeded statistical checks on the shared models."""

from __future__ import annotations

import json

import numpy as np
import pytest

import checker
from ltlmdp.automata.rabin import RabinAutomaton
from ltlmdp.automata.translate import translate
from ltlmdp.errors import AutomatonError, ParameterError, PolicyError
from ltlmdp.io import load_model
from ltlmdp.models.gridworld import SADIGH_SPEC, gridworld
from ltlmdp.product import build_product
from synth.qlearning import (
    QCertifier,
    QLearningResult,
    committed_live_states,
    greedy_controller,
    q_learn,
)


def _aut(f):
    a = translate(f)
    return a.degeneralize() if a.is_generalized else a


def test_committed_live_states_by_hand():
    # q0 -a-> q1 (Inf), q1 -a-> q1, q1 -!a-> q2 (Fin), q2 -> q2; q0 -!a-> q0
    aut = RabinAutomaton.from_table(["a"], [[0, 1], [2, 1], [2, 2]], 0,
                                    [([False, False, True], [[False, True, False]])])
    assert committed_live_states(aut, 0).tolist() == [True, True, False]
    # with q0 in Fin, q0 can still start a committed run: it leaves Fin on "a"
    aut2 = RabinAutomaton.from_table(["a"], [[0, 1], [2, 1], [2, 2]], 0,
                                     [([True, False, True], [[False, True, False]])])
    assert committed_live_states(aut2, 0).tolist() == [False, True, False]


def test_greedy_controller_commits_where_the_jump_is_greedy():
    m = load_model("example:grid5x5")
    aut = _aut("GF start & GF goal & G !trap")
    prod = build_product(m, aut)
    nq, k = aut.n_states, 4
    modes = 1 + aut.n_pairs
    q = np.zeros((m.n_states * nq * modes, k + aut.n_pairs))
    best = checker.max_probability(prod)
    local = best.policy - prod.mdp.row_starts[:-1]
    rows = (prod.state_mdp * nq + prod.state_aut) * modes
    q[rows + 1, local] = 1.0           # mode 1: the optimal action
    q[rows[::2], k] = 2.0              # mode 0: jump in every other product state
    q[rows[1::2], local[1::2]] = 1.5   # ... and act (without committing) in the others
    res = QLearningResult("q-limit-reach", q, modes, (0,), k, 0, 0, 0, 0, 0, 0, 0.0)
    ctl = greedy_controller(res, prod)
    assert ctl.update[::2, 0].tolist() == [1] * len(rows[::2])
    assert ctl.update[1::2, 0].tolist() == [0] * len(rows[1::2])
    assert (ctl.update[:, 1] == 1).all()
    assert (ctl.choice[1::2, 0] == local[1::2]).all() and (ctl.choice[::2, 0] == -1).all()
    assert (ctl.choice[:, 1] == local).all()
    v = checker.verify_policy(prod, ctl)
    assert v.probability == best.pmax and v.kind == "product-controller"
    assert checker.recheck_certificate(m, aut, ctl, v.certificate)


@pytest.mark.parametrize("method", ["q-rabin", "q-limit-reach", "q-two-discount"])
def test_runs_are_reproducible_and_certified_on_the_true_model(method):
    m = gridworld()
    aut = _aut(SADIGH_SPEC)
    cert = QCertifier(m, aut)
    a = q_learn(m, aut, method=method, episodes=20, steps_per_episode=100, seed=4, evaluate=cert,
                evaluate_every=500)
    b = q_learn(m, aut, method=method, episodes=20, steps_per_episode=100, seed=4)
    assert np.array_equal(a.q, b.q) and (a.resets_violation, a.jumps) == (b.resets_violation, b.jumps)
    assert [c[0] for c in a.curve] == [500, 1000, 1500, 2000]
    v = cert.verify(a)
    assert (a.curve[-1][1], a.curve[-1][2]) == (v.probability, v.probability_one)
    checker.require_within_pmax(v, checker.max_probability(cert.product))
    if method == "q-rabin":
        assert a.modes == 1 and a.jumps == 0 and v.kind == "product"
    else:
        assert a.modes == 2 and a.jumps > 0 and v.kind == "product-controller"
    assert a.steps == 2000 and a.seconds > 0 and b.seconds > 0


def test_the_mode_learner_reaches_what_one_pair_cannot():
    """twopairs (Mungojerrie) on its automaton with one Rabin pair per FG disjunct: Pmax 1 needs
    a different pair in each region, so Algorithm 1 (one pair at a time) stays at 2/3 (README,
    Theorem 1). The two-discount learner commits to a pair per region and certifies 1: 18 of 20
    seeds at 20,000 steps (measured, seeds 0-19); if a seed succeeded with probability 0.8
    only, 6 or more of 8 would still happen with probability 0.8. (The translator's own,
    smallest automaton for this formula has one pair, on which every learner can reach 1.)"""
    from ltlmdp.automata.translate import state_based_forms
    from ltlmdp.models.counterexamples import two_pairs_model
    from synth.env import MDPSimulator, ProductEnv
    from synth.learning import PolicyCertifier, learn

    m = two_pairs_model()
    aut = state_based_forms("(FG goal0 | FG goal1) & G !trap")["degeneralized"]
    assert aut.n_pairs == 2
    cert = QCertifier(m, aut)
    ok = sum(cert(q_learn(m, aut, method="q-two-discount", episodes=100, steps_per_episode=200,
                          seed=seed))[1] for seed in range(8))
    assert ok >= 6
    pc = PolicyCertifier(m, aut)
    for i in range(aut.n_pairs):  # Algorithm 1, each pair: 2/3 at most (Pmax of one pair's ECs)
        res = learn(ProductEnv(MDPSimulator(m), aut), episodes=100, steps_per_episode=200, pair=i, seed=0)
        assert pc(res.policy)[0] <= 2 / 3 + 1e-12


def test_bad_parameters():
    m = gridworld()
    aut = _aut(SADIGH_SPEC)
    for kw, msg in [({"method": "q-bogus"}, "method"), ({"lr": 0.0}, "step size"),
                    ({"zeta": 1.0}, "zeta"),
                    ({"method": "q-two-discount", "gamma_b": 0.99999}, "gamma_b"),
                    ({"explore": "rmax"}, "explore"), ({"episode_reset": "x"}, "episode_reset"),
                    ({"pair": 5}, "pair")]:
        # a bad parameter is a ParameterError (as in synth.discounted); a pair the
        # automaton does not have is an AutomatonError
        with pytest.raises(AutomatonError if kw.keys() == {"pair"} else ParameterError, match=msg):
            q_learn(m, aut, episodes=1, steps_per_episode=1, **kw)
    with pytest.raises(ParameterError, match="gamma"):  # a bad parameter, as in synth.discounted
        q_learn(m, aut, episodes=1, steps_per_episode=1, method="q-rabin", gamma=1.0)
    gen = translate("GF start & GF goal")
    if gen.is_generalized:
        with pytest.raises(AutomatonError, match="degeneralize"):
            q_learn(m, gen, episodes=1, steps_per_episode=1)


def _learn(argv, capsys):
    from clirun import run_cli

    return run_cli(["learn", *argv])


@pytest.mark.parametrize("method", ["q-rabin", "q-limit-reach", "q-two-discount"])
def test_learn_method_json_has_the_keys_of_algorithm1(method, capsys, tmp_path):
    base = ["gridworld", "--ltl", "GF A & GF B & G !C", "--seed", "2", "--episodes", "30",
            "--eval-every", "2000", "--json"]
    rc0, out0, _ = _learn(base, capsys)
    rc, out, err = _learn(base + ["--method", method], capsys)
    assert rc in (0, 1) and rc0 in (0, 1), err
    a, b = json.loads(out0), json.loads(out)
    assert set(a) <= set(b) and set(a["learned"]) <= set(b["learned"]) and set(a["settings"]) <= set(b["settings"])
    assert b["method"] == b["settings"]["method"] == method and a["method"] == "algorithm1"
    assert b["settings"]["lr"] == 0.1 and b["settings"]["alpha"] is None
    assert [c[0] for c in b["curve"]] == [2000, 4000, 6000]
    assert b["learned"]["steps"] == 6000
    assert rc == (0 if b["learned"]["probability_one"] else 1)
    if method == "q-rabin":
        assert b["pair"] == 0
        rc, _out, err = _learn(base[:-1] + ["--method", method, "--policy-out", str(tmp_path / "p.json")],
                               capsys)
        assert rc in (0, 1), err
        from clirun import run_cli

        rc, out, err = run_cli(["check", "gridworld", "--ltl", "GF A & GF B & G !C", "--policy",
                                str(tmp_path / "p.json"), "--json"])
        assert rc == 0 and json.loads(out)["policy"]["probability"] == b["learned"]["certified_probability"]
    else:
        assert b["pair"] is None and b["commits_to"] == [0]
        assert b["learned"]["jumps"] > 0 and "resets_target" in b["learned"]


def test_learn_method_errors(capsys, tmp_path):
    base = ["gridworld", "--ltl", "GF A & GF B & G !C", "--episodes", "2", "--steps", "5"]
    for extra, msg in [(["--method", "q-rabin", "--alpha", "0.5"], "--alpha"),
                       (["--method", "q-rabin", "--sweep-every", "5"], "--sweep-every"),
                       (["--method", "q-limit-reach", "--explore", "rmax"], "rmax"),
                       (["--method", "q-limit-reach", "--zeta", "1"], "--zeta"),
                       (["--method", "q-two-discount", "--gamma-b", "0.99995"], "--gamma-b"),
                       (["--method", "q-rabin", "--gamma", "1"], "--gamma"),
                       (["--method", "q-rabin", "--lr", "0"], "--lr"),
                       (["--method", "bogus"], "--method")]:
        rc, out, err = _learn(base + extra, capsys)
        assert rc == 2 and out == "" and len(err.splitlines()) == 1 and msg in err, (extra, err)
    assert not (tmp_path / "p.json").exists()
