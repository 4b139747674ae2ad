"""Nested state operators and the path quantifiers ``E``/``A`` against Storm (stormpy), at
every state of random PRISM programs (:func:`prism_gen.random_program`).

- Nested operators: ``P`` (with a bound) inside ``F``, ``G``, ``U``, ``X`` and LTL path
  formulas, and inside each other, on DTMCs (``P=?``) and MDPs (``Pmax=?``, ``Pmin=?``,
  ``P~p``); ``R~r`` inside ``P``, ``P~p`` inside ``R``; compared with Storm's
  exact engine state by state (states matched by their valuations). (``S`` nested is not
  here: the long-run engine is another branch's.) The bounds are chosen away from the probabilities these programs have
  (their fractions have small denominators), so that each comparison is decided.
- ``E [ phi ]`` and ``A [ phi ]``: some path (every path) satisfies ``phi``. Storm has no
  path quantifiers; the oracle is its maximal probability of ``phi`` on the model with
  every transition made a choice of its own (probability 1): a scheduler of that MDP is
  a path, so ``Pmax = 1`` where some path satisfies ``phi`` and 0 elsewhere.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest

from checker.props import check_properties
from ltlmdp.prism import parse_model
from ltlmdp.prism.builder import build
from ltlmdp.prism.passes import check
from ltlmdp.prism.props import parse_properties, resolve
from prism_gen import random_program

#: path formulas over the labels of the generated programs, LTL included: PRISM's text,
#: and Storm's (which has no W, R and =>)
E_PATHS = [(p, p) for p in ['F "l1"', 'G "l2"', '"l1" U "l3"', 'X X "l2"', 'G F "l1"',
                            'F G !"l3"', '(G F "l1") & (F G "l2")', '(F "l1") & (F "l3")',
                            'X ("l1" U (G "l2"))']] + [
    ('(G F "l2") => (G F "l3")', '(!(G F "l2")) | (G F "l3")'),
    ('!"l2" W "l1"', '((!"l2") U "l1") | (G !"l2")'),
    ('"l1" R "l3"', '!((!"l1") U (!"l3"))'),
    ('F ("l1" & (X (!"l1" W "l3")))', 'F ("l1" & (X (((!"l1") U "l3") | (G !"l1"))))')]


def _nested(q: str) -> list[str]:
    """Nested P operators (their bounds avoid fractions of small denominators)."""
    return [f'P{q} [ F (P>=0.4321 [ G !"l1" ] & "l2") ]',
            'P>=0.25 [ G (P>0 [ F "l3" ]) ]',
            f'P{q} [ (P<0.6123 [ X "l1" ]) U (P>=1 [ F "l2" ]) ]',
            f'P{q} [ G F (P>0.3017 [ F "l1" ] | "l2") ]',
            f'P{q} [ X (P<=0.7071 [ "l1" U "l3" ]) ]',
            f'P{q} [ F P>0.1379 [ F<=2 (P>=0.5123 [ X "l2" ]) ] ]',
            'P<0.8911 [ F (P>=0.3333 [ G "l2" ] | !"l1") ]',
            f'P{q} [ (F P<0.2345 [ F "l3" ]) & (G F "l1") ]']


def _nested_rewards(q: str) -> list[str]:
    """Reward operators nested in P and P nested in R (structures of ``rewards=True``)."""
    return [f'P{q} [ F (R{{"mixed"}}>=1.2345 [ F "l1" ] & "l2") ]',
            f'R{{"st"}}{q} [ F P>=0.5123 [ G "l2" ] ]',
            f'P{q} [ G R{{"act"}}<2.3456 [ C<=2 ] ]',
            f'P{q} [ "l3" U (R{{"st"}}<=0.8765 [ I=1 ] | R{{"act"}}>0.4321 [ F "l1" ]) ]']


def _storm_program(tmp_path, seed, rewards=False):
    import stormpy

    gen = random_program(seed, rewards=rewards)
    path = tmp_path / f"p{seed}.{'pm' if gen.dtmc else 'nm'}"
    path.write_text(gen.storm_text)
    prog = stormpy.parse_prism_program(str(path))
    if gen.constants:
        prog = stormpy.instantiate_constants(
            prog, ",".join(f"{k}={v}" for k, v in gen.constants.items()))[0]
    ours, _ = build(check(parse_model(gen.text, source=str(path)), gen.constants))
    return gen, prog, ours


def _storm_index(smodel, ours) -> np.ndarray:
    """Storm's state of each of our states (matched by valuation)."""
    by_val = {}
    for t in range(smodel.nr_states):
        val = json.loads(str(smodel.state_valuations.to_json(t)))
        by_val[tuple(sorted((k, int(v)) for k, v in val.items()))] = t
    names = [k for k, _ in next(iter(by_val))]
    out = []
    for s in range(ours.n_states):
        want = ours.valuations.of(s)
        out.append(by_val[tuple((k, int(want[k])) for k in names)])
    return np.array(out)


