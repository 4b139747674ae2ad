"""The types of properties: state formulas that may hold property operators, and the path
formulas inside ``P[...]``.

- :func:`is_propositional` -- a state formula without property operators
- :func:`is_state_formula` -- a formula without temporal operators outside the property
  operators nested in it (an atom of a path formula)
- :func:`type_of` -- the type (``"bool"``, ``"int"``, ``"double"``, ``"range"``) of a
  property or of a state formula inside one
- :func:`check_path` -- every state formula of a path formula is Boolean, step bounds
  are numbers

The expression language's own rules are :func:`ltlmdp.prism.compile.typecheck`; this
module adds the property operators on top of them. A new operator gets its type in
:func:`type_of` (``R=?`` a double, ``R~r`` a Boolean, ``E``/``A`` Booleans) and, if it
is a path operator, its rule in :func:`check_path`.
"""

from __future__ import annotations

from collections.abc import Mapping

from ltlmdp.prism import ast
from ltlmdp.prism.compile import ExprTypeError, typecheck

__all__ = ["is_propositional", "is_state_formula", "path_nodes", "type_of", "check_path", "PROPERTY_NODES",
           "STATE_OPERATORS"]

#: the nodes of property operators (none of them is a plain expression)
PROPERTY_NODES = (ast.ProbOp, ast.RewardOp, ast.RewardPath, ast.LongRunOp, ast.PathQuant,
                  ast.FilterOp, ast.Unsupported, ast.Temporal)

#: the operators that make a state formula of a path formula (a temporal operator inside
#: one of them is not one of the path formula around it)
STATE_OPERATORS = (ast.ProbOp, ast.RewardOp, ast.LongRunOp, ast.PathQuant, ast.FilterOp,
                   ast.Unsupported)


def is_propositional(e: ast.Expr) -> bool:
    """Whether *e* is a state formula without property operators (no P, filter, R, ...,
    no temporal operator): an atom of a path formula."""
    return not any(isinstance(n, PROPERTY_NODES) for n in ast.walk(e))


def is_state_formula(e: ast.Expr) -> bool:
    """Whether *e* is a state formula: no temporal operator outside the property operators
    nested in it (``x=1 & P>0.5 [ F "a" ]`` is one, ``F x=1`` and ``x=1 & (F y=1)`` are
    not). A state formula inside a path formula is one of its atoms."""
    stack = [e]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.Temporal):
            return False
        if not isinstance(node, STATE_OPERATORS):
            stack.extend(ast.children(node))
    return True


def path_nodes(e: ast.Expr):
    """The nodes of the path formula *e*, parents first, without those inside the state
    operators nested in it (which are themselves yielded)."""
    stack = [e]
    while stack:
        node = stack.pop()
        yield node
        if not isinstance(node, STATE_OPERATORS):
            stack.extend(reversed(ast.children(node)))


