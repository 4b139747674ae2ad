"""Cross-check of Pmax against Storm's exact answer on random labelled MDPs.

The models are written as DRN text with exact fractions and loaded in Storm
(exact arithmetic); the formulas are random combinations of GF/FG/F/G over
2-3 atoms, checked as hand-built automata here and, once the translator is
there, as translated LTL. A few dozen pairs run in the normal suite, 500+
under ``-m slow``.
"""

from __future__ import annotations

import importlib.util
from fractions import Fraction

import numpy as np
import pytest

from checker import max_probability, recheck_certificate, verify_policy
from ltlmdp import build_product
from test_checker_common import drn_text, random_automaton, random_model, reachable_part

stormpy = pytest.importorskip("stormpy")

pytestmark = pytest.mark.storm


def storm_pmax(tmp_path, choices, labels, formula: str) -> Fraction | None:
    """Storm's exact Pmax, or None if Storm rejects the formula.

    Storm 2.0's LTL checker sometimes fails on models with unreachable states
    ("Invalid item count ... of state labeling"); Storm then gets the reachable
    part only (which has the same value), while our checker keeps the full model.
    """
    try:
        props = stormpy.parse_properties(f"Pmax=? [ {formula} ]")
    except Exception:  # Storm's parser rejects some formulas
        return None
    path = tmp_path / "m.drn"
    for attempt in (0, 1):
        if attempt:
            choices, labels = reachable_part(choices, labels)
            for a, v in labels.items():  # a label that holds nowhere reachable is false
                if not v.any():
                    formula = formula.replace(f'"{a}"', "false")
            labels = {a: v for a, v in labels.items() if v.any()}
            props = stormpy.parse_properties(f"Pmax=? [ {formula} ]")
        path.write_text(drn_text(choices, labels))
        model = stormpy.build_model_from_drn[stormpy.Rational](str(path))
        try:
            res = stormpy.model_checking(model, props[0], environment=stormpy.environments.exact())
        except RuntimeError as exc:
            if attempt and "unknown label '!(false)'" in str(exc):
                return None  # Storm 2.0 does not handle a constant inside an LTL formula
            if attempt or "state labeling" not in str(exc):
                raise
            continue
        return Fraction(str(res.get_value(model.initial_states[0])))
    raise AssertionError("unreachable")


def _check_pair(tmp_path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 12))
    m, choices, labels = random_model(rng, n=n)
    aut, text = random_automaton(rng)
    exact = storm_pmax(tmp_path, choices, labels, text)
    if exact is None:
        pytest.skip(f"Storm rejects {text}")
    prod = build_product(m, aut)
    r = max_probability(prod)
    assert abs(r.pmax - float(exact)) <= 1e-9, (text, r.pmax, exact)
    assert r.probability_one == (exact == 1) and r.probability_zero == (exact == 0)
    assert r.lower - 1e-12 <= float(exact) <= r.upper + 1e-12
    if aut.is_generalized:
        aut = aut.degeneralize()
        prod = build_product(m, aut)
        r = max_probability(prod)
    v = verify_policy(prod, r.policy)
    assert abs(v.probability - float(exact)) <= 1e-9
    assert recheck_certificate(m, aut, r.policy, v.certificate)


@pytest.mark.parametrize("seed", range(40))
def test_pmax_agrees_with_storm(tmp_path, seed):
    _check_pair(tmp_path, 10_000 + seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(520))
def test_pmax_agrees_with_storm_many(tmp_path, seed):
    _check_pair(tmp_path, 20_000 + seed)


def _have(mod: str) -> bool:
    try:
        return importlib.util.find_spec(mod) is not None
    except ModuleNotFoundError:
        return False


_FORMULAS = [
    ("GF a & GF b & G !c", '(G (F "a")) & (G (F "b")) & (G !"c")'),
    ("FG a | GF b", '(F (G "a")) | (G (F "b"))'),
    ("F (a & X b)", 'F ("a" & (X "b"))'),
    ("a U b", '"a" U "b"'),
    ("G (a -> F b)", 'G (!"a" | (F "b"))'),
    ("(GF a -> GF b) & FG !c", '((!(G (F "a"))) | (G (F "b"))) & (F (G !"c"))'),
    ("!(a U b) & F c", '(!("a" U "b")) & (F "c")'),
    ("X X a | G b", '(X (X "a")) | (G "b")'),
]