def _ours_at_every_state(ours, texts):
    pf = parse_properties("\n".join(f"filter(printall, {t}, true);" for t in texts))
    out = []
    for text, r in zip(texts, check_properties(ours, resolve(pf, ours))):
        assert r.error is None, (text, r.error)
        assert [s for s, _ in r.value] == list(range(ours.n_states))
        out.append([v for _, v in r.value])
    return out


def _storm_at_every_state(stormpy, model, prop, env=None) -> list:
    """Storm's result of *prop* at every state of *model*: values (or truth values).

    Storm 2.0.0's LTL engine, asked for every state of some models, fails with "Invalid
    item count (n) of state labeling" (its product loses states); each state is then
    checked on its own, as the only initial state."""
    env = env or stormpy.Environment()

    def read(res, states):
        if not hasattr(res, "get_truth_values_vector"):
            return [res.get_value(t) for t in states]
        truth = res.get_truth_values_vector()
        return [bool(truth[t]) for t in states]

    try:
        return read(stormpy.model_checking(model, prop, environment=env,
                                           only_initial_states=False), range(model.nr_states))
    except RuntimeError as exc:
        if "Invalid item count" not in str(exc):
            raise
    init = model.labeling.get_states("init")
    was = [init.get(u) for u in range(model.nr_states)]
    out = []
    try:
        for s in range(model.nr_states):
            for u in range(model.nr_states):
                init.set(u, u == s)
            model.labeling.set_states("init", init)
            out += read(stormpy.model_checking(model, prop, environment=env,
                                               only_initial_states=True), [s])
    finally:
        for u in range(model.nr_states):
            init.set(u, was[u])
        model.labeling.set_states("init", init)
    return out


def nested_cross_check(tmp_path, seed, rewards=False):
    stormpy = pytest.importorskip("stormpy")
    gen, prog, ours = _storm_program(tmp_path, seed, rewards)
    options = stormpy.BuilderOptions(build_full=True)
    options.set_build_state_valuations()
    options.set_build_all_reward_models()
    smodel = stormpy.build_model[stormpy.Rational](prog, options=options)
    assert smodel.nr_states == ours.n_states, gen.text
    index = _storm_index(smodel, ours)
    qs = ["=?"] if gen.dtmc else ["max=?", "min=?"]
    texts = [t for q in qs for t in (_nested_rewards if rewards else _nested)(q)]
    texts = list(dict.fromkeys(texts))
    for text, values in zip(texts, _ours_at_every_state(ours, texts)):
        ref = _storm_at_every_state(stormpy, smodel, stormpy.parse_properties(text, prog)[0],
                                    stormpy.environments.exact())
        for s, v in enumerate(values):
            r = ref[int(index[s])]
            if isinstance(v, bool):
                assert v is r, (text, s, v, gen.text)
            elif str(r) in ("inf", "Infinity"):
                assert v == math.inf, (text, s, v, gen.text)
            else:
                r = Fraction(str(r))
                assert abs(Fraction(v) - r) <= Fraction(1, 10**9) * max(1, abs(r)), (
                    text, s, v, float(r), gen.text)


