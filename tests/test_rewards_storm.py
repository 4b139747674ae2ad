"""Expected rewards against Storm (stormpy) on random PRISM programs with random reward
structures (:func:`prism_gen.random_program` with ``rewards=True``): reachability
rewards ``F``, cumulative ``C<=k``, instantaneous ``I=k``, total ``C``, discounted
``Cdiscount`` and ``C<=k discount``, and Storm's expected time ``T``, for DTMCs and
MDPs, the minimum and the maximum, at every initial state.

Storm computes in exact arithmetic (``inf`` included) on models of at most
:data:`STORM_EXACT_STATES` states, with its sound engine above (within 1e-6 relative);
its discounted total reward has no exact engine: that one is compared with Storm's
default floating-point engine, whose value iteration is accurate to about 1e-6 only
(our own answer is exact: ``tests/test_rewards.py``), within :data:`DISCOUNT_TOLERANCE`
relative, and it must lie in our bounds widened by that tolerance.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction

import pytest

from checker.props import check_properties
from ltlmdp.prism import parse_model
from ltlmdp.prism.builder import build
from ltlmdp.prism.passes import check
from ltlmdp.prism.props import parse_properties, resolve
from prism_gen import random_program

#: Storm's exact engine on larger models takes too long (rationals grow)
STORM_EXACT_STATES = 400
#: Storm's floating-point value iteration of discounted rewards against the exact value
DISCOUNT_TOLERANCE = 1e-5


def _props(dtmc: bool) -> list[tuple[str, bool]]:
    """(property, whether Storm has an exact engine for it)."""
    qs = ["="] if dtmc else ["max=", "min="]
    out = []
    for q in qs:
        out += [(f'R{{"mixed"}}{q}? [ F "l1" ]', True), (f'R{{"act"}}{q}? [ C<=3 ]', True),
                (f'R{{"st"}}{q}? [ I=2 ]', True), (f'R{{"mixed"}}{q}? [ C ]', True),
                (f'R{{"st"}}{q}? [ C ]', True), (f'T{q}? [ F "l1" ]', True),
                (f'R{{"act"}}{q}? [ C<=3 discount=1/2 ]', True),
                (f'R{{"mixed"}}{q}? [ Cdiscount=9/10 ]', False)]
    return out


def _storm_values(path, constants, texts, exact_ok):
    import stormpy

    prog = stormpy.parse_prism_program(str(path))
    if constants:
        prog = stormpy.instantiate_constants(prog, ",".join(f"{k}={v}" for k, v in constants.items()))[0]
    options = stormpy.BuilderOptions(build_full=True)
    options.set_build_state_valuations()
    options.set_build_all_reward_models()
    floating = stormpy.build_model(prog, options=options)
    exact = floating.nr_states <= STORM_EXACT_STATES
    rational = stormpy.build_model[stormpy.Rational](prog, options=options) if exact else None
    out = []
    for text, has_exact in zip(texts, exact_ok):
        prop = stormpy.parse_properties(text, prog)[0]
        if exact and has_exact:
            model, env, how = rational, stormpy.environments.exact(), "exact"
        elif has_exact:
            model, env, how = floating, stormpy.environments.sound(), "sound"
        else:
            model, env, how = floating, stormpy.Environment(), "float"
        try:
            res = stormpy.model_checking(model, prop, environment=env, only_initial_states=False)
        except RuntimeError as exc:
            # Storm drops the parts of a reward structure that no built choice or state has
            # (its action rewards, when no command of their action is enabled) and then
            # refuses the formula: the structure is zero there
            if not any(w in str(exc) for w in ("Missing reward model", "does not define any")):
                raise
            res, how = None, "zero"
        out.append((model, res, how))
    return out


def _valuation(model, s):
    return {k: int(v) for k, v in json.loads(str(model.state_valuations.to_json(s))).items()}


def _storm_number(v) -> Fraction | float:
    text = str(v)
    if text in ("inf", "Infinity"):
        return math.inf
    return Fraction(text) if "/" in text or text.lstrip("-").isdigit() else Fraction(float(v))


def storm_reward_cross_check(tmp_path, seed):
    pytest.importorskip("stormpy")
    gen = random_program(seed, rewards=True)
    path = tmp_path / f"p{seed}.{'pm' if gen.dtmc else 'nm'}"
    path.write_text(gen.storm_text)
    ours, _ = build(check(parse_model(gen.text, source=str(path)), gen.constants))
    assert not ours.deadlocks_fixed, gen.text       # (the generator leaves none)
    props = _props(gen.dtmc)
    texts = [t for t, _ in props]
    storm = _storm_values(path, gen.constants, texts, [e for _, e in props])
    pf = parse_properties("\n".join(f'filter(printall, {t}, "init");' for t in texts))
    results = check_properties(ours, resolve(pf, ours))
    for text, r, (smodel, sres, how) in zip(texts, results, storm):
        assert r.error is None, (text, r.error, gen.text)
        by_val = {}
        for t in smodel.initial_states:
            by_val[tuple(sorted(_valuation(smodel, t).items()))] = t
        names = sorted(_valuation(smodel, smodel.initial_states[0]))
        assert len(r.value) == len(smodel.initial_states), (text, gen.text)
        lows = dict(zip([s for s, _ in r.value], _bounds_of(ours, text)))
        for s, v in r.value:
            want = ours.valuations.of(s)
            t = by_val[tuple((k, int(want[k])) for k in names)]
            ref = Fraction(0) if sres is None else _storm_number(sres.get_value(t))
            if ref == math.inf:
                assert v == math.inf, (text, s, v, gen.text)
                continue
            assert v != math.inf, (text, s, v, float(ref), gen.text)
            tol = {"exact": 1e-9, "zero": 0.0, "sound": 1e-6, "float": DISCOUNT_TOLERANCE}[how]
            assert abs(v - float(ref)) <= tol * max(1.0, abs(float(ref))), (text, s, v, float(ref), how,
                                                                           gen.text)
            lo, hi = lows[s]
            if how in ("exact", "zero"):
                assert Fraction(lo) <= ref * (1 + Fraction(1, 10**12)) and \
                    ref * (1 - Fraction(1, 10**12)) <= Fraction(hi), (text, s, lo, hi, ref)
            else:
                assert lo - tol * abs(v) <= float(ref) <= hi + tol * abs(v), (text, s, lo, hi, ref)


def _bounds_of(model, text: str) -> list[tuple[float, float]]:
    """Our bounds at each initial state (each state's own filter)."""
    pf = parse_properties("\n".join(f"filter(state, {text}, {_state_formula(model, int(s))});"
                                    for s in model.initial_states))
    out = []
    for r in check_properties(model, resolve(pf, model)):
        assert r.error is None, (text, r.error)
        out.append(tuple(r.bounds))
    return out


def _state_formula(model, s: int) -> str:
    val = model.valuations.of(s)
    return " & ".join(f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in val.items())


@pytest.mark.parametrize("seed", range(6))
def test_random_reward_programs_agree_with_storm(tmp_path, seed):
    storm_reward_cross_check(tmp_path, seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6, 80))
def test_many_random_reward_programs_agree_with_storm(tmp_path, seed):
    storm_reward_cross_check(tmp_path, seed)
