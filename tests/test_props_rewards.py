"""PRISM's and Storm's reward operators in property files: syntax (PRISM's precedence,
Storm's and PRISM 4.11's discount spellings, Storm's T, LRA and reward bounds), printing
that parses back, and resolution against a model (reward structures by name, by index
or the first one; each problem one property's error)."""

from __future__ import annotations

import pytest

from ltlmdp.errors import PrismError
from ltlmdp.prism import ast, parse_model
from ltlmdp.prism.passes import check
from ltlmdp.prism.builder import build
from ltlmdp.prism.props import parse_properties, read_properties, resolve

DATA = __import__("pathlib").Path(__file__).parent / "data"


def one(text: str) -> ast.Expr:
    pf = parse_properties(text)
    assert len(pf.properties) == 1
    return pf.properties[0].expr


@pytest.mark.parametrize("text, query, ref, op, steps, discount", [
    ('R{"time"}max=? [ F "done" ]', "max=?", "time", "F", None, None),
    ("Rmin=? [ C<=5 ]", "min=?", None, "C", 5, None),
    ("R=? [ C ]", "=?", None, "C", None, None),
    ("R{2}>=3.5 [ I=k ]", ">=", 2, "I", "k", None),
    ("R=? [ Cdiscount=0.9 ]", "=?", None, "C", None, 0.9),          # Storm
    ("R{\"r\"}max=? [ C<=k discount=0.9 ]", "max=?", "r", "C", "k", 0.9),
    ("R=? [ C<=5discount=1/2 ]", "=?", None, "C", 5, "1 / 2"),
    ("Rmax=? [ C{discount=0.9} ]", "max=?", None, "C", None, 0.9),   # PRISM 4.11
    ("R=? [ C<=3{ discount = 0.5 } ]", "=?", None, "C", 3, 0.5),
    ("R min=? [ S ]", "min=?", None, "S", None, None),
    ("R=? [ LRA ]", "=?", None, "S", None, None),
    ("R=? [ MP ]", "=?", None, "S", None, None),
])
def test_reward_operators(text, query, ref, op, steps, discount):
    e = one(text)
    assert isinstance(e, ast.RewardOp) and e.op == "R" and e.query == query
    if ref is None:
        assert e.reward is None
    elif isinstance(ref, str):
        assert isinstance(e.reward, ast.LabelRef) and e.reward.name == ref
    else:
        assert isinstance(e.reward, ast.Literal) and e.reward.value == ref
    p = e.path
    assert isinstance(p, ast.RewardPath) and p.op == op
    for got, want in ((p.steps, steps), (p.discount, discount)):
        if want is None:
            assert got is None
        elif isinstance(want, str):
            assert str(got) == want
        else:
            assert isinstance(got, ast.Literal) and got.value == want
    assert one(str(e)) == e          # the printed form parses back to the same tree


def test_storm_time_and_long_run_operators():
    e = one('Tmin=? [ F "success" ]')
    assert isinstance(e, ast.RewardOp) and e.op == "T" and e.query == "min=?"
    assert e.path.op == "F" and e.path.target == ast.LabelRef("success")
    assert one("T=? [F x=1]").query == "=?" and one("Tmax=? [F x=1]").query == "max=?"
    for text, op, query in [("S=? [ x=1 ]", "S", "=?"), ("LRA=? [ x=1 ]", "LRA", "=?"),
                            ('LRAmax=? [ "a" ]', "LRA", "max=?"), ("LRAmin=? [ x=1 ]", "LRA", "min=?")]:
        e = one(text)
        assert isinstance(e, ast.LongRunOp) and (e.op, e.query) == (op, query), text
        assert one(str(e)) == e
    e = one("S>=0.25 [ x=1 ]")
    assert e.query == ">=" and e.bound == ast.Literal(0.25)
    # T and LRA are names where they are no operator
    e = one("filter(max, P=? [ F T>3 ], LRA=2)")
    assert {i.name for i in ast.identifiers(e)} == {"T", "LRA"}


@pytest.mark.parametrize("text, op, rel, ref", [
    ('Pmin=? [ F^{rew{"time"}<=deadline} x=1 ]', "F", "<=", "time"),
    ('Pmax=? [ F^{rew{"u"}>=B} x=1 ]', "F", ">=", "u"),
    ("Pmax=? [ x=0 U^{rew{2}<3} x=1 ]", "U", "<", 2),
    ("Pmax=? [ F{rew>4} x=1 ]", "F", ">", None),
])
def test_reward_bounded_until(text, op, rel, ref):
    e = one(text)
    t = e.path
    assert isinstance(t, ast.Temporal) and t.op == op and t.bound.rewarded and t.bound.op == rel
    if ref is None:
        assert t.bound.reward is None
    elif isinstance(ref, str):
        assert t.bound.reward == ast.LabelRef(ref)
    else:
        assert t.bound.reward == ast.Literal(ref)
    assert one(str(e)) == e
    # Storm's steps bound is a step bound
    t = one("P=? [ F^{steps<=4} x=1 ]").path
    assert not t.bound.rewarded and t.bound.op == "<=" and t.bound.low == ast.Literal(4)


