"""One rule chooses the automaton of an LTL formula: :func:`checker.choose_automaton`,
used by ``ltlmdp check``, ``ltlmdp synth``, PRISM properties (:mod:`checker.props`) and
the Gymnasium environment (:mod:`synth.gym_env`).

On a few models and formulas, each caller's automaton is the one the library function
gives for the caller's question, and callers that ask the same question build the same
product:

* the probability (``check --ltl``, ``check --prop 'Pmax=? [...]'``): the smallest
  product bound, generalized pairs allowed;
* an optimal memoryless policy (``check --policy-out``) and the paper's scheme
  (``synth``, which tries the plain candidates in the ranked order): plain pairs;
* an array over (MDP state, automaton state) pairs (``check --policy q.npy`` and the
  Gymnasium environment that numbers the pairs of a learned table): the translator's
  plain automaton.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import checker
from checker import choose_automaton
from ltlmdp.automata.translate import candidate_automata, translate
from ltlmdp.cli import main
from ltlmdp.io import load_model
from ltlmdp.product import build_product, product_size_bound

# (model, formula): every atom a label and every operand parenthesised, so that a PRISM
# property reads the same formula (its temporal operators bind looser than Spot's)
CASES = [
    ("example:grid5x5", '(G F "start") & (G F "goal")'),
    ("example:grid5x5", '((G F "start") | (F G "goal")) & (F "trap")'),
    ("drn/coin2-2.drn",
     '(G F "all_coins_equal_1") & ((G F "all_coins_equal_0") | (F G "finished"))'),
    ("drn/chocolates.drn", '(F G "p0") | (F G "p1") | (F G "p2") | (F G "p3") | (F G "p4")'),
]


def _path(shared, model: str) -> str:
    return model if model.startswith("example:") else str(shared / model)


def _run(*argv) -> dict:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(list(argv)) == 0, argv
    return json.loads(buf.getvalue())


def _table(aut) -> tuple:
    return aut.initial, np.asarray(aut.delta).tolist(), aut.n_pairs, aut.is_generalized


@pytest.mark.parametrize("model, formula", CASES)
def test_the_four_callers_choose_with_one_rule(bench_data, tmp_path, monkeypatch,
                                               model, formula):
    pytest.importorskip("gymnasium")   # (optional; our module is imported plainly)
    from synth import gym_env
    path = _path(bench_data, model)
    m = load_model(path)
    pmax = choose_automaton(m, formula)
    plain = choose_automaton(m, formula, plain=True)
    arrays = choose_automaton(m, formula, plain=True, pair_arrays=True)
    # the rule itself: the least product bound among the candidates, plain when asked
    assert pmax.bounds[pmax.form] == min(pmax.bounds.values())
    assert dict(pmax.bounds) == {k: product_size_bound(m, a) for k, a in pmax.candidates.items()}
    assert not plain.automaton.is_generalized and plain.form == plain.ranked[0]
    assert _table(arrays.automaton)[:2] == _table(translate(formula, degeneralize=True))[:2]

    # check --ltl and a PRISM property: the same automaton, the same product
    built = []
    real_build = build_product
    import ltlmdp.product

    def spy(model_, aut, **kw):
        p = real_build(model_, aut, **kw)
        built.append((_table(aut), p.n_states, p.mdp.n_choices))
        return p

    monkeypatch.setattr(ltlmdp.product, "build_product", spy)
    out = _run("check", path, "--ltl", formula, "--json")
    assert out["automaton"]["form"] == pmax.form
    assert out["automaton"]["candidates"].keys() == pmax.candidates.keys()
    assert out["automaton"]["product_bound"] == pmax.bounds[pmax.form]
    by_check = [b for b in built]
    built.clear()
    (res,) = _run("check", path, "--prop", f"Pmax=? [ {formula} ]", "--json")["properties"]
    assert res["method"] == ["ltl"]
    assert built == by_check and built[0][0] == _table(pmax.automaton)
    assert (res["value"], res["bounds"]) == (out["pmax"], out["pmax_bounds"])
    monkeypatch.undo()

    # an optimal memoryless policy, and synth: plain pairs, the ranked order
    pol = tmp_path / "p.json"
    out = _run("check", path, "--ltl", formula, "--json", "--policy-out", str(pol))
    assert out["automaton"]["form"] == plain.form and not out["automaton"]["generalized"]
    syn = _run("synth", path, "--ltl", formula, "--json", "--no-search")
    tried = [t["form"] for t in syn["automaton"]["tried"]]
    assert tried == list(plain.ranked[:len(tried)])
    assert syn["automaton"]["candidates"].keys() == plain.candidates.keys()

    # the Gymnasium environment and check reading an array over its pairs
    env = gym_env.ProductMDPEnv(model=path, ltl=formula)
    assert _table(env.automaton) == _table(arrays.automaton)
    arr = tmp_path / "a.npy"
    np.save(arr, np.zeros((m.n_states, env.automaton.n_states), dtype=np.int64))
    out = _run("check", path, "--ltl", formula, "--json", "--policy", str(arr))
    assert out["automaton"]["form"] == arrays.form
    assert out["automaton"]["states"] == env.automaton.n_states
    assert out["product"]["states"] == env.product.n_states
    v = checker.verify_policy(env.product, checker.LocalActions(np.zeros(
        (m.n_states, env.automaton.n_states), dtype=np.int64)))
    assert v.probability == out["policy"]["probability"]


def test_a_given_automaton_is_kept_or_degeneralized():
    m = load_model("example:grid5x5")
    gen = candidate_automata("GF start & GF goal")["generalized"]
    assert gen.is_generalized
    keep = choose_automaton(m, gen)
    assert keep.form == "hoa" and keep.automaton is gen and not keep.candidates
    deg = choose_automaton(m, gen, plain=True)
    assert deg.form == "hoa, degeneralized" and not deg.automaton.is_generalized
    assert _table(choose_automaton(m, gen, pair_arrays=True).automaton) == _table(deg.automaton)


def test_a_policy_table_picks_its_automaton():
    """The candidate with a product policy's table wins over the smallest bound; a table
    none has leaves the smallest (the policy reader then says what differs)."""
    m = load_model("example:grid5x5")
    f = "F G goal | F G start"
    c = choose_automaton(m, f, plain=True)
    assert len(c.ranked) > 1
    other = c.ranked[-1]
    aut = c.candidates[other]
    table = (aut.initial, np.asarray(aut.delta).tolist())
    assert choose_automaton(m, f, plain=True, table=table).form == other
    bad = (aut.initial, (np.asarray(aut.delta) * 0).tolist() + [[0] * aut.n_letters])
    assert choose_automaton(m, f, plain=True, table=bad).form == c.ranked[0]
    p = build_product(m, c.candidates[other])
    assert p.n_states <= c.bounds[other]
