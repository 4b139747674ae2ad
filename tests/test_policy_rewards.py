"""The expected rewards of a given or learned policy (``checker.policy_reward``,
``verify_policy(reward=)``, ``ltlmdp check --policy --prop``, ``ltlmdp learn``'s
``discounted_return``) against independent answers: Storm's exact ones on the Markov
chain the policy induces, written here from the model and the policy alone (exact
fractions, the policy's choices kept); a dense solve of the defining equations, summed
transition by transition; synth's evaluation of the paper's utility."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest

import checker
from checker import (FiniteMemoryController, MemorylessPolicy, ModelReward, ProductController,
                     ProductReturn, StochasticPolicy)
from clirun import run_cli
from ltlmdp.automata import translate
from ltlmdp.io import load_model
from ltlmdp.product import build_product
from storm_rewards import random_reward_model

SPEC = "GF start & GF goal & G !trap"


def _chain_drn(m, pick: list[dict[int, Fraction]]) -> str:
    """The DTMC of the policy that takes, in state s, choice j of s with probability
    ``pick[s][j]``: exact fractions; state rewards as they are, the action reward the
    expectation over the choices (label ``b`` kept)."""
    lines = ["@type: DTMC", "@parameters", "", "@reward_models", "r", "@nr_states",
             str(len(m.choices)), "@nr_choices", str(len(m.choices)), "@model"]
    first = m.mdp.row_starts
    for s, lst in enumerate(m.choices):
        dist: dict[int, Fraction] = {}
        ar = Fraction(0)
        for j, p in pick[s].items():
            for t, q in lst[j][1].items():
                dist[t] = dist.get(t, Fraction(0)) + p * q
            ar += p * int(m.action_reward[int(first[s]) + j])
        labs = ["init"] + (["b"] if m.labels["b"][s] else [])
        lines.append(f"state {s} [{int(m.state_reward[s])}] " + " ".join(labs))
        lines.append(f"\taction 0 [{ar}]")
        for t in sorted(dist):
            lines.append(f"\t\t{t} : {dist[t]}")
    return "\n".join(lines) + "\n"


def _storm(tmp_path, text: str, prop: str) -> list:
    """Storm's exact values (a Fraction, or ``math.inf``) at every state."""
    import math

    import stormpy

    path = tmp_path / "chain.drn"
    path.write_text(text)
    sm = stormpy.build_model_from_drn[stormpy.Rational](str(path))
    res = stormpy.model_checking(sm, stormpy.parse_properties(prop)[0],
                                 environment=stormpy.environments.exact())
    out = []
    for s in range(sm.nr_states):
        v = str(res.get_value(s))
        out.append(math.inf if v == "inf" else Fraction(v))
    return out


def _policies(rng, m):
    """A random deterministic and a random stochastic policy of the model: (policy object,
    the choice probabilities of each state)."""
    n = m.mdp.n_states
    counts = np.diff(m.mdp.row_starts)
    det = rng.integers(0, counts)
    yield MemorylessPolicy(m.mdp.row_starts[:-1] + det), [{int(det[s]): Fraction(1)} for s in range(n)]
    k = int(counts.max())
    probs = np.zeros((n, k))
    pick = []
    for s in range(n):
        w = rng.integers(0, 3, counts[s]).astype(float)
        w[int(rng.integers(counts[s]))] += 1
        frac = [Fraction(int(x), int(w.sum())) for x in w]
        probs[s, :counts[s]] = [float(f) for f in frac]
        pick.append({j: f for j, f in enumerate(frac) if f})
    yield StochasticPolicy(probs), pick