def test_the_qcomp_property_files_with_rewards_parse():
    """firewire.false.props failed to parse entirely on its reward-bounded property."""
    pf = read_properties(DATA / "qcomp" / "firewire" / "firewire.false.props")
    kinds = {p.name: type(p.expr).__name__ for p in pf.properties}
    assert kinds == {"elected": "ProbOp", "time_max": "RewardOp", "time_min": "RewardOp",
                     "time_sending": "RewardOp", "deadline": "ProbOp"}
    for folder in ("qcomp", "qcomp-dtmc"):
        for f in sorted((DATA / folder).glob("*/*.pr*")) + sorted((DATA / folder).glob("*/*.props")):
            if f.suffix in (".props", ".prctl", ".pctl"):
                read_properties(f)


MODEL = """mdp
module M
  x : [0..2] init 0;
  [a] x<2 -> (x'=x+1);
  [b] x<2 -> 0.5:(x'=x+1) + 0.5:(x'=x);
endmodule
rewards "acts" [a] true : 2; [b] x=0 : 1; endrewards
rewards "st" x=1 : 3; endrewards
rewards x>=0 : 1; [a] true : 1; endrewards
rewards "none" endrewards
"""


@pytest.fixture(scope="module")
def model():
    return build(check(parse_model(MODEL)))[0]


def resolved(model, text, **consts):
    return resolve(parse_properties(text), model, consts)


def test_reward_structures_by_name_by_index_and_the_first(model):
    from ltlmdp.prism import read_prism

    # the builder's mappings hold state and action parts apart; read_prism keeps the order
    assert set(model.reward_structures) == {"acts", "st", "default"}
    f = DATA.parent / "_rewards_order.nm"
    f.write_text(MODEL)
    try:
        m = read_prism(f)
    finally:
        f.unlink()
    assert m.reward_structures == ("acts", "st", "default", "none")
    rs = resolved(m, 'const int k; R=? [ C<=2 ]; R{1}max=? [ C ]; R{2}min=? [ I=1 ]; '
                     'R{k+1}=? [ F x=2 ]; R{"none"}max=? [ C<=3 ]', k=2)
    assert [r.error for r in rs] == [None] * 5
    names = [r.expr.operand.reward.name for r in rs]
    assert names == ["acts", "acts", "st", "default", "none"]
    assert [r.kind for r in rs] == ["R", "Rmax", "Rmin", "R", "Rmax"]


def test_reward_problems_are_errors_of_the_property(model):
    rs = resolved(model, 'R{"nope"}=? [ C ]; R{7}=? [ C ]; R{0.5}=? [ C ]; R=? [ C<=-1 ]; '
                         'R=? [ I=1.5 ]; R=? [ Cdiscount=1 ]; R=? [ C<=2 discount=0 ]; '
                         'P=? [ F x=1 ]')
    errors = [r.error for r in rs]
    assert 'no reward structure "nope"' in errors[0] and "its reward structures" in errors[0]
    assert "index 7 is out of range" in errors[1]
    assert "not an integer" in errors[2]
    assert "negative" in errors[3] and "not an integer" in errors[4]
    assert "not in the open interval (0, 1)" in errors[5] and "(0, 1)" in errors[6]
    assert errors[7] is None
    assert not any(r.not_supported for r in rs)
    # a model without reward structures: the R property's own error; T needs none
    bare = build(check(parse_model("dtmc module M x : [0..1] init 0; [] true -> (x'=1); endmodule")))[0]
    a, b = resolved(bare, "R=? [ F x=1 ]; T=? [ F x=1 ]")
    assert a.error == "R: the model has no reward structures (expected a rewards ... endrewards block)"
    assert b.error is None


def test_reward_type_errors_are_errors_of_the_file(model):
    for text, what in [("R{\"acts\"}>=true [ C ]", "reward bound"),
                       ("R=? [ F x+1 ]", "Boolean state formula"),
                       ("R=? [ C<=(x=1) ]", "step bound"),
                       ("S=? [ x+1 ]", "Boolean state formula"),
                       ('R=? [ F "nolabel" ]', "unknown label")]:
        with pytest.raises(PrismError, match=what):
            resolved(model, text)


def test_not_supported_reward_forms(model):
    rs = resolved(model, 'R=? [ F x=1 U x=2 ]; Pmax=? [ G F^{rew<=2} x=2 ]; '
                         'Pmax=? [ X^{rew<=2} x=2 ]')
    assert all(r.not_supported for r in rs), [r.error for r in rs]
    # a reward operator inside a state formula is fine: it is a state formula itself, also
    # inside a P operator's path formula (nested operators: tests/test_props_nested_storm.py)
    (r,) = resolved(model, 'Pmax=? [ F R{"st"}max=? [ C<=1 ] > 1 ]')
    assert r.error is None
    (r,) = resolved(model, 'Pmax=? [ F (R=? [ C ] > 1) ]')
    assert r.error is None
    (r,) = resolved(model, 'R{"st"}max=? [ F Pmax=? [ X x=2 ] > 0.5 ]')
    assert r.error is None