def type_of(e: ast.Expr, var_types: Mapping[str, str], fail) -> str:
    """The type of a state expression that may hold property operators."""
    if isinstance(e, ast.ProbOp):
        if e.bound is not None and type_of(e.bound, var_types, fail) == "bool":
            raise fail(f"the probability bound of P{e.query} must be a number, but "
                       f"{str(e.bound)!r} is a Boolean", e.bound.pos or e.pos)
        check_path(e.path, var_types, fail)
        return "double" if e.bound is None else "bool"
    if isinstance(e, ast.RewardOp):
        word = f"{e.op}{e.query}" if e.bound is None else f"{e.op}{e.query}{e.bound}"
        if e.bound is not None and type_of(e.bound, var_types, fail) == "bool":
            raise fail(f"the reward bound of {word} must be a number, but {str(e.bound)!r} is a "
                       "Boolean", e.bound.pos or e.pos)
        if e.reward is not None and not isinstance(e.reward, ast.LabelRef) and type_of(
                e.reward, var_types, fail) == "bool":
            raise fail(f"the reward structure of {e.op}{{{e.reward}}} must be a name in quotes or "
                       "an index, not a Boolean", e.reward.pos or e.pos)
        _check_reward_path(e.path, var_types, fail)
        return "double" if e.bound is None else "bool"
    if isinstance(e, ast.LongRunOp):
        if e.bound is not None and type_of(e.bound, var_types, fail) == "bool":
            raise fail(f"the probability bound of {e.op}{e.query} must be a number, but "
                       f"{str(e.bound)!r} is a Boolean", e.bound.pos or e.pos)
        if type_of(e.operand, var_types, fail) != "bool":
            raise fail(f"{str(e.operand)!r} in {e.op}[...] must be a Boolean state formula, but it "
                       "is a number", e.operand.pos or e.pos)
        return "double" if e.bound is None else "bool"
    if isinstance(e, ast.Unsupported):
        return e.type
    if isinstance(e, ast.PathQuant):
        check_path(e.path, var_types, fail)
        return "bool"
    if isinstance(e, ast.FilterOp):
        inner = type_of(e.operand, var_types, fail)
        if e.states is not None and type_of(e.states, var_types, fail) != "bool":
            raise fail(f"the states of filter({e.op}, ...) must be a Boolean expression",
                       e.states.pos or e.pos)
        op = e.op
        if op in ("forall", "exists", "count"):
            if inner != "bool":
                raise fail(f"filter({op}, ...) needs a Boolean property, but "
                           f"{str(e.operand)!r} is a number", e.pos)
            return "int" if op == "count" else "bool"
        if op in ("min", "max", "sum", "avg", "range", "argmin", "argmax"):
            if inner == "bool":
                raise fail(f"filter({op}, ...) needs a numerical property, but "
                           f"{str(e.operand)!r} is Boolean", e.pos)
            return {"avg": "double", "range": "range", "argmin": "bool", "argmax": "bool"}.get(
                op, inner)
        return inner
    if isinstance(e, ast.Temporal):
        raise fail("a temporal operator outside P[...] (a path formula needs P=?, Pmax=?, "
                   "P>=p ... around it)", e.pos)
    kids = ast.children(e)
    if not kids or is_propositional(e):
        try:
            return typecheck(_labels_as_bools(e), {**var_types, **_LABEL_TYPES})
        except ExprTypeError as exc:
            raise fail(exc.message, exc.pos or e.pos) from None
    # replace the property operators below e by typed placeholders
    holders: dict[str, str] = {}

    def leaf_types(node: ast.Expr) -> ast.Expr:
        if isinstance(node, PROPERTY_NODES):
            t = type_of(node, var_types, fail)
            if t == "range":
                raise fail("a range of values (filter(range, ...)) cannot be used in an "
                           "expression", node.pos)
            name = f"\x00{len(holders)}"
            holders[name] = t
            return ast.Ident(name, node.pos)
        kids = ast.children(node)
        if not kids:
            return node
        return ast.rebuild(node, tuple(leaf_types(k) for k in kids))

    placeheld = leaf_types(e)
    try:
        return typecheck(_labels_as_bools(placeheld), {**var_types, **holders, **_LABEL_TYPES})
    except ExprTypeError as exc:
        raise fail(exc.message, exc.pos or e.pos) from None


def _check_reward_path(e: ast.RewardPath, var_types: Mapping[str, str], fail) -> None:
    """The target of ``F`` is a Boolean state formula; steps and discounts are numbers."""
    if e.op == "F":
        check_path(e.target, var_types, fail)   # (a temporal target is refused later)
    for x, what in ((e.steps, "step bound"), (e.discount, "discount factor")):
        if x is not None and type_of(x, var_types, fail) == "bool":
            raise fail(f"the {what} {str(x)!r} of {e.op} must be a number", x.pos or e.pos)


def check_path(e: ast.Expr, var_types: Mapping[str, str], fail) -> None:
    """Every state formula of the path formula *e* is Boolean; step and reward bounds are
    numbers."""
    if isinstance(e, ast.Temporal):
        for x in e.operands:
            check_path(x, var_types, fail)
        if e.bound is not None:
            what = "reward bound" if e.bound.rewarded else "step bound"
            for x in (e.bound.low, e.bound.high):
                if x is not None and type_of(x, var_types, fail) == "bool":
                    raise fail(f"the {what} {str(x)!r} of {e.op} must be a number", x.pos or e.pos)
        return
    if isinstance(e, (ast.Unary, ast.Binary)) and not is_propositional(e) and (
            (isinstance(e, ast.Unary) and e.op == "!") or (isinstance(e, ast.Binary) and e.op in (
                "&", "|", "=>", "<=>"))):
        for x in ast.children(e):
            check_path(x, var_types, fail)
        return
    if type_of(e, var_types, fail) != "bool":
        if isinstance(e, (ast.ProbOp, ast.RewardOp, ast.LongRunOp)):
            word = "P" if isinstance(e, ast.ProbOp) else e.op
            raise fail(f"{str(e)!r} inside a path formula asks for a value, but a path formula "
                       f"needs a truth value: give the nested {word} operator a bound (as in "
                       f"{word}>=0.5 [ ... ]) or compare it ({word}=? [ ... ] > 0.5)", e.pos)
        raise fail(f"{str(e)!r} in a path formula must be a Boolean state formula, but it is a "
                   "number", e.pos)


_LABEL_TYPES = {"\x01label": "bool"}


def _labels_as_bools(e: ast.Expr) -> ast.Expr:
    return ast.substitute(e, lambda n: ast.Ident("\x01label", n.pos)
                          if isinstance(n, ast.LabelRef) else None)