@pytest.mark.storm
@pytest.mark.parametrize("seed", range(20))
def test_model_rewards_agree_with_storm_on_the_induced_chain(tmp_path, seed):
    pytest.importorskip("stormpy")
    rng = np.random.default_rng(seed)
    m = random_reward_model(rng)
    model = m.mdp.__class__.from_arrays(m.mdp.row_starts, m.mdp.indptr, m.mdp.succ, m.mdp.prob,
                                        labels=m.labels, state_rewards={"r": m.state_reward},
                                        action_rewards={"r": m.action_reward})
    aut = translate("F b", degeneralize=True)   # (any product: the rewards read the model)
    product = build_product(model, aut)
    for pol, pick in _policies(rng, m):
        if isinstance(pol, StochasticPolicy):
            nq = aut.n_states
            arr = np.repeat(np.asarray(pol.probabilities)[:, None, :], nq, axis=1)
            pol_p, on = StochasticPolicy(arr), product
        else:
            pol_p, on = pol, model
        text = _chain_drn(m, pick)
        s0 = int(model.initial)
        for spec, prop in ((ModelReward("reachability", "r", target="b"), 'R{"r"}=? [ F "b" ]'),
                           (ModelReward("cumulative", "r", steps=6), 'R{"r"}=? [ C<=6 ]'),
                           (ModelReward("long-run", "r"), 'R{"r"}=? [ LRA ]')):
            exact = _storm(tmp_path, text, prop)[s0]
            got = checker.policy_reward(on, pol_p, spec)
            if exact == np.inf:     # (the target is not reached with probability 1)
                assert got.infinite and got.value == np.inf, (spec, got)
                continue
            e = float(exact)
            assert got.value == pytest.approx(e, rel=1e-9, abs=1e-12), (spec, got, exact)
            assert got.lower <= e + 1e-12 * max(1, e) and e - 1e-12 * max(1, e) <= got.upper
        # the discounted reward: Storm has no exact engine for it; a dense solve instead
        P = checker.induced_model(on, pol_p).mdp.matrix.toarray()
        ch = checker.induced_model(on, pol_p)
        rew = ch.mdp.state_rewards["r"] + ch.mdp.action_rewards["r"]
        want = np.linalg.solve(np.eye(len(P)) - 0.9 * P, rew)[ch.initial]
        got = checker.policy_reward(on, pol_p, ModelReward("discounted", "r", gamma=0.9))
        assert got.value == pytest.approx(want, rel=1e-11) and got.lower <= want <= got.upper


