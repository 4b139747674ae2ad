"""Storm's property syntax against PRISM's (``docs/properties.md``, "Storm's syntax").

Each claim is checked against stormpy: a formula Storm reads and PRISM's grammar does
not gets an error that says how to write it for PRISM, and the property written so
has, at every state of random programs, the value Storm gives the original text
(exact engine); a formula both grammars read has the same value in both; a formula
both reject gets no hint.
"""

from __future__ import annotations

import re
from fractions import Fraction

import pytest

from ltlmdp.errors import PrismError
from ltlmdp.prism.props import parse_properties
from test_props_nested_storm import (_ours_at_every_state, _storm_at_every_state, _storm_index,
                                     _storm_program)

#: (Storm's text, the advice our error gives); Storm reads them all, PRISM none
STORM_ONLY = [
    ('!F "l1"', 'write !(F "l1")'),
    ('!X "l2"', 'write !(X "l2")'),
    ('"l1" | F "l2"', 'put the temporal operator in parentheses: "l1" | (F "l2")'),
    ('"l1" & G "l2"', 'put the temporal operator in parentheses: "l1" & (G "l2")'),
    ('X "l1" & X "l2"', 'put the temporal operator in parentheses: X "l1" & (X "l2")'),
    ('F "l1" | G "l2"', 'put the temporal operator in parentheses: F "l1" | (G "l2")'),
    ('XX "l1"', "'XX' is not an operator, write X X \"l1\""),
    ('GF "l1"', "'GF' is not an operator, write G F \"l1\""),
    ('FG !"l3"', "'FG' is not an operator, write F G !\"l3\""),
    ('"l1" & !F "l2"', 'write !(F "l2")'),
    ('X "l1" & X "l2" & X "l3"', 'put the temporal operator in parentheses: X "l1" & (X "l2" & X "l3")'),
    ('!F "l1" & "l2"', 'write !(F "l1" & "l2")'),
    ('"l1" & F "l2" U "l3"', 'put the temporal operator in parentheses: "l1" & (F "l2")'),
    ('G ("l1" | F "l2")', 'put the temporal operator in parentheses: "l1" | (F "l2")'),
    ('"l1" | F ("l2")', 'put the temporal operator in parentheses: "l1" | (F ("l2"))'),
    ('GF("l1")', "'GF' is not an operator, write G F(\"l1\")"),
    ('!F("l1")', 'write !(F("l1"))'),
    ('"l1" | F<=3 "l2"', 'put the temporal operator in parentheses: "l1" | (F<=3 "l2")'),
    ('!F[1,3] "l1" U "l2"', 'write !(F[1,3] "l1")'),
    ('"l1" | X "l2" U<=2 "l3"', 'put the temporal operator in parentheses: "l1" | (X "l2")'),
]
#: read by both, the same way
BOTH = ['F "l1" U "l2"', 'X "l1" U "l2"', 'G "l1" U "l2"', 'F "l1" & "l2"', '!"l1" U "l2"',
        '"l1" | "l2" U "l3"', 'F<=3 "l1" & "l2"', '"l1" U<=2 "l2" & "l3"', 'X !"l1" & "l2"',
        'G F "l1" & "l2"', '"l1" U F "l2"', '"l1" U X "l2"', '(F "l1") & (G "l2")']
#: rejected by both (no hint)
NEITHER = ['"l1" U "l2" U "l3"', '"l1" => F "l2"', '"l1" ? F "l2" : "l3"', '!G<=3 "l1"',
           '"l1" | G[1,3] "l2"']


def _error(text: str) -> str:
    with pytest.raises(PrismError) as info:
        parse_properties(text)
    return str(info.value)


@pytest.mark.parametrize("formula, advice", STORM_ONLY)
def test_storm_only_formulas_get_the_advice(formula, advice):
    stormpy = pytest.importorskip("stormpy")
    stormpy.parse_properties(f"P=? [ {formula} ]")          # Storm reads it
    msg = _error(f"P=? [ {formula} ]")
    assert "Storm's grammar reads this, PRISM's does not: " + advice in msg, msg
    assert "\n" not in msg
    fixed = re.search(r"\(the whole property: (.*)\)$", msg).group(1)
    parse_properties(fixed)


@pytest.mark.parametrize("formula", NEITHER)
def test_formulas_both_reject_get_no_hint(formula):
    stormpy = pytest.importorskip("stormpy")
    with pytest.raises(RuntimeError):
        stormpy.parse_properties(f"P=? [ {formula} ]")
    assert "Storm" not in _error(f"P=? [ {formula} ]")


@pytest.mark.parametrize("seed", (3, 16, 27))
def test_the_advice_means_what_storm_reads_and_shared_formulas_agree(tmp_path, seed):
    """The advised property (ours) against Storm's value of the original text, and the
    formulas both read against each other, at every state."""
    stormpy = pytest.importorskip("stormpy")
    gen, prog, ours = _storm_program(tmp_path, seed)
    options = stormpy.BuilderOptions(build_full=True)
    options.set_build_state_valuations()
    smodel = stormpy.build_model[stormpy.Rational](prog, options=options)
    index = _storm_index(smodel, ours)
    q = "=?" if gen.dtmc else "max=?"
    storm_texts, our_texts = [], []
    for formula, _ in STORM_ONLY:
        storm_texts.append(f"P{q} [ {formula} ]")
        msg = _error(storm_texts[-1])
        our_texts.append(re.search(r"\(the whole property: (.*)\)$", msg).group(1))
    for formula in BOTH:
        storm_texts.append(f"P{q} [ {formula} ]")
        our_texts.append(storm_texts[-1])
    for st, ot, values in zip(storm_texts, our_texts, _ours_at_every_state(ours, our_texts)):
        ref = _storm_at_every_state(stormpy, smodel, stormpy.parse_properties(st, prog)[0],
                                    stormpy.environments.exact())
        for s, v in enumerate(values):
            r = Fraction(str(ref[int(index[s])]))
            assert abs(Fraction(v) - r) <= Fraction(1, 10**9), (st, ot, s, v, float(r), gen.text)


def test_the_hint_rewrites_only_the_statement_that_failed():
    text = "".join(f'"p{i}": Pmax=? [ F "a{i % 7}" ];\n' for i in range(2000))
    text += '"last": P=? [ ' + " & ".join('X "b"' for _ in range(30)) + " ]\n"
    msg = _error(text)
    assert msg.startswith("<properties>:2001:") and "(the whole property: P=? [ X \"b\" & (X" in msg
    parse_properties(re.search(r"\(the whole property: (.*)\)$", msg).group(1))
    # a statement too long for the rewrite: the plain error
    long = "P=? [ " + " & ".join('X "b"' for _ in range(1000)) + " ]"
    assert "Storm" not in _error(long)