def _translate():
    if not _have("ltlmdp.automata.translate"):
        pytest.skip("ltlmdp.automata.translate is not there yet")
    from ltlmdp.automata.translate import translate

    return translate


@pytest.mark.parametrize("k", range(len(_FORMULAS) * 3))
def test_translated_formulas_agree_with_storm(tmp_path, k):
    translate = _translate()
    spot, storm = _FORMULAS[k % len(_FORMULAS)]
    rng = np.random.default_rng(30_000 + k)
    m, choices, labels = random_model(rng, n=int(rng.integers(4, 12)))
    exact = storm_pmax(tmp_path, choices, labels, storm)
    if exact is None:
        pytest.skip(f"Storm 2.0 cannot check {storm} on this model")
    r = max_probability(build_product(m, translate(spot)))
    assert abs(r.pmax - float(exact)) <= 1e-9, (spot, r.pmax, exact)
    assert r.probability_one == (exact == 1) and r.probability_zero == (exact == 0)


@pytest.mark.slow
@pytest.mark.parametrize("k", range(200))
def test_translated_formulas_agree_with_storm_many(tmp_path, k):
    translate = _translate()
    spot, storm = _FORMULAS[k % len(_FORMULAS)]
    rng = np.random.default_rng(40_000 + k)
    m, choices, labels = random_model(rng, n=int(rng.integers(4, 16)))
    exact = storm_pmax(tmp_path, choices, labels, storm)
    if exact is None:
        pytest.skip(f"Storm 2.0 cannot check {storm} on this model")
    r = max_probability(build_product(m, translate(spot)))
    assert abs(r.pmax - float(exact)) <= 1e-9, (spot, r.pmax, exact)


def _random_formula_case(tmp_path, k: int):
    """(formula, our max_probability result, Storm's exact Pmax) for case *k*; skips
    when Storm 2.0 cannot check the formula."""
    from ltlmdp.logic import parse
    from ltlmdp.logic.generate import random_formula
    from ltlmdp.logic.storm import to_storm

    translate = _translate()
    rng = np.random.default_rng(50_000 + k)
    m, choices, labels = random_model(rng, n=int(rng.integers(4, 12)))
    phi = random_formula(int(rng.integers(1, 4)), sorted(labels), rng=rng)
    assert parse(str(phi)) == phi
    try:
        exact = storm_pmax(tmp_path, choices, labels, to_storm(phi))
    except RuntimeError as exc:  # Storm 2.0 rejects some acceptance conditions it builds
        pytest.skip(f"Storm 2.0 fails on {phi}: {str(exc).splitlines()[0][:80]}")
    if exact is None:
        pytest.skip(f"Storm 2.0 cannot check {phi}")
    return phi, max_probability(build_product(m, translate(phi))), exact


@pytest.mark.parametrize("k", range(24))
def test_random_formulas_written_in_storm_syntax_agree(tmp_path, k):
    """Every operator (incl. ->, <->, xor, W, R, M) through ltlmdp.logic.storm.to_storm."""
    phi, r, exact = _random_formula_case(tmp_path, k)
    assert abs(r.pmax - float(exact)) <= 1e-9, (str(phi), r.pmax, exact)
    assert r.probability_one == (exact == 1) and r.probability_zero == (exact == 0)


@pytest.mark.slow
@pytest.mark.parametrize("k", range(24, 324))
def test_random_formulas_written_in_storm_syntax_agree_many(tmp_path, k):
    phi, r, exact = _random_formula_case(tmp_path, k)
    assert abs(r.pmax - float(exact)) <= 1e-9, (str(phi), r.pmax, exact)
    assert r.probability_one == (exact == 1) and r.probability_zero == (exact == 0)