def _dense_return(P: np.ndarray, r, g, stop, on: str, pm: int) -> np.ndarray:
    """The defining equations of ProductReturn, transition by transition, solved densely."""
    n = len(P)
    A = np.eye(n)
    b = np.zeros(n)
    for x in range(n):
        for y in range(n):
            if P[x, y] == 0:
                continue
            e = (y // pm) * pm + x % pm
            if stop[e]:
                continue
            if on == "left":
                b[x] += P[x, y] * r[x]
                A[x, y] -= P[x, y] * g[x]
            else:
                b[x] += P[x, y] * r[e]
                A[x, y] -= P[x, y] * g[e]
    return np.linalg.solve(A, b)


@pytest.mark.parametrize("seed", range(6))
def test_product_returns_agree_with_the_defining_equations(seed):
    rng = np.random.default_rng(seed)
    m = load_model("example:grid5x5")
    aut = translate(SPEC, degeneralize=True)
    prod = build_product(m, aut)
    n_p, pm = prod.n_states, 3
    k_p = np.diff(prod.mdp.row_starts)
    ctl = ProductController(int(rng.integers(pm)), rng.integers(0, pm, (n_p, pm)),
                            rng.integers(0, k_p[:, None], (n_p, pm)))
    ch = checker.induced_model(prod, ctl)
    P = ch.mdp.matrix.toarray()
    r = rng.normal(size=(n_p, pm))
    g = rng.uniform(0.5, 0.99, size=(n_p, pm))
    stop = rng.random((n_p, pm)) < 0.1
    for on in ("left", "entered"):
        got = checker.policy_reward(prod, ctl, ProductReturn(r, g, stop, on))
        want = _dense_return(P, r.ravel(), g.ravel(), stop.ravel(), on, pm)
        assert np.allclose(got.values, want, rtol=1e-10, atol=1e-12)
        assert got.lower <= want[ch.initial] <= got.upper


def test_the_rabin_utility_is_synths_evaluation():
    from synth.discounted import evaluate_policy
    from synth.rabin_reward import rabin_rewards

    m = load_model("example:grid5x5")
    prod = build_product(m, translate(SPEC, degeneralize=True))
    r = checker.max_probability(prod, policy=True)
    W = rabin_rewards(prod, 0)
    for gamma in (0.9, 0.99, 0.999):
        got = checker.verify_policy(prod, r.policy, reward=ProductReturn(W, gamma)).reward
        want = evaluate_policy(prod.mdp, W, gamma, r.policy)[prod.initial]
        assert got.value == pytest.approx(want, rel=1e-11)
        assert got.lower <= want <= got.upper
        # the same through a model reward: the weights as a state reward of the chain
        assert got.kind == "return" and not got.infinite


def test_a_discount_of_one_on_a_cycle_without_reward_is_zero_and_with_reward_infinite():
    m = load_model("example:grid5x5")
    prod = build_product(m, translate("F goal", degeneralize=True))
    pol = checker.max_probability(prod, policy=True).policy
    zero = np.zeros(prod.n_states)
    assert checker.policy_reward(prod, pol, ProductReturn(zero, 1.0)).value == 0.0
    one = checker.policy_reward(prod, pol, ProductReturn(np.ones(prod.n_states), 1.0))
    assert one.infinite and one.to_json()["value"] is None and one.to_json()["infinite"]


def test_a_controller_of_the_model_is_its_product_with_memory():
    """A controller whose memory counts goal visits mod 2 and moves differently by parity:
    its discounted reward against a dense solve on (state, memory) built by hand."""
    m = load_model("example:grid5x5")
    n = m.n_states
    counts = np.diff(m.row_starts)
    rng = np.random.default_rng(3)
    choice = m.row_starts[:-1, None] + rng.integers(0, counts[:, None], (n, 2))
    ctl = FiniteMemoryController(("goal",), 0, np.array([[0, 1], [1, 0]]), choice)
    sr = rng.integers(0, 4, n).astype(float)
    ar = rng.integers(0, 3, m.n_choices).astype(float)
    from dataclasses import replace
    from types import MappingProxyType
    mr = replace(m, state_rewards=MappingProxyType({"r": sr}), action_rewards=MappingProxyType({"r": ar}))
    got = checker.policy_reward(mr, ctl, ModelReward("discounted", "r", gamma=0.9))
    goal = m.labels["goal"]
    P = np.zeros((2 * n, 2 * n))
    rew = np.zeros(2 * n)
    for s in range(n):
        for mem in range(2):
            c = int(choice[s, mem])
            rew[2 * s + mem] = sr[s] + ar[c]
            t, p = m.successors(c)
            for tt, pp in zip(t.tolist(), p.tolist()):
                P[2 * s + mem, 2 * tt + (mem ^ int(goal[tt]))] += pp
    want = np.linalg.solve(np.eye(2 * n) - 0.9 * P, rew)
    s0 = int(m.initial)
    m0 = int(goal[s0])    # (the memory reads the initial state's label first)
    assert got.value == pytest.approx(want[2 * s0 + m0], rel=1e-12)


def test_policy_rewards_need_known_structures_and_shapes():
    m = load_model("example:grid5x5")
    prod = build_product(m, translate("F goal", degeneralize=True))
    pol = checker.max_probability(prod, policy=True).policy
    from ltlmdp.errors import PolicyError

    with pytest.raises(PolicyError, match="reward structure"):
        checker.policy_reward(prod, pol, ModelReward("discounted", "nope", gamma=0.9))
    with pytest.raises(PolicyError, match="shape"):
        checker.policy_reward(prod, pol, ProductReturn(np.zeros(3), 0.9))
    with pytest.raises(PolicyError, match="discount"):
        checker.policy_reward(prod, pol, ProductReturn(np.zeros(prod.n_states), 1.5))
    with pytest.raises(PolicyError, match="ModelReward or a ProductReturn"):
        checker.policy_reward(prod, pol, 0.9)


# ------------------------------------------------------------------ the command line
def test_check_policy_prop_evaluates_on_the_induced_chain(tmp_path):
    m = load_model("example:grid5x5")
    prod = build_product(m, translate("F goal", degeneralize=True))
    r = checker.max_probability(prod, policy=True)
    path = tmp_path / "p.json"
    checker.write_policy(path, r.policy, product=prod, objective="pmax")
    rc, out, err = run_cli(["check", "example:grid5x5", "--policy", str(path), "--prop",
                            'P=? [ F "goal" ]', "--json"])
    assert rc == 0, err
    doc = json.loads(out)
    (p,) = doc["properties"]
    ver = checker.verify_policy(prod, r.policy)
    assert p["value"] == pytest.approx(ver.probability, abs=1e-12)
    assert doc["policy"]["kind"] == "product" and doc["policy"]["chain"]["states"] == prod.n_states
    # a memoryless policy of the model
    mem = tmp_path / "m.json"
    checker.write_policy(mem, MemorylessPolicy(m.row_starts[:-1].copy()), model=m)
    rc, out, err = run_cli(["check", "example:grid5x5", "--policy", str(mem), "--prop",
                            'P=? [ F "goal" ]', "--json"])
    assert rc == 0, err
    assert json.loads(out)["policy"]["chain"]["states"] == m.n_states
    rc, out, err = run_cli(["check", "example:grid5x5", "--policy", str(mem), "--prop",
                            'P=? [ F "goal" ]', "--policy-out", str(tmp_path / "x.json")])
    assert rc == 2 and "--policy-out" in err


# ------------------------------------------------------------------ learned policies
@pytest.mark.parametrize("method", ["q-limit-reach", "q-two-discount"])
def test_a_learned_memoryful_policy_written_and_read_back_gives_the_same_verdict(tmp_path, method):
    path = tmp_path / "learned.json"
    ltl = "F goal & G !trap"
    rc, out, err = run_cli(["learn", "example:grid5x5", "--ltl", ltl, "--method", method,
                            "--episodes", "600", "--seed", "3", "--json", "--policy-out", str(path)])
    assert rc == 0, err
    doc = json.loads(out)
    learned = doc["learned"]
    assert json.loads(path.read_text())["kind"] == "product-controller"
    rc, out, err = run_cli(["check", "example:grid5x5", "--ltl", ltl, "--policy", str(path), "--json"])
    assert rc == 0, err
    pol = json.loads(out)["policy"]
    assert pol["kind"] == "product-controller"
    assert pol["probability"] == learned["certified_probability"] and learned["certified_probability"] > 0
    # the return of the policy read back is the one learn reported
    from synth.qlearning import own_return

    m = load_model("example:grid5x5")
    prod = build_product(m, translate(ltl, degeneralize=True))
    ctl = checker.read_policy(path, model=m, product=prod)
    spec = own_return(method, prod, gamma=0.9999, pairs=tuple(doc["commits_to"]), zeta=0.99,
                      gamma_b=0.99)
    again = checker.policy_reward(prod, ctl, spec)
    ret = learned["discounted_return"]
    assert again.value == pytest.approx(ret["value"], rel=1e-12)
    assert ret["bounds"][0] <= ret["value"] <= ret["bounds"][1]


@pytest.mark.parametrize("method", ["algorithm1", "q-rabin"])
def test_the_learned_rabin_return_is_the_papers_utility(method, tmp_path):
    from synth.discounted import evaluate_policy
    from synth.rabin_reward import rabin_rewards

    path = tmp_path / "p.json"
    rc, out, err = run_cli(["learn", "example:grid5x5", "--ltl", SPEC, "--method", method,
                            "--episodes", "100", "--seed", "1", "--json", "--policy-out", str(path)])
    assert rc in (0, 1), err
    doc = json.loads(out)
    ret = doc["learned"]["discounted_return"]
    assert ret["reward"] == "rabin-weighted" and ret["gamma"] == 0.98
    m = load_model("example:grid5x5")
    prod = build_product(m, translate(SPEC, degeneralize=True))
    pol = checker.read_policy(path, model=m, product=prod)
    want = evaluate_policy(prod.mdp, rabin_rewards(prod, doc["pair"], 500.0, -500.0), 0.98, pol)
    assert ret["value"] == pytest.approx(want[prod.initial], rel=1e-10)
    assert ret["bounds"][0] <= want[prod.initial] <= ret["bounds"][1]


def test_every_rl_kind_gives_the_reward_of_the_policy_it_names(tmp_path):
    """A Q-table (greedy), a callable and a one-hot stochastic policy that all name the same
    deterministic policy have its reward; an .npy array over the model's states read by
    ``check --policy --prop`` is the model's own memoryless policy."""
    from checker import LocalActions, QTable

    m = load_model("example:grid5x5")
    prod = build_product(m, translate(SPEC, degeneralize=True))
    pol = checker.max_probability(prod, policy=True).policy
    local = pol - prod.mdp.row_starts[:-1]
    nq = prod.automaton.n_states
    k = int(np.diff(m.row_starts).max())
    table = np.zeros((m.n_states * nq, k))
    table[prod.state_mdp * nq + prod.state_aut, local] = 1.0
    from synth.rabin_reward import rabin_rewards

    spec = ProductReturn(rabin_rewards(prod, 0), 0.95)
    want = checker.policy_reward(prod, pol, spec).value
    by_pair = dict(zip(zip(prod.state_mdp.tolist(), prod.state_aut.tolist()), local.tolist()))
    for p in (LocalActions(table.argmax(axis=1)), QTable(table), StochasticPolicy(table),
              lambda s, q: by_pair[(s, q)]):
        assert checker.policy_reward(prod, p, spec).value == pytest.approx(want, rel=1e-12)
    # an array over the model's states alone: the chain of the model itself
    acts = np.zeros(m.n_states, dtype=np.int64)
    np.save(tmp_path / "a.npy", acts)
    rc, out, err = run_cli(["check", "example:grid5x5", "--policy", str(tmp_path / "a.npy"),
                            "--prop", 'P=? [ F "goal" ]', "--json"])
    assert rc == 0, err
    doc = json.loads(out)
    ch = checker.induced_model(m, MemorylessPolicy(m.row_starts[:-1].astype(np.int64)))
    from checker.reach import reachability

    want = reachability(ch.mdp, ch.mdp.labels["goal"]).values[ch.initial]
    assert doc["properties"][0]["value"] == pytest.approx(want, abs=1e-12)
    assert doc["policy"]["kind"] == "actions" and doc["policy"]["chain"]["states"] == m.n_states
