"""Resolution: a parsed property and a model to a :class:`Resolved` property, ready to check.

- :func:`resolve` -- every property of a file, against a built model: names resolved
  (:mod:`.scope`), types checked (:mod:`.typecheck`), constants folded, step and
  probability bounds evaluated, PRISM's default filter made explicit
- :class:`Resolved` -- the result
- :func:`bound_interval` -- ``(low, high)`` of a resolved step-bounded operator

A new operator is prepared here (its bounds evaluated and checked as :func:`_prepare`
does for ``P``'s, ``R``'s and ``S``'s), named for output in :func:`_kind`, and, if the
checker cannot evaluate it yet where it stands (a filter nested inside a path formula,
say), refused in :func:`_prepare_path` as not supported. A state operator nested in a
path formula (``P``, ``R``, ``S``, ``E``, ``A``, alone or inside an expression) is
prepared as any state formula. Reward structures are named
by :meth:`~ltlmdp.prism.props.scope.Scope.reward_structure`: a prepared ``R`` operator
or reward bound holds the structure's name as a :class:`~ltlmdp.prism.ast.LabelRef`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ltlmdp.prism import ast
from ltlmdp.prism.compile import EvalError, fold
from ltlmdp.errors import PropertyError
from ltlmdp.prism.props.parse import FILTER_OPS, Property, PropertyFile
from ltlmdp.prism.props.scope import Scope
from ltlmdp.prism.props.typecheck import is_propositional, is_state_formula, path_nodes, type_of

__all__ = ["Resolved", "resolve", "bound_interval"]


@dataclass(frozen=True)
class Resolved:
    """A property ready to check.

    ``expr`` refers only to the model's variables (:class:`~ltlmdp.prism.ast.Ident`)
    and labels (:class:`~ltlmdp.prism.ast.LabelRef`, ``"init"`` included); constants
    are folded, formulas and the file's labels expanded, step bounds are int literals,
    and the outermost node is a :class:`~ltlmdp.prism.ast.FilterOp` (PRISM's default
    filter made explicit when the property has none). ``type`` is ``"bool"``,
    ``"int"``, ``"double"`` or ``"range"`` (an interval of values); ``kind`` names the
    property for output (``"Pmax"``, ``"P>=0.5"``, ``"filter(avg)"``, ...); ``error``
    is set when it cannot be checked (``not_supported``: a construct not implemented).
    """

    name: str | None
    text: str
    kind: str
    expr: ast.Expr | None
    type: str
    error: str | None = None
    not_supported: bool = False
    pos: ast.Pos | None = None
    default_filter: bool = False


def _single_valued(e: ast.Expr) -> bool:
    if isinstance(e, ast.FilterOp):
        return FILTER_OPS[e.op]
    if isinstance(e, ast.Literal):
        return True
    if isinstance(e, (ast.Ident, ast.LabelRef, ast.ProbOp, ast.RewardOp, ast.LongRunOp,
                      ast.PathQuant, ast.Unsupported, ast.Temporal)):
        return False
    kids = ast.children(e)
    return bool(kids) and all(_single_valued(k) for k in kids)


def _kind(e: ast.Expr) -> str:
    if isinstance(e, ast.FilterOp) and e.invisible:
        return _kind(e.operand)
    if isinstance(e, ast.ProbOp):
        if e.query == "=?":
            return "P"
        if e.query in ("min=?", "max=?"):
            return "Pmin" if e.query == "min=?" else "Pmax"
        return f"P{e.query}{str(e.bound).replace(' ', '')}"
    if isinstance(e, (ast.RewardOp, ast.LongRunOp)):
        if e.query in ("=?", "min=?", "max=?"):
            return e.op + e.query[:-2]
        return f"{e.op}{e.query}{str(e.bound).replace(' ', '')}"
    if isinstance(e, ast.FilterOp):
        return f"filter({e.op})"
    if isinstance(e, ast.PathQuant):
        return e.op
    if isinstance(e, ast.Unsupported):
        return e.what
    return "expression"


def resolve(pfile: PropertyFile, model, constants: Mapping[str, Any] | None = None
            ) -> list[Resolved]:
    """The properties of *pfile* resolved against *model* (see :class:`Resolved`).

    *constants* gives values of the file's undefined constants (``--const``).

    Raises
    ------
    PrismError
        For an error in the file as a whole: an undefined or ill-typed constant, an
        unknown identifier or label, a type error. Problems of one property that PRISM
        meets when it checks it (a step bound that is negative or not an integer, a
        construct not supported) are that property's ``error`` instead.
    """
    scope = Scope.of_model(model, pfile, dict(constants or {}))
    out = []
    for p in pfile.properties:
        out.append(_resolve_one(p, scope, model))
    return out


def _resolve_one(p: Property, scope: Scope, model) -> Resolved:
    e = scope.expand(p.expr)
    typ = type_of(e, scope.var_types, scope.fail)
    kind = _kind(e)
    default = False
    if isinstance(e, ast.FilterOp) and not FILTER_OPS[e.op]:
        pass        # print, printall, argmin, argmax: their states and values are the result
    elif not _single_valued(e):
        init = ast.LabelRef("init", p.pos)
        if typ == "bool":
            e = ast.FilterOp("forall", e, init, True, p.pos)
        elif len(model.initial_states) == 1:
            e = ast.FilterOp("state", e, init, True, p.pos)
        else:
            e = ast.FilterOp("range", e, init, True, p.pos)
            typ = "range"
        default = True
    elif not isinstance(e, ast.FilterOp):
        e = ast.FilterOp("first", e, ast.LabelRef("init", p.pos), True, p.pos)
        default = True
    try:
        e = _prepare(e, scope)
    except PropertyError as exc:
        return Resolved(p.name, p.text, kind, None, typ, exc.message, exc.not_supported, p.pos,
                        default)
    unsupported = next((n for n in ast.walk(e) if isinstance(n, ast.Unsupported)), None)
    if unsupported is not None:
        return Resolved(p.name, p.text, kind, None, typ, f"not supported: {unsupported.what}",
                        True, p.pos, default)
    if typ == "range" and not default:
        typ = "range"
    return Resolved(p.name, p.text, kind, e, typ, None, False, p.pos, default)


def _prepare(e: ast.Expr, scope: Scope) -> ast.Expr:
    """Fold the propositional parts, evaluate step bounds and probability bounds, and
    check what PRISM checks when it model-checks (raising :class:`PropertyError`)."""
    if isinstance(e, ast.ProbOp):
        bound = None
        if e.bound is not None:
            try:
                b = fold(e.bound)
            except EvalError as exc:
                raise PropertyError(exc.message) from None
            if not isinstance(b, ast.Literal):
                raise PropertyError(f"the probability bound {str(e.bound)!r} must be a constant")
            v = float(b.value)
            if not 0.0 <= v <= 1.0:
                raise PropertyError(f"the probability bound {v!r} of P{e.query} is not in [0, 1]")
            bound = ast.Literal(v, e.bound.pos)
        path = _prepare_path(e.path, scope)
        _reward_bounds_alone(path)
        return ast.ProbOp(e.query, bound, path, e.pos)
    if isinstance(e, ast.RewardOp):
        where = _kind(e)
        bound = None if e.bound is None else ast.Literal(_number(e.bound, f"the reward bound of "
                                                                           f"{where}"), e.bound.pos)
        ref = None if e.op == "T" else ast.LabelRef(scope.reward_structure(e.reward, where),
                                                    getattr(e.reward, "pos", None) or e.pos)
        return ast.RewardOp(e.query, bound, _prepare_reward_path(e.path, scope, where), ref,
                            e.op, e.pos)
    if isinstance(e, ast.LongRunOp):
        bound = None
        if e.bound is not None:
            v = _number(e.bound, f"the probability bound of {_kind(e)}")
            if not 0.0 <= v <= 1.0:
                raise PropertyError(f"the probability bound {v!r} of {e.op}{e.query} is not in "
                                    "[0, 1]")
            bound = ast.Literal(v, e.bound.pos)
        return ast.LongRunOp(e.query, bound, _prepare(e.operand, scope), e.op, e.pos)
    if isinstance(e, ast.PathQuant):
        for n in path_nodes(e.path):
            if isinstance(n, ast.Temporal) and n.bound is not None and n.op != "X":
                # as PRISM: neither its CTL nor its LTL checker takes bounded operators
                raise PropertyError(f"not supported: the bounded operator {n.op}{n.bound} inside "
                                    f"{e.op} [ ... ] (PRISM does not support it either)",
                                    not_supported=True)
        return ast.PathQuant(e.op, _prepare_path(e.path, scope), e.pos)
    if isinstance(e, ast.Temporal):
        raise PropertyError("a temporal operator outside P[...]")
    if is_propositional(e):
        try:
            return fold(e, scope.var_types)
        except EvalError as exc:
            raise PropertyError(exc.message) from None
    kids = ast.children(e)
    if not kids:
        return e
    return ast.rebuild(e, tuple(_prepare(k, scope) for k in kids))


def _number(e: ast.Expr, what: str) -> float:
    """The value of the constant expression *e* (a bound, a discount factor) as a float."""
    try:
        v = fold(e)
    except EvalError as exc:
        raise PropertyError(exc.message) from None
    if not isinstance(v, ast.Literal) or isinstance(v.value, bool):
        raise PropertyError(f"{what} ({str(e)!r}) must be a constant number")
    return float(v.value)


def _prepare_reward_path(p: ast.RewardPath, scope: Scope, where: str) -> ast.RewardPath:
    """The reward formula of an ``R`` or ``T`` operator with its target prepared (a state
    formula, which may hold operators of its own), its step bound an int literal and
    its discount factor a float literal in (0, 1)."""
    if p.op == "F":
        if not is_state_formula(p.target):
            raise PropertyError(f"{where} [ F ... ] of a path formula (co-safe LTL rewards): only "
                                "F of a state formula is supported", not_supported=True)
        return ast.RewardPath("F", target=_prepare(p.target, scope), pos=p.pos)
    steps = None
    if p.steps is not None:
        text = f"{where} [ {p.op}{'<=' if p.op == 'C' else '='}{p.steps} ]"
        k = _bound_int(p.steps, text)
        if k < 0:
            raise PropertyError(f"the step bound of {text} is negative")
        steps = ast.Literal(k, p.steps.pos)
    discount = None
    if p.discount is not None:
        g = _number(p.discount, f"the discount factor of {where}")
        if not 0.0 < g < 1.0:
            raise PropertyError(f"the discount factor {g!r} of {where} is not in the open "
                                "interval (0, 1)")
        discount = ast.Literal(g, p.discount.pos)
    return ast.RewardPath(p.op, None, steps, discount, p.pos)


def _reward_bounds_alone(path: ast.Expr) -> None:
    """A reward-bounded ``F`` or ``U`` may be the whole path formula (or its negation),
    nothing else (Storm's scope): refused as not supported elsewhere."""
    top = path
    while isinstance(top, ast.Unary) and top.op == "!":
        top = top.operand
    for n in path_nodes(path):
        if isinstance(n, ast.Temporal) and n.bound is not None and n.bound.rewarded:
            if n.op not in ("F", "U"):
                raise PropertyError(f"a reward bound on {n.op} (only F and U take one)",
                                    not_supported=True)
            if n is not top or not all(is_propositional(x) for x in n.operands):
                raise PropertyError("a reward-bounded operator inside a larger path formula",
                                    not_supported=True)


def _bound_int(e: ast.Expr, what: str) -> int:
    try:
        v = fold(e)
    except EvalError as exc:
        raise PropertyError(exc.message) from None
    if not isinstance(v, ast.Literal) or isinstance(v.value, bool):
        raise PropertyError(f"the step bound {what} must be a constant number")
    x = v.value
    if isinstance(x, float):
        if not x.is_integer():
            raise PropertyError(f"the step bound {what} = {x!r} is not an integer (discrete-time "
                                "models take integer bounds)")
        x = int(x)
    return x


def _prepare_path(e: ast.Expr, scope: Scope) -> ast.Expr:
    """A path formula with its bounds as int literals, ``[low,high]`` or ``>=low``, its
    atoms folded."""
    if isinstance(e, ast.Temporal):
        operands = tuple(_prepare_path(x, scope) for x in e.operands)
        b = e.bound
        if b is None:
            return ast.Temporal(e.op, operands, None, e.pos)
        if b.rewarded:
            where = f"{e.op}{b}"
            name = scope.reward_structure(b.reward, where)
            value = _number(b.low, f"the reward bound of {where}")
            return ast.Temporal(e.op, operands, ast.TimeBound(
                b.op, ast.Literal(value, b.low.pos), None, b.pos,
                ast.LabelRef(name, getattr(b.reward, "pos", None) or b.pos), True), e.pos)
        if e.op == "X":
            raise PropertyError("X takes no step bound (a bound on X is not defined for "
                                "discrete-time models)")
        text = f"{e.op}{b}"
        if b.op == "[]":
            lo, hi = _bound_int(b.low, text), _bound_int(b.high, text)  # type: ignore[arg-type]
        else:
            k = _bound_int(b.low, text)
            lo, hi = {"<=": (0, k), "<": (0, k - 1), ">=": (k, None), ">": (k + 1, None),
                      "=": (k, k)}[b.op]
        if lo < 0 or (hi is not None and hi < 0):
            raise PropertyError(f"the step bound of {text} is negative")
        if hi is not None and hi < lo:
            raise PropertyError(f"the step bound of {text} is an empty interval [{lo},{hi}]")
        nb = ast.TimeBound(">=", ast.Literal(lo), None, b.pos) if hi is None else \
            ast.TimeBound("[]", ast.Literal(lo), ast.Literal(hi), b.pos)
        return ast.Temporal(e.op, operands, nb, e.pos)
    if is_propositional(e):
        try:
            return fold(e, scope.var_types)
        except EvalError as exc:
            raise PropertyError(exc.message) from None
    if isinstance(e, (ast.FilterOp, ast.Unsupported)):
        what = e.what if isinstance(e, ast.Unsupported) else "a filter"
        raise PropertyError(f"{what} inside a path formula", not_supported=True)
    if is_state_formula(e):
        # P, R, S, E, A nested (alone or in an expression): a state formula, checked at every
        # state before the path formula around it and turned into a label there
        return _prepare(e, scope)
    if isinstance(e, ast.Unary) and e.op == "!" or isinstance(e, ast.Binary) and e.op in (
            "&", "|", "=>", "<=>"):
        return ast.rebuild(e, tuple(_prepare_path(k, scope) for k in ast.children(e)))
    raise PropertyError(f"{str(e)!r} combines path formulas with an operator other than "
                        "!, &, |, => or <=>", not_supported=True)


def bound_interval(t: ast.Temporal) -> tuple[int, int | None] | None:
    """``(low, high)`` of a prepared step-bounded operator (high None: no upper bound;
    None for no step bound, and for a reward bound)."""
    b = t.bound
    if b is None or b.rewarded:
        return None
    lo = int(b.low.value)  # type: ignore[attr-defined]
    return lo, (None if b.high is None else int(b.high.value))  # type: ignore[attr-defined]
