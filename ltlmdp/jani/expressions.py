"""JANI expressions (JSON trees) to the PRISM expression AST (:mod:`ltlmdp.prism.ast`).

The translation is where JANI's operators get PRISM's semantics, so that type
checking, folding and the vectorised evaluation (:mod:`ltlmdp.prism.compile`) are
shared with the PRISM front end:

- ``∧ ∨ ¬ ⇒ = ≠ < ≤ > ≥ + - * / ite`` are PRISM's ``& | ! => = != < <= > >= + - * / ?:``
  (``/`` is real division in both);
- ``%`` is ``mod`` (JANI's remainder takes the sign of the divisor: ``mod``'s
  ``0..n-1`` for the positive divisors PRISM allows); ``pow``, ``log``, ``floor``,
  ``ceil``, ``min``, ``max`` are PRISM's functions;
- the derived operators ``abs``, ``sgn`` and ``trc`` are written with ``?:``.

Every node of one translated expression carries the position of its root (a
:class:`~ltlmdp.prism.ast.Pos` whose line indexes the reader's table of JSON paths),
so an evaluation error names the JSON path of the expression.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ltlmdp.errors import JaniError
from ltlmdp.prism import ast
from ltlmdp.util import did_you_mean

__all__ = ["translate", "BINARY", "UNARY"]

#: JANI binary operators -> PRISM's
BINARY = {"∧": "&", "∨": "|", "⇒": "=>", "=": "=", "≠": "!=", "<": "<", "≤": "<=", ">": ">",
          "≥": ">=", "+": "+", "-": "-", "*": "*", "/": "/"}
_CALL2 = {"%": "mod", "pow": "pow", "log": "log", "min": "min", "max": "max"}
#: JANI unary operators (besides ``¬``)
UNARY = ("floor", "ceil", "abs", "sgn", "trc")


def _kind(x: Any) -> str:
    if isinstance(x, bool):
        return "a Boolean"
    if isinstance(x, (int, float)):
        return "a number"
    if isinstance(x, str):
        return "a string"
    if isinstance(x, list):
        return "an array"
    if x is None:
        return "null"
    return "an object"


def translate(j: Any, path: str, name: Callable[[str, str], ast.Expr], pos: ast.Pos | None,
              source: str, special: Callable[..., ast.Expr | None] | None = None) -> ast.Expr:
    """The AST of the JANI expression *j* found at JSON *path*.

    *name(identifier, path)* gives the node for an identifier (raising for an unknown
    one); every node gets *pos*. *special(object, path, translate)*, when given, may
    translate an operator object first (property operators), else returns None. A
    malformed expression is a :class:`JaniError` naming the JSON path of the offending
    part.
    """
    def fail(message: str, at: str) -> JaniError:
        return JaniError(f"{at}: {message}", source=source)

    def tr(x: Any, at: str) -> ast.Expr:
        if isinstance(x, bool):
            return ast.Literal(x, pos)
        if isinstance(x, int):
            if not ast.INT_MIN <= x <= ast.INT_MAX:
                raise fail(f"the integer {x} is outside {ast.INT_RANGE}", at)
            return ast.Literal(x, pos)
        if isinstance(x, float):
            return ast.Literal(x, pos)
        if isinstance(x, str):
            return name(x, at)
        if not isinstance(x, dict):
            raise fail(f"expected an expression (a number, a Boolean, an identifier or an "
                       f"object with \"op\"), got {_kind(x)}", at)
        if "constant" in x and "op" not in x:
            c = x["constant"]
            if c == "e":
                return ast.Literal(2.718281828459045, pos)
            if c == "π":
                return ast.Literal(3.141592653589793, pos)
            raise fail(f"unknown constant {c!r} (expected \"e\" or \"π\")", at + ".constant")
        op = x.get("op")
        if op is None:
            raise fail("missing field \"op\" (expected an operator)", at)
        if not isinstance(op, str):
            raise fail(f"\"op\" is {_kind(op)} (expected an operator name)", at + ".op")
        if special is not None:
            out = special(x, at, tr)
            if out is not None:
                return out

        def arg(key: str) -> ast.Expr:
            if key not in x:
                raise fail(f"missing field {key!r} of operator {op!r}", at)
            return tr(x[key], f"{at}.{key}")

        if op in BINARY:
            return ast.Binary(BINARY[op], arg("left"), arg("right"), pos)
        if op in _CALL2:
            return ast.Call(_CALL2[op], (arg("left"), arg("right")), pos)
        if op == "¬":
            return ast.Unary("!", arg("exp"), pos)
        if op == "ite":
            return ast.Ite(arg("if"), arg("then"), arg("else"), pos)
        if op in ("floor", "ceil"):
            return ast.Call(op, (arg("exp"),), pos)
        if op == "abs":
            e = arg("exp")
            return ast.Ite(ast.Binary("<", e, ast.Literal(0, pos), pos), ast.Unary("-", e, pos), e, pos)
        if op == "sgn":
            e = arg("exp")
            return ast.Ite(ast.Binary("<", e, ast.Literal(0, pos), pos), ast.Literal(-1, pos),
                           ast.Ite(ast.Binary(">", e, ast.Literal(0, pos), pos), ast.Literal(1, pos),
                                   ast.Literal(0, pos), pos), pos)
        if op == "trc":
            e = arg("exp")
            return ast.Ite(ast.Binary("<", e, ast.Literal(0, pos), pos), ast.Call("ceil", (e,), pos),
                           ast.Call("floor", (e,), pos), pos)
        raise fail(f"operator {op!r} is not supported in a model expression (expected one of "
                   f"{', '.join([*BINARY, *_CALL2, '¬', 'ite', 'floor', 'ceil', *UNARY[2:]])})"
                   f"{did_you_mean(op, [*BINARY, *_CALL2, 'ite', *UNARY])}", at + ".op")

    return tr(j, path)


def identifiers_of(j: Any) -> set[str]:
    """The identifier strings that occur in the JANI expression *j* (for dependency order)."""
    out: set[str] = set()
    stack = [j]
    while stack:
        x = stack.pop()
        if isinstance(x, str):
            out.add(x)
        elif isinstance(x, dict):
            for k, v in x.items():
                if k not in ("op", "comment", "fun"):
                    stack.append(v)
        elif isinstance(x, list):
            stack.extend(x)
    return out


def unknown(what: str, names: Mapping[str, Any] | list[str]) -> str:
    """``"; did you mean 'x'?"`` for an unknown name among *names*."""
    return did_you_mean(what, list(names))
