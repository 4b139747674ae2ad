"""Path formulas as LTL: the path formula of a ``P[...]`` lands in the same LTL AST as
``--ltl`` (:mod:`ltlmdp.logic.ast`).

- :func:`path_to_ltl` -- a resolved path formula to an LTL formula (its atoms are the
  maximal state subformulas; step bounds expanded into nested ``X``)
- :data:`EXPANSION_LIMIT` -- how deep that expansion may nest

A new temporal operator that LTL can express gets its translation in :func:`path_to_ltl`;
one it cannot (a reward-bounded ``F``) is checked by the checker on the path formula
itself.
"""

from __future__ import annotations

from ltlmdp.prism import ast
from ltlmdp.errors import PropertyError
from ltlmdp.prism.props.resolve import bound_interval
from ltlmdp.prism.props.typecheck import is_state_formula

__all__ = ["path_to_ltl", "EXPANSION_LIMIT"]

#: a step-bounded operator inside a larger path formula is expanded into nested X
#: operators; the expanded formula may be nested at most this deep (the LTL translator's
#: limit: about 50 steps of F or G, 33 of U, in all); a lone step-bounded operator is
#: checked by value iteration, for any bound
EXPANSION_LIMIT = 100


def path_to_ltl(path: ast.Expr, atom_name=str, *, limit: int = EXPANSION_LIMIT):
    """The LTL formula (:mod:`ltlmdp.logic.ast`) of a prepared path formula.

    Atoms are the maximal state subformulas (nested ``P``, ``E``, ... included), named
    ``atom_name(expr)``
    (``true``/``false`` become the constants). A step-bounded operator becomes nested
    ``X``: ``a U[0,k] b`` is ``b | (a & X(a U[0,k-1] b))``, ``a U[l,u] b`` with ``l > 0``
    is ``a & X(a U[l-1,u-1] b)``; ``F``, ``G``, ``W`` and ``R`` through ``U`` as PRISM
    defines them (``true & X f`` written ``X f``). Raises :class:`PropertyError` when the
    expansion is nested more than *limit* levels deep.
    """
    from ltlmdp.logic import ast as L

    depth = [0]

    def conv(e: ast.Expr):
        if is_state_formula(e):
            if isinstance(e, ast.Literal) and isinstance(e.value, bool):
                return L.TRUE if e.value else L.FALSE
            return L.Atom(atom_name(e))
        if isinstance(e, ast.Unary):
            return L.Not(conv(e.operand))
        if isinstance(e, ast.Binary):
            a, b = conv(e.left), conv(e.right)
            return {"&": L.And, "|": L.Or, "=>": L.Implies, "<=>": L.Equiv}[e.op](a, b)
        assert isinstance(e, ast.Temporal)
        ops = [conv(x) for x in e.operands]
        iv = bound_interval(e)
        if iv is None:
            if e.op == "X":
                return L.X(ops[0])
            if e.op == "F":
                return L.F(ops[0])
            if e.op == "G":
                return L.G(ops[0])
            return {"U": L.U, "W": L.W, "R": L.R}[e.op](ops[0], ops[1])
        lo, hi = iv
        if e.op == "F":
            return until(L.TRUE, ops[0], lo, hi)
        if e.op == "G":
            return L.Not(until(L.TRUE, L.Not(ops[0]), lo, hi))
        a, b = ops
        if e.op == "U":
            return until(a, b, lo, hi)
        if e.op == "R":    # a R b = !(!a U !b)
            return L.Not(until(L.Not(a), L.Not(b), lo, hi))
        # a W b = !((a & !b) U (!a & !b))
        return L.Not(until(L.And(a, L.Not(b)), L.And(L.Not(a), L.Not(b)), lo, hi))

    def too_deep(levels: int):
        return PropertyError(f"a step-bounded operator inside a larger path formula expands to a "
                             f"formula nested {levels} levels deep, more than the {limit} supported "
                             "(about 50 steps of F or G, 33 of U; a lone step-bounded operator, "
                             "e.g. P=? [ a U<=k b ], has no limit)")

    def until(a, b, lo: int, hi: int | None):
        steps = hi if hi is not None else lo
        depth[0] += steps
        if steps > limit:        # each step nests at least one level
            raise too_deep(steps)
        if depth[0] > 10 * limit:   # several side by side: a bound on the formula's size
            raise PropertyError(f"the step-bounded operators inside the path formula expand to "
                                f"{depth[0]} X operators, more than the {10 * limit} supported "
                                "(a lone step-bounded operator, e.g. P=? [ a U<=k b ], has no "
                                "limit)")

        def step(f):
            return L.X(f) if a == L.TRUE else L.And(a, L.X(f))

        out = L.U(a, b) if hi is None else b
        if hi is not None:
            for _ in range(hi - lo):
                out = L.Or(b, step(out))
        for _ in range(lo):
            out = step(out)
        return out

    out = conv(path)
    if depth[0] and out.depth() > limit:
        raise too_deep(out.depth())
    return out
