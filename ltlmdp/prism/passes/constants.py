"""Constants (PRISM's ``ConstantList`` and ``ExpandConstants``): one table for model files and
property files.

- :func:`evaluate` -- the values of a file's constant declarations, in dependency order
  (in any order of definition; a cycle is an error), with the values given for the
  undefined ones (all missing ones are named at once); an untyped constant is an int,
  as in PRISM
- :func:`given_value` -- a value given for a constant (``--const N=6``) as its type
- :func:`parse_constant_values` -- ``--const N=6,K=2`` to ``{"N": "6", "K": "2"}``
- :func:`undefined_message` -- the message naming constants that lack a value
- :func:`substitute` -- an expression with constant names replaced by their values
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ltlmdp.errors import PrismError
from ltlmdp.prism import ast
from ltlmdp.prism.compile import EvalError, ExprTypeError, fold, typecheck
from ltlmdp.prism.parser import error_at, parse_expression
from ltlmdp.prism.passes.formulas import expand
from ltlmdp.prism.passes.semantics import Fail
from ltlmdp.util import did_you_mean

__all__ = ["Value", "evaluate", "given_value", "parse_constant_values", "undefined_message",
           "substitute", "expression_over"]

Value = int | float | bool

_INTEGER = re.compile(r"-?[0-9]+")

#: the nodes a constant's value may hold
_CONSTANT_NODES = (ast.Literal, ast.Ident, ast.Unary, ast.Binary, ast.Ite, ast.Call)


def substitute(e: ast.Expr, values: Mapping[str, Any]) -> ast.Expr:
    """*e* with every identifier that names a constant of *values* replaced by its value."""
    if not values:
        return e
    return ast.substitute(e, lambda n: ast.Literal(values[n.name], n.pos)
                          if isinstance(n, ast.Ident) and n.name in values else None)


def parse_constant_values(specs: Iterable[str] | str | None) -> dict[str, str]:
    """``["N=6,K=2", "p=0.5"]`` (as given to ``--const``) -> ``{"N": "6", "K": "2", "p": "0.5"}``.

    Raises
    ------
    PrismError
        For an item that is not ``NAME=VALUE`` or a name given twice.
    """
    if specs is None:
        return {}
    if isinstance(specs, str):
        specs = [specs]
    out: dict[str, str] = {}
    for spec in specs:
        for item in spec.split(","):
            item = item.strip()
            if not item:
                continue
            name, eq, value = item.partition("=")
            name, value = name.strip(), value.strip()
            if not eq or not name or not value:
                raise PrismError(f"--const item {item!r} (expected NAME=VALUE, e.g. N=6)")
            if name in out:
                raise PrismError(f"--const gives {name!r} twice ({out[name]} and {value})")
            out[name] = value
    return out


def undefined_message(missing: Sequence[str], of: str = "") -> str:
    """The message for constants *missing* a value (``of``: e.g. " of the property file")."""
    many = len(missing) > 1
    return (f"undefined constant{'s' if many else ''} {', '.join(missing)}{of} (give "
            f"{'their values' if many else 'its value'} with --const "
            f"{','.join(n + '=...' for n in missing)})")


def _article(typ: str) -> str:
    return "an int" if typ == "int" else f"a {typ}"


def given_value(name: str, declared: str | None, raw: Any) -> Value:
    """A value given by the caller for constant *name* of type *declared* (None: int):
    a Python value or a PRISM literal as text (``"6"``, ``"-0.5"``, ``"true"``)."""
    typ = declared or "int"
    if isinstance(raw, str):
        text = raw.strip()
        expected = "true or false" if typ == "bool" else "a number"
        if _INTEGER.fullmatch(text):     # (an integer literal out of range is a syntax error)
            return _as_type(name, raw, typ, int(text))
        try:
            e = parse_expression(text, source=f"--const {name}")
        except PrismError:
            raise PrismError(f"--const {name}={raw}: not a value (expected {expected})") from None
        neg = isinstance(e, ast.Unary) and e.op == "-"
        lit = e.operand if neg else e  # type: ignore[attr-defined]
        if not isinstance(lit, ast.Literal) or (neg and isinstance(lit.value, bool)):
            raise PrismError(f"--const {name}={raw}: not a value (expected {expected})")
        value: Any = -lit.value if neg else lit.value
    else:
        value = raw
    return _as_type(name, raw, typ, value)


def _as_type(name: str, raw: Any, typ: str, value: Any) -> Value:
    if typ == "bool":
        if not isinstance(value, bool):
            raise PrismError(f"--const {name}={raw}: {name} is a bool (expected true or false)")
        return value
    if isinstance(value, bool):
        raise PrismError(f"--const {name}={raw}: {name} is {_article(typ)} (expected a number)")
    if typ == "int":
        if isinstance(value, float):
            if not value.is_integer():
                raise PrismError(f"--const {name}={raw}: {name} is an int (expected an integer)")
            value = int(value)
        value = int(value)
        if not ast.INT_MIN <= value <= ast.INT_MAX:
            raise PrismError(f"--const {name}={raw}: {value} is outside {ast.INT_RANGE}")
        return value
    return float(value)


def evaluate(decls: Sequence[ast.Constant], given: Mapping[str, Any], *, owner: str, fail: Fail,
             source: str, known: Mapping[str, Value] | None = None,
             formulas: Mapping[str, ast.Expr] | None = None,
             kinds: Mapping[str, str] | None = None) -> dict[str, Value]:
    """The values of the constants *decls* of the *owner* (``"model"``, ``"property file"``).

    Parameters
    ----------
    decls :
        The file's constant declarations, in file order.
    given :
        Values of the constants it leaves undefined (see :func:`given_value`).
    fail :
        ``fail(message, pos)``: the error at *pos* of the file.
    source :
        The file's name, for errors that concern the file as a whole.
    known :
        Values a value may use besides the file's own (a property file's constants may
        use the model's).
    formulas :
        Expanded formulas a value may use.
    kinds :
        Other names of the namespace and what they are (``"variable of module M"``,
        ``"formula"``), for the messages.

    Returns
    -------
    dict
        *known* and the value of every declared constant (a double as a float).

    Raises
    ------
    PrismError
        Naming the first problem: a given value for no (or an already defined) constant,
        missing values, a cycle, a value that uses anything but constants, a type error,
        a value that cannot be evaluated.
    """
    decl = {k.name: k for k in decls}
    kinds = dict(kinds or {})
    for name in given:
        if name not in decl:
            kind_of = kinds.get(name)
            why = f" ({name!r} is a {kind_of})" if kind_of else did_you_mean(name, decl)
            raise PrismError(f"--const {name}: the {owner} has no constant {name!r}{why} (its "
                             f"constants: {', '.join(decl) or 'none'})", source=source)
        if decl[name].value is not None:
            pos = decl[name].pos
            raise PrismError(f"--const {name}: the {owner} already defines {name!r} (line "
                             f"{pos.line if pos else '?'})", source=source)
    missing = [k.name for k in decls if k.value is None and k.name not in given]
    if missing:
        raise PrismError(undefined_message(missing, "" if owner == "model" else f" of the {owner}"),
                         source=source)
    values: dict[str, Value] = dict(known or {})
    for name, raw in given.items():
        values[name] = given_value(name, decl[name].type, raw)

    def value(name: str, chain: tuple[str, ...]) -> Value:
        if name in values:
            return values[name]
        k = decl[name]
        if name in chain:
            cycle = " -> ".join(chain[chain.index(name):] + (name,))
            raise fail(f"constant {name!r} is defined in terms of itself ({cycle})", k.pos)
        assert k.value is not None
        where = k.value.pos or k.pos
        e = expand(k.value, formulas or {})
        for node in ast.walk(e):
            if isinstance(node, ast.Ident):
                n = node.name
                if n in decl:
                    value(n, chain + (name,))
                elif n in values:
                    continue
                elif "variable" in kinds.get(n, ""):
                    raise fail(f"constant {name!r} depends on variable {n!r} (a constant may use "
                               "constants only)", node.pos)
                else:
                    raise fail(f"unknown identifier {n!r} in the value of constant {name!r}"
                               f"{did_you_mean(n, list(decl) + list(values))}", node.pos)
            elif not isinstance(node, _CONSTANT_NODES):
                raise fail(f"the value of constant {name!r} must be a constant expression",
                           node.pos or where)
        e = substitute(e, values)
        try:
            typ = typecheck(e, {})
        except ExprTypeError as exc:
            raise fail(f"{exc.message} (in the value of constant {name!r})", exc.pos or where) from None
        want = k.type or "int"
        if (want == "bool") != (typ == "bool"):
            raise fail(f"constant {name!r} is {_article(want)}, but its value {str(k.value)!r} is "
                       f"{'a Boolean' if typ == 'bool' else 'a number'}", where)
        if want == "int" and typ == "double":
            extra = "; an untyped constant is an int, as in PRISM: write 'const double'" \
                if k.type is None else ""
            raise fail(f"constant {name!r} is an int, but its value {str(k.value)!r} is a "
                       f"double{extra}", where)
        try:
            out = fold(e)
        except EvalError as exc:
            raise fail(f"{exc.message} (in the value of constant {name!r})", exc.pos or where) from None
        assert isinstance(out, ast.Literal)
        values[name] = float(out.value) if want == "double" else out.value
        return values[name]

    for k in decls:
        value(k.name, ())
    return values


def expression_over(text: str, formulas: Mapping[str, ast.Expr], constants: Mapping[str, Value],
                    var_types: Mapping[str, str], *, source: str = "<expression>",
                    want: str | None = "bool") -> ast.Expr:
    """*text* as an expression over a checked program's variables (*var_types*),
    *formulas* and *constants*: expanded, substituted, type-checked (of type *want* unless
    None) and folded. Labels are not expanded (a quoted name is an error)."""
    e = parse_expression(text, source=source)
    e = substitute(expand(e, formulas), constants)
    try:
        typ = typecheck(e, var_types)
        if want is not None and typ != want and not (want == "double" and typ == "int"):
            raise ExprTypeError(f"expected a {'Boolean' if want == 'bool' else want} expression, "
                                f"got {'a Boolean' if typ == 'bool' else 'an ' + typ} one", e.pos)
        return fold(e, var_types)
    except (ExprTypeError, EvalError) as exc:
        raise error_at(exc.message, exc.pos, source, text) from None