def _path_mdp(stormpy, ours, tmp_path):
    """The model as a Storm MDP whose choices are the transitions of *ours*, one each, of
    probability 1 (with the labels ``l1``, ``l2``, ``l3``), and the labels no state has."""
    from ltlmdp.io import write_drn
    from ltlmdp.mdp import MDP

    n = ours.n_states
    pairs = np.unique(np.stack([np.asarray(ours.transition_state, dtype=np.int64),
                                np.asarray(ours.succ, dtype=np.int64)], axis=1), axis=0)
    row_starts = np.searchsorted(pairs[:, 0], np.arange(n + 1))
    labels = {k: ours.labels[k] for k in ("l1", "l2", "l3")}
    split = MDP.from_arrays(row_starts, np.arange(len(pairs) + 1), pairs[:, 1],
                            np.ones(len(pairs)), labels=labels)
    path = tmp_path / "paths.drn"
    write_drn(split, path)
    return (stormpy.build_model_from_drn(str(path)),
            [k for k, v in labels.items() if not np.any(v)])


def quantifier_cross_check(tmp_path, seed):
    stormpy = pytest.importorskip("stormpy")
    gen, prog, ours = _storm_program(tmp_path, seed)
    mdp, empty = _path_mdp(stormpy, ours, tmp_path)
    texts = [f"{q} [ {p} ]" for p, _ in E_PATHS for q in ("E", "A")]
    got = _ours_at_every_state(ours, texts)
    for i, (p, sp) in enumerate(E_PATHS):
        for k in empty:          # (DRN cannot hold a label of no state)
            sp = sp.replace(f'!"{k}"', "true").replace(f'"{k}"', "false")
        some = _storm_at_every_state(stormpy, mdp, stormpy.parse_properties(f"Pmax=? [ {sp} ]")[0])
        every = _storm_at_every_state(stormpy, mdp, stormpy.parse_properties(f"Pmin=? [ {sp} ]")[0])
        for s in range(ours.n_states):
            e, a = some[s], every[s]
            assert e in (0.0, 1.0) and a in (0.0, 1.0), (p, s, e, a)
            assert got[2 * i][s] is (e == 1.0), (f"E [ {p} ]", s, gen.text)
            assert got[2 * i + 1][s] is (a == 1.0), (f"A [ {p} ]", s, gen.text)


#: seeds whose programs have states that the properties tell apart (DTMCs and MDPs; many
#: generated programs have one state or answers equal at every state)
SEEDS = (1, 3, 10, 16, 20, 27)
MORE_SEEDS = tuple(s for s in range(60) if s not in SEEDS)


@pytest.mark.parametrize("seed", SEEDS)
def test_nested_operators_agree_with_storm_at_every_state(tmp_path, seed):
    nested_cross_check(tmp_path, seed)


@pytest.mark.parametrize("seed", SEEDS)
def test_path_quantifiers_agree_with_storm_on_the_path_mdp(tmp_path, seed):
    quantifier_cross_check(tmp_path, seed)


@pytest.mark.parametrize("seed", SEEDS)
def test_nested_reward_operators_agree_with_storm_at_every_state(tmp_path, seed):
    nested_cross_check(tmp_path, seed, rewards=True)


@pytest.mark.slow
@pytest.mark.parametrize("seed", MORE_SEEDS)
def test_many_nested_reward_operators_agree_with_storm(tmp_path, seed):
    nested_cross_check(tmp_path, seed, rewards=True)


@pytest.mark.slow
@pytest.mark.parametrize("seed", MORE_SEEDS)
def test_many_nested_operators_agree_with_storm(tmp_path, seed):
    nested_cross_check(tmp_path, seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", MORE_SEEDS)
def test_many_path_quantifiers_agree_with_storm(tmp_path, seed):
    quantifier_cross_check(tmp_path, seed)
