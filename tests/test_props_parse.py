"""PRISM property files: the grammar (PRISM's precedence), declarations, names, the text
kept per property, printing that parses back, and located syntax errors."""

from __future__ import annotations

import pytest

from ltlmdp.errors import PrismError
from ltlmdp.logic import parse as parse_ltl
from ltlmdp.prism import ast, parse_expression, parse_model
from ltlmdp.prism.props import parse_properties, path_to_ltl


def one(text: str) -> ast.Expr:
    pf = parse_properties(text)
    assert len(pf.properties) == 1
    return pf.properties[0].expr


def path_of(text: str) -> ast.Expr:
    e = one(text)
    assert isinstance(e, ast.ProbOp)
    return e.path


def test_temporal_operators_bind_looser_than_boolean_ones():
    # PRISM: G F a & b is G F (a & b) (Spot would read (G F a) & b)
    p = path_of('P=? [ G F "a" & "b" ]')
    assert isinstance(p, ast.Temporal) and p.op == "G"
    inner = p.operands[0]
    assert isinstance(inner, ast.Temporal) and inner.op == "F"
    assert isinstance(inner.operands[0], ast.Binary) and inner.operands[0].op == "&"
    # !a U b is (!a) U b; the operands of U are unary-level
    u = path_of('P=? [ !"a" U "b" ]')
    assert u.op == "U" and isinstance(u.operands[0], ast.Unary)
    # a U b & c is a U (b & c)
    u = path_of("P=? [ x=1 U y=2 & z=3 ]")
    assert u.op == "U" and isinstance(u.operands[1], ast.Binary) and u.operands[1].op == "&"
    # Boolean combinations of temporal formulas need parentheses, as in PRISM
    both = path_of('P=? [ (F "a") & (G "b") ]')
    assert isinstance(both, ast.Binary) and both.op == "&"
    with pytest.raises(PrismError):
        parse_properties('P=? [ F "a" | F "b" ]')


def test_path_formulas_become_the_ltl_of_the_spot_parser():
    names = {}

    def atom(e):
        names[str(e)] = e
        return str(e).replace('"', "'")

    f = path_to_ltl(path_of('Pmax=? [ G F "a" & "b" ]'), atom)
    assert f == parse_ltl("G F \"'a' & 'b'\"")
    f = path_to_ltl(path_of('Pmax=? [ (G !"c") & (G F "a") ]'), atom)
    assert f == parse_ltl("G \"!'c'\" & G F \"'a'\"")
    # atoms are the maximal state subformulas
    f = path_to_ltl(path_of("Pmin=? [ x=1 | y<2 U X z>0 ]"), atom)
    assert f == parse_ltl('"x = 1 | y < 2" U X "z > 0"')


def test_step_bounds_expand_into_nested_x():
    from ltlmdp.prism.props import EXPANSION_LIMIT, PropertyError
    from ltlmdp.prism.props.resolve import _prepare_path

    def prepared(text):
        class Scope:
            var_types: dict = {}
        return _prepare_path(path_of(text), Scope())

    f = path_to_ltl(prepared('P=? [ "a" U<=2 "b" ]'), lambda e: e.name)
    assert f == parse_ltl("b | (a & X(b | (a & X b)))")
    f = path_to_ltl(prepared('P=? [ F[1,2] "b" ]'), lambda e: e.name)
    assert f == parse_ltl("X(b | X b)")
    f = path_to_ltl(prepared('P=? [ G>=2 "a" ]'), lambda e: e.name)   # G = !F!
    assert f == parse_ltl("!(X(X(true U !a)))")
    # the limit is the nesting depth the translator takes: F and G nest two levels a step, U three
    for text in (f'P=? [ F<={EXPANSION_LIMIT + 1} "a" ]', 'P=? [ F<=50 "a" ]', 'P=? [ "a" U<=34 "b" ]',
                 'P=? [ (F<=20 "a") & (G<=50 "b") ]'):
        with pytest.raises(PropertyError, match="nested [0-9]+ levels deep, more than the 100"):
            path_to_ltl(prepared(text), lambda e: e.name)
    for text in ('P=? [ F<=49 "a" ]', 'P=? [ "a" U<=32 "b" ]', 'P=? [ (F<=45 "a") & (G<=45 "b") & (F<=45 "b") ]'):
        assert path_to_ltl(prepared(text), lambda e: e.name).depth() <= EXPANSION_LIMIT
    with pytest.raises(PropertyError, match="X operators, more than the 1000"):
        path_to_ltl(prepared(" & ".join([f'(F<=40 "a{i}")' for i in range(30)]).join(["P=? [ ", " ]"])),
                    lambda e: e.name)


def test_named_properties_separators_and_text():
    text = """// a comment
const int k = 2;
label "both" = x=1 & y=1;
formula near = x < 3;
"first": Pmax=? [ F<=k "goal" ];  // trailing comment
P>=0.5 [ G F near ]
"third" : Pmin=? [ /* inside */ F "both" ]; Pmax=? [ X x=2 ]
"""
    pf = parse_properties(text, source="f.props")
    assert [c.name for c in pf.constants] == ["k"]
    assert [lab.name for lab in pf.labels] == ["both"]
    assert [f.name for f in pf.formulas] == ["near"]
    got = [(p.name, p.text, p.pos.line) for p in pf.properties]
    assert got == [("first", 'Pmax=? [ F<=k "goal" ]', 5), (None, "P>=0.5 [ G F near ]", 6),
                   ("third", 'Pmin=? [ F "both" ]', 7), (None, "Pmax=? [ X x=2 ]", 7)]
    assert [p.name for p in pf.select(["third", "first"]).properties] == ["third", "first"]
    with pytest.raises(PrismError, match="no property named 'thrid'.*did you mean 'third'"):
        pf.select(["thrid"])


