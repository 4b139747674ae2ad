"""The states a property file has decided: what the builder need not expand.

- :func:`terminal_for` -- a ``terminal`` callback for :func:`ltlmdp.prism.read_prism`
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ltlmdp.errors import PrismError
from ltlmdp.prism import ast
from ltlmdp.prism.compile import EvalError, ExprTypeError, fold, typecheck
from ltlmdp.errors import PropertyError
from ltlmdp.prism.props.parse import PropertyFile
from ltlmdp.prism.props.scope import Scope
from ltlmdp.prism.props.typecheck import is_propositional

__all__ = ["terminal_for"]


class _NoCut(Exception):
    pass


def terminal_for(pfile: PropertyFile, constants: Mapping[str, Any] | None = None):
    """A ``terminal`` callback for :func:`ltlmdp.prism.read_prism`: given the checked
    program, the states where every property of *pfile* is already decided, or None.

    Only properties whose value at the initial states depends on nothing after such a
    state qualify: a ``P`` operator (with the default filter, or a filter over
    ``"init"``) around ``F b``, ``a U b`` (unbounded, with lower bound 0, or with a
    reward bound ``<=``/``<``) or ``G a`` of state formulas, and an ``R`` or ``T``
    operator around ``F b``; the states are then ``b | !a`` (``!a`` for ``G``, ``b`` for
    ``R`` and ``T``), and for several properties the states where all of them are decided. Anything else, or a
    name this cannot resolve on the program (the resolution on the built model reports
    it), gives None: the whole model is built.
    """
    def make(program) -> ast.Expr | None:
        try:
            scope = Scope.of_program(program, pfile, dict(constants or {}))
            parts = [_decided(p.expr, scope, program) for p in pfile.properties]
        except (_NoCut, PrismError, PropertyError):
            return None
        e = parts[0]
        for x in parts[1:]:
            e = ast.Binary("&", e, x)
        try:
            if typecheck(e, program.var_types) != "bool":
                return None
            e = fold(e, program.var_types)
        except (ExprTypeError, EvalError):
            return None
        if isinstance(e, ast.Literal):
            return None         # decided everywhere or nowhere: nothing to cut
        return e
    return make


def _decided(e: ast.Expr, scope: Scope, program) -> ast.Expr:
    if isinstance(e, ast.FilterOp):
        if e.op not in ("forall", "exists", "state", "first", "min", "max", "range", "sum",
                        "avg", "count") or not (isinstance(e.states, ast.LabelRef)
                                                and e.states.name == "init"):
            raise _NoCut
        e = e.operand
    if isinstance(e, ast.RewardOp) and e.path.op == "F" and is_propositional(e.path.target):
        return _on_program(e.path.target, scope, program)   # R, T of F b: b decides
    if not isinstance(e, ast.ProbOp):
        raise _NoCut
    path = e.path
    while isinstance(path, ast.Unary) and path.op == "!":
        path = path.operand
    if not isinstance(path, ast.Temporal) or path.op not in ("F", "U", "G") \
            or not all(is_propositional(x) for x in path.operands):
        raise _NoCut
    b = path.bound
    if b is not None:
        lo = b.low if b.op == "[]" else ast.Literal(0) if b.op in ("<=", "<") else None
        if lo is None:
            raise _NoCut
        lo = fold(_on_program(lo, scope, program))
        if not (isinstance(lo, ast.Literal) and lo.value == 0):
            raise _NoCut
    ops = [_on_program(x, scope, program) for x in path.operands]
    if path.op == "F":
        return ops[0]
    if path.op == "G":
        return ast.Unary("!", ops[0])
    return ast.Binary("|", ops[1], ast.Unary("!", ops[0]))


def _on_program(e: ast.Expr, scope: Scope, program) -> ast.Expr:
    """*e* over the program's variables only (labels replaced by their expressions)."""
    e = scope.expand(e)

    def leaf(node: ast.Expr) -> ast.Expr | None:
        if isinstance(node, ast.LabelRef):
            if node.name not in program.labels:
                raise _NoCut          # "init", "deadlock": not an expression of the program
            return program.labels[node.name]
        return None
    return ast.substitute(e, leaf)
