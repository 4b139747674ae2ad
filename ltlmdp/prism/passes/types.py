"""Types, after the constants are known (PRISM's ``TypeCheck`` and
``ModulesFileSemanticCheckAfterConstants``).

- :func:`variables` -- each variable's range and initial value (default: the lower bound,
  false), from constant expressions
- :class:`Resolver` -- an expression with constants substituted, its identifiers checked,
  type-checked against what its place wants and folded
- :func:`commands` -- every command's guard, probabilities and new values, resolved
- :func:`rewards` -- every reward item's guard and value, resolved

The typing rules of the expression language itself are :func:`ltlmdp.prism.compile.typecheck`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ltlmdp.prism import ast
from ltlmdp.prism.compile import EvalError, ExprTypeError, fold, typecheck
from ltlmdp.prism.passes.constants import Value, substitute
from ltlmdp.prism.passes.formulas import expand
from ltlmdp.prism.passes.semantics import Fail
from ltlmdp.prism.program import (CheckedCommand, CheckedUpdate, Program, RewardModel, Var,
                                  describe_command)
from ltlmdp.util import did_you_mean

__all__ = ["variables", "Resolver", "commands", "rewards"]


def _typed(e: ast.Expr, var_types: Mapping[str, str], what: str, fail: Fail) -> str:
    try:
        return typecheck(e, var_types)
    except ExprTypeError as exc:
        raise fail(f"{exc.message} (in {what})", exc.pos) from None


def _value(e: ast.Expr, what: str, fail: Fail) -> Value:
    try:
        out = fold(e)
    except EvalError as exc:
        raise fail(f"{exc.message} (in {what})", exc.pos or e.pos) from None
    assert isinstance(out, ast.Literal)
    return out.value


def _constant(e: ast.Expr, values: Mapping[str, Value], what: str, fail: Fail
              ) -> tuple[str, ast.Expr]:
    """(type, substituted expression) of the constant expression *e* (``what``: its place)."""
    e2 = substitute(e, values)
    for ident in ast.identifiers(e2):
        raise fail(f"{what} must be a constant expression, but it uses {ident.name!r}", ident.pos)
    return _typed(e2, {}, what, fail), e2


def variables(globals_: Sequence[ast.Variable], modules: Sequence[tuple[str, str, ast.Module]],
              values: Mapping[str, Value], has_init: bool, fail: Fail) -> list[Var]:
    """The globals, then each module's variables, with ranges and initial values (None for
    all when the model has ``init ... endinit``); formulas are expanded by now."""
    out: list[Var] = []

    def integer(e: ast.Expr, what: str, pos: ast.Pos | None) -> int:
        typ, e2 = _constant(e, values, what, fail)
        if typ != "int":
            raise fail(f"{what} must be an integer, but {str(e)!r} is not", e.pos or pos)
        return int(_value(e2, what, fail))  # type: ignore[arg-type]

    def add(v: ast.Variable, module: str | None) -> None:
        if v.kind == "int":
            raise fail(f"variable {v.name!r} is an unbounded int (not supported; give it a range, "
                       "e.g. [0..10])", v.pos)
        if v.kind == "clock":
            raise fail(f"variable {v.name!r} is a clock (PTAs are not supported)", v.pos)
        if has_init and v.init is not None:
            raise fail(f"variable {v.name!r} has an initial value, but the model has an "
                       "init...endinit block (expected one or the other)", v.init.pos or v.pos)
        if v.kind == "bool":
            lo, hi, init = 0, 1, 0
            if v.init is not None:
                what = f"the initial value of {v.name!r}"
                typ, e2 = _constant(v.init, values, what, fail)
                if typ != "bool":
                    raise fail(f"the initial value of Boolean {v.name!r} must be true or false",
                               v.init.pos or v.pos)
                init = int(bool(_value(e2, what, fail)))  # type: ignore[arg-type]
        else:
            lo = integer(v.low, f"the lower bound of {v.name!r}", v.pos)  # type: ignore[arg-type]
            hi = integer(v.high, f"the upper bound of {v.name!r}", v.pos)  # type: ignore[arg-type]
            if lo > hi:
                raise fail(f"variable {v.name!r} has the empty range [{lo}..{hi}]", v.pos)
            init = lo
            if v.init is not None:
                init = integer(v.init, f"the initial value of {v.name!r}", v.pos)
                if not lo <= init <= hi:
                    raise fail(f"the initial value {init} of {v.name!r} is outside its range "
                               f"[{lo}..{hi}]", v.init.pos or v.pos)
        out.append(Var(v.name, len(out), lo, hi, None if has_init else init, v.kind == "bool",
                       module, v.pos))

    for g in globals_:
        add(g, None)
    for name, _, mod in modules:
        for v in mod.variables:
            add(v, name)
    if not out:
        first = modules[0][2].pos if modules else None
        raise fail("the model has no variables (expected at least one, in a module or global)",
                   first)
    return out


class Resolver:
    """Expressions of the model over its variables: constants substituted, type-checked
    and folded."""

    def __init__(self, values: Mapping[str, Value], var_types: Mapping[str, str], fail: Fail) -> None:
        self.values = values
        self.var_types = var_types
        self.fail = fail

    def __call__(self, e: ast.Expr, want: str, what: str) -> ast.Expr:
        """*e* resolved; *want* is ``"bool"`` or ``"number"``; *what* names its place."""
        fail = self.fail
        e = substitute(e, self.values)
        for node in ast.walk(e):
            if isinstance(node, ast.Ident) and node.name not in self.var_types:
                raise fail(f"unknown identifier {node.name!r} in {what}"
                           f"{did_you_mean(node.name, list(self.var_types) + list(self.values))}",
                           node.pos)
            if isinstance(node, ast.LabelRef):
                raise fail(f"label \"{node.name}\" cannot be used inside the model file "
                           "(only in properties and --ltl atoms)", node.pos)
        typ = _typed(e, self.var_types, what, fail)
        if want == "bool" and typ != "bool":
            raise fail(f"{what} must be a Boolean expression, but {str(e)!r} is a number", e.pos)
        if want == "number" and typ == "bool":
            raise fail(f"{what} must be a number, but {str(e)!r} is a Boolean", e.pos)
        try:
            return fold(e, self.var_types)
        except EvalError as exc:
            raise fail(f"{exc.message} (in {what})", exc.pos or e.pos) from None


def commands(modules: Sequence[tuple[str, str, ast.Module]], variables: Sequence[Var],
             resolve: Resolver, fail: Fail) -> list[CheckedCommand]:
    """Every command, resolved: a Boolean guard, numeric probabilities (1 when omitted), new
    values of their variables' types (a double assigned to an int is an error)."""
    var_of = {v.name: v for v in variables}
    out: list[CheckedCommand] = []
    for mi, (name, base, mod) in enumerate(modules):
        for cmd in mod.commands:
            desc = describe_command(cmd.action, name, base)
            guard = resolve(cmd.guard, "bool", f"the guard of {desc}")
            ups = []
            for up in cmd.updates:
                prob = resolve(up.prob, "number", f"a probability of {desc}") if up.prob is not None \
                    else ast.Literal(1, up.pos)
                assigns = []
                for a in up.assignments:
                    var = var_of[a.var]
                    value = resolve(a.expr, "bool" if var.is_bool else "number",
                                    f"the new value of {a.var!r} in {desc}")
                    if not var.is_bool and typecheck(value, resolve.var_types) == "double":
                        raise fail(f"the new value of int variable {a.var!r} in {desc} is a double "
                                   f"({str(a.expr)!r}); use floor, ceil or round", a.expr.pos or a.pos)
                    assigns.append((var.index, value, a.pos))
                ups.append(CheckedUpdate(prob, tuple(assigns), up.pos))
            out.append(CheckedCommand(mi, cmd.action, guard, tuple(ups), cmd.pos))
    return out


def rewards(mf: ast.ModelFile, names: Sequence[str], formulas: Mapping[str, ast.Expr],
            resolve: Resolver) -> list[RewardModel]:
    """Each reward structure (named *names*) with Boolean guards and numeric values."""
    out = []
    for rname, rs in zip(names, mf.rewards):
        sitems, aitems = [], []
        for it in rs.items:
            what = f"a reward item of rewards {rname!r}"
            g = resolve(expand(it.guard, formulas), "bool", f"the guard of {what}")
            val = resolve(expand(it.value, formulas), "number", f"the value of {what}")
            if it.is_action:
                aitems.append((it.action, g, val, it.pos))
            else:
                sitems.append((g, val, it.pos))
        out.append(RewardModel(rname, tuple(sitems), tuple(aitems)))
    return out