def test_property_operators_and_filters():
    e = one("Pmax=? [ F x=1 {x=0 & y=0}{max} ]")
    assert isinstance(e, ast.FilterOp) and e.op == "max" and e.invisible
    e = one("P>=0.9 [ F x=1 {x=0} ]")
    assert isinstance(e, ast.FilterOp) and e.op == "forall"
    e = one("filter(avg, P=? [ G F (s=2 & (X s=5)) ], s=0 | s=4)")
    assert isinstance(e, ast.FilterOp) and e.op == "avg" and not e.invisible
    assert one("filter(+, P=? [ F s=2 ])").op == "sum"
    e = one('1 - Pmax=? [ F "err" ]')
    assert isinstance(e, ast.Binary) and isinstance(e.right, ast.ProbOp)
    assert one("P max=? [ F x=1 ]").query == "max=?"
    assert one("P<=0.1 [ F x=1 ]").query == "<="
    for text, op in [('E [ F "a" ]', "E"), ('A [ G "a" ]', "A"), ('E[ (G E[ F s=4 ]) => (F s=4) ]', "E")]:
        node = one(text)
        assert isinstance(node, ast.PathQuant) and node.op == op
        assert one(str(node)) == node
    # R and S are operators of their own (tests/test_props_rewards.py)
    assert isinstance(one('R{"r"}max=? [ F "a" ]'), ast.RewardOp)
    assert isinstance(one("S=? [ x=1 ]"), ast.LongRunOp)
    with pytest.raises(PrismError, match="unknown filter operator 'median'"):
        parse_properties("filter(median, P=? [ F x=1 ])")


def test_time_bounds():
    for text, op in [("F<=5 x=1", "<="), ("F<5 x=1", "<"), ("F>=2 x=1", ">="), ("F>2 x=1", ">"),
                     ("F=3 x=1", "="), ("F[1,4] x=1", "[]"), ("x=0 U<=k x=1", "<="),
                     ("G<=(k+1) x=1", "<="), ("x=0 R[2,3] x=1", "[]"), ("F<=k (x=1)", "<=")]:
        t = path_of(f"P=? [ {text} ]")
        assert isinstance(t, ast.Temporal) and t.bound is not None and t.bound.op == op, text
    # F<=k (x) : k is the bound (an identifier before a parenthesis, as in PRISM)
    t = path_of("P=? [ F<=k (x=1) ]")
    assert isinstance(t.bound.low, ast.Ident) and t.bound.low.name == "k"


def test_keywords_do_not_split_names():
    # an operator word or keyword that begins a longer name is that name
    e = parse_expression("truex & minx > 2 & falsey")
    assert {i.name for i in ast.identifiers(e)} == {"truex", "minx", "falsey"}
    m = parse_model("mdp\nmodule Mx Fx : [0..1]; Px : bool; [] Fx=0 & !Px -> (Fx'=1); endmodule")
    assert [v.name for v in m.modules[0].variables] == ["Fx", "Px"]
    # and in property files: Fx is a name, F x an operator
    t = path_of("Pmax=? [ F Fx=1 ]")
    assert t.op == "F" and isinstance(t.operands[0], ast.Binary)
    # a model may still use the operator words as names (PRISM reserves them; we need not)
    m = parse_model("mdp\nmodule M F : [0..1]; [] F=0 -> (F'=1); endmodule")
    assert m.modules[0].variables[0].name == "F"


@pytest.mark.parametrize("text", [
    'Pmax=? [ G F "a" & "b" ]', 'P>=0.5 [ !"a" U<=3 "b" ]', 'Pmin=? [ (F G x=1) | (G F y>2) ]',
    "P=? [ x=1 W[2,5] (y=2 & z<1) ]", 'filter(max, Pmax=? [ X X "a" ], x=0 | y=1)',
    '1 - Pmax=? [ F "a" ]', "P<0.25 [ G>=3 x!=1 ]", "Pmax=? [ F<=(k+1) x=1 ]",
])
def test_printing_parses_back(text):
    e = one(text)
    assert one(str(e)) == e


@pytest.mark.parametrize("text, line, column", [
    ("P=? [ F x=1", 1, 12),
    ("const int k = 2;\nPmax=? [ F<= x=1 ]", 2, 15),   # the bound is x, then = is unexpected
    ("Pmax=? [ F x=1 ];\nPmin=? [ G G ]", 2, 14),
    ('"a": P=? [ F x=1 ];\n"a": P=? [ G x=1 ]', 2, 1),
])
def test_syntax_errors_are_located(text, line, column):
    with pytest.raises(PrismError) as info:
        parse_properties(text, source="f.props")
    err = info.value
    assert err.source == "f.props" and err.line == line and err.column == column, str(err)
    assert str(err).startswith(f"f.props:{line}:")


def test_empty_and_declaration_only_files_are_errors():
    for text in ["", "  // nothing\n", "const int k = 1;\n"]:
        with pytest.raises(PrismError, match="no properties"):
            parse_properties(text)
    with pytest.raises(PrismError, match="a second declaration of 'k'"):
        parse_properties("const int k = 1;\nconst int k = 2;\nP=? [ F x=k ]")
