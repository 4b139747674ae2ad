"""PRISM expressions compiled once into numpy code over arrays of states.

:func:`compile_expr` turns a type-checked expression into a Python function
``f(v)`` where ``v[i]`` is the column of variable ``i`` over a batch of states
(int64 for integer variables, bool for Boolean ones); the result is an array
over the batch, or a scalar when the expression is constant. The same code,
called with no variables, folds constants (:func:`evaluate_constant`), so
constant folding and state evaluation share one semantics:

- ints are PRISM's (Java's): 32-bit. ``+``, ``-``, ``*``, unary minus, ``^``/``pow`` and
  ``floor``/``ceil``/``round`` of a double whose result leaves
  ``[-2147483648, 2147483647]`` are an error naming the expression (an integer
  overflow), never a wrapped value; an integer literal outside that range is a syntax
  error. Values are held in int64, where the product of two ints is exact, and an
  operation is checked only where the ranges of its operands (the variables' declared
  ranges, when the caller gives them) do not rule an overflow out
- ``/`` is real division; ``x/0`` is infinite, ``0/0`` NaN (as in Java and PRISM)
- ``^`` and ``pow`` of two ints are ints (a negative exponent is an error), else doubles
- ``mod(i, n)`` is in ``0..n-1`` (``mod(-7, 3) = 2``); ``n <= 0`` is an error
- ``floor``, ``ceil`` and ``round`` give ints; ``round`` breaks ties upwards
  (``round(-1.5) = -1``); a non-finite argument is an error
- ``log(x, b)`` is ``ln x / ln b``; ``min``/``max`` of ints are ints

An error (an overflow, a negative exponent, ``mod`` by a non-positive number,
``floor`` of infinity) is raised only for the states where the operation is
evaluated: the branches of ``?:`` and the right operands of ``&``, ``|`` and ``=>``
that hold such an operation are evaluated lazily, on the states that need them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlmdp.prism import ast

__all__ = ["EvalError", "ExprTypeError", "Compiled", "compile_expr", "evaluate_constant", "fold",
           "typecheck"]


class EvalError(Exception):
    """An expression that cannot be evaluated at some state (``index`` in the batch)."""

    def __init__(self, message: str, pos: ast.Pos | None, index: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.pos = pos
        self.index = index


class ExprTypeError(Exception):
    """An ill-typed expression (``pos`` is the offending node's position)."""

    def __init__(self, message: str, pos: ast.Pos | None) -> None:
        super().__init__(message)
        self.message = message
        self.pos = pos


def typecheck(e: ast.Expr, var_types: Mapping[str, str]) -> str:
    """The type (``"int"``, ``"double"`` or ``"bool"``) of *e*; :class:`ExprTypeError` if ill-typed.

    *var_types* gives the type of every identifier that may occur (``"int"`` or
    ``"bool"`` for variables; constants are literals by now).
    """
    def need(sub: ast.Expr, kinds: tuple[str, ...], what: str) -> str:
        t = typecheck(sub, var_types)
        if t not in kinds:
            want = "a Boolean" if kinds == ("bool",) else "an integer" if kinds == ("int",) else "a number"
            raise ExprTypeError(f"{what} must be {want}, but {str(sub)!r} is "
                                f"{'a Boolean' if t == 'bool' else 'a double' if t == 'double' else 'an integer'}",
                                sub.pos or e.pos)
        return t

    num = ("int", "double")
    if isinstance(e, ast.Literal):
        return e.type
    if isinstance(e, ast.Ident):
        try:
            return var_types[e.name]
        except KeyError:
            raise ExprTypeError(f"unknown identifier {e.name!r}", e.pos) from None
    if isinstance(e, ast.LabelRef):
        raise ExprTypeError(f"label reference \"{e.name}\" is not allowed here", e.pos)
    if isinstance(e, ast.Unary):
        if e.op == "-":
            return need(e.operand, num, "the operand of unary minus")
        need(e.operand, ("bool",), "the operand of '!'")
        return "bool"
    if isinstance(e, ast.Binary):
        op = e.op
        if op in ("&", "|", "=>", "<=>"):
            need(e.left, ("bool",), f"the left operand of {op!r}")
            need(e.right, ("bool",), f"the right operand of {op!r}")
            return "bool"
        if op in ("=", "!="):
            ta = typecheck(e.left, var_types)
            tb = typecheck(e.right, var_types)
            if (ta == "bool") != (tb == "bool"):
                raise ExprTypeError(f"{op!r} compares {str(e.left)!r} ({ta}) with {str(e.right)!r} "
                                    f"({tb}) (expected two numbers or two Booleans)", e.pos)
            return "bool"
        ta = need(e.left, num, f"the left operand of {op!r}")
        tb = need(e.right, num, f"the right operand of {op!r}")
        if op in ("<", "<=", ">", ">="):
            return "bool"
        if op == "/":
            return "double"
        return _numeric_type(ta, tb)
    if isinstance(e, ast.Ite):
        need(e.cond, ("bool",), "the condition of '?:'")
        ta = typecheck(e.then, var_types)
        tb = typecheck(e.other, var_types)
        if (ta == "bool") != (tb == "bool"):
            raise ExprTypeError(f"the branches of '?:' have types {ta} and {tb} (expected "
                                "two numbers or two Booleans)", e.pos)
        return "bool" if ta == "bool" else _numeric_type(ta, tb)
    if isinstance(e, ast.Call):
        name = e.name
        if name == "mod":
            for a in e.args:
                need(a, ("int",), "each argument of mod")
            return "int"
        types = [need(a, num, f"each argument of {name}") for a in e.args]
        if name in ("floor", "ceil", "round"):
            return "int"
        if name == "log":
            return "double"
        return _numeric_type(*types)
    raise ExprTypeError(f"not an expression: {e!r}", None)


def _bad(mask: Any) -> int | None:
    """Index of the first true entry of *mask* (array or scalar), or None."""
    if isinstance(mask, np.ndarray):
        hits = np.flatnonzero(mask)
        return int(hits[0]) if len(hits) else None
    return 0 if mask else None


def _first(x: Any, i: int) -> Any:
    return x[i] if isinstance(x, np.ndarray) else x


@dataclass(frozen=True)
class _Op:
    """A checked operation: where it is, its text, whether it reads variables, and which
    ends of the int range its values may pass (both when not known)."""

    pos: ast.Pos | None
    text: str
    varies: bool
    low: bool = True
    high: bool = True


def _overflow(op: _Op, shown: Callable[[], str], index: int) -> EvalError:
    at = f" = {shown()}" if op.varies else ""
    return EvalError(f"integer overflow: {op.text}{at} is outside {ast.INT_RANGE}", op.pos, index)


def _int(r: Any, op: _Op, shown: Callable[[int], str]) -> Any:
    """*r* (exact, in int64 or a Python int) if it is an int; else the overflow error at the
    first state where it is not."""
    if isinstance(r, np.ndarray):
        if not r.size or ((not op.low or r.min() >= ast.INT_MIN)
                          and (not op.high or r.max() <= ast.INT_MAX)):
            return r
        i = int(np.flatnonzero((r < ast.INT_MIN) | (r > ast.INT_MAX))[0])
        raise _overflow(op, lambda: shown(i), i)
    if ast.INT_MIN <= r <= ast.INT_MAX:
        return r
    raise _overflow(op, lambda: shown(0), 0)


def _ichk(r: Any, op: _Op) -> Any:
    """The exact result *r* of ``+``, ``-``, ``*`` or unary minus, checked. (The operation
    itself stays in the generated code, where numpy reuses its temporaries.)"""
    return _int(r, op, lambda i: str(int(_first(r, i))))


def _upow(a: Any, b: Any) -> Any:
    """An int power that cannot overflow (nor have a negative exponent)."""
    return np.power(np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64))[()]


def _ipow(a: Any, b: Any, op: _Op) -> Any:
    i = _bad(np.less(b, 0))
    if i is not None:
        raise EvalError(f"integer power with negative exponent {int(_first(b, i))} "
                        "(write a double base, e.g. 2.0^-1, for a real power)", op.pos, i)
    a64, b64 = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    with np.errstate(all="ignore"):
        est = np.power(np.abs(a64).astype(np.float64), b64.astype(np.float64))
    # far beyond the range whatever the rounding of est: an overflow (and no int64 power)
    i = _bad(est > 2.0 ** 32)
    if i is not None:
        raise _overflow(op, lambda: f"{_first(a, i)} ^ {_first(b, i)}", i)
    out = np.power(a64, b64)[()]    # exact: |result| <= 2^32 (1 + 1e-15)
    return _int(out, op, lambda i: f"{_first(a, i)} ^ {_first(b, i)}")


def _fpow(a: Any, b: Any) -> Any:
    return np.power(np.asarray(a, dtype=np.float64), b)[()]


def _mod(a: Any, b: Any, pos: ast.Pos | None) -> Any:
    i = _bad(np.less_equal(b, 0))
    if i is not None:
        raise EvalError(f"mod(i, n) with n = {int(_first(b, i))} (expected n > 0)", pos, i)
    return np.mod(a, b)[()] if isinstance(a, np.ndarray) or isinstance(b, np.ndarray) else int(a) % int(b)


def _toint(x: Any, what: str, op: _Op) -> Any:
    i = _bad(~np.isfinite(x))
    if i is not None:
        raise EvalError(f"{what} of {float(_first(x, i))!r} (expected a finite number)", op.pos, i)
    i = _bad((x < ast.INT_MIN) | (x > ast.INT_MAX))
    if i is not None:
        raise _overflow(op, lambda: f"{what}({float(_first(x, i))!r})", i)
    return np.asarray(x).astype(np.int64)[()]


def _subset(v: Sequence[Any], idx: np.ndarray, uses: Sequence[int]) -> list[Any]:
    out: list[Any] = [None] * len(v)
    for i in uses:
        out[i] = v[i][idx]
    return out


def _on_subset(f, v, idx: np.ndarray, uses) -> Any:
    """``f`` on the states *idx* of the batch; an error names its state in the batch."""
    try:
        return f(_subset(v, idx, uses))
    except EvalError as exc:
        if exc.index is not None:
            exc.index = int(idx[exc.index])
        raise


def _lazy(v, mask, f, uses, dtype, fill):
    """``f`` on the states where *mask* holds, *fill* elsewhere (a mask over the batch)."""
    mask = np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(mask)
    out = np.full(mask.shape, fill, dtype=dtype)
    if len(idx):
        out[idx] = _on_subset(f, v, idx, uses)
    return out


def _lazy_ite(v, cond, fa, fb, uses, dtype):
    cond = np.asarray(cond, dtype=bool)
    if cond.ndim == 0:
        return fa(v) if cond else fb(v)
    out = np.empty(cond.shape, dtype=dtype)
    for f, idx in ((fa, np.flatnonzero(cond)), (fb, np.flatnonzero(~cond))):
        if len(idx):
            out[idx] = _on_subset(f, v, idx, uses)
    return out


_NAMESPACE: dict[str, Any] = {
    "np": np, "_ipow": _ipow, "_upow": _upow, "_fpow": _fpow, "_mod": _mod, "_toint": _toint,
    "_ichk": _ichk, "_lazy": _lazy,
    "_lazy_ite": _lazy_ite, "_inf": float("inf"), "_nan": float("nan"),
}

_DTYPE = {"int": "np.int64", "double": "np.float64", "bool": "np.bool_"}


@dataclass(frozen=True)
class Compiled:
    """A compiled expression: ``fn(v)``, its type, the variables it reads, its code."""

    fn: Callable[[Sequence[Any]], Any]
    type: str
    uses: tuple[int, ...]
    code: str
    constant: bool

    def __call__(self, v: Sequence[Any]) -> Any:
        return self.fn(v)


def _numeric_type(*types: str) -> str:
    return "int" if all(t == "int" for t in types) else "double"


_Interval = tuple[int, int]
_FULL: _Interval = (ast.INT_MIN, ast.INT_MAX)


def _within(iv: _Interval) -> bool:
    return ast.INT_MIN <= iv[0] and iv[1] <= ast.INT_MAX


def _clamp(iv: _Interval) -> _Interval:
    return max(iv[0], ast.INT_MIN), min(iv[1], ast.INT_MAX)


def _pow_bound(base: _Interval, exp: _Interval) -> int | None:
    """The largest ``|a ^ b|`` for *a*, *b* in the intervals (b >= 0), or None if it may
    exceed 2^62."""
    m = max(abs(base[0]), abs(base[1]))
    if m <= 1:
        return 1
    if exp[1] * m.bit_length() > 62:
        return None
    return max(m ** exp[1], 1)


class _Gen:
    """Code generation; ``types`` maps variable index -> "int"/"bool".

    Each int subexpression carries an interval that holds its values (from the literals
    and the variables' ranges); an operation whose interval stays within the int range
    cannot overflow and is left unchecked.
    """

    def __init__(self, var_index: Mapping[str, int], var_types: Sequence[str],
                 ranges: Sequence[_Interval | None] | None) -> None:
        self.var_index = var_index
        self.var_types = var_types
        self.ranges = ranges
        self.consts: dict[str, Any] = {}
        self.subfns: list[Any] = []

    def literal(self, v: Any) -> str:
        if isinstance(v, bool):
            return "True" if v else "False"
        if isinstance(v, int):
            return repr(int(v))
        f = float(v)
        if f != f:
            return "_nan"
        if f in (float("inf"), float("-inf")):
            return "_inf" if f > 0 else "(-_inf)"
        return repr(f)

    def const(self, value: Any) -> str:
        name = f"_p{len(self.consts)}"
        self.consts[name] = value
        return name

    def pos(self, p: ast.Pos | None) -> str:
        return self.const(p)

    def op(self, e: ast.Expr, iv: _Interval | None = None) -> str:
        """The description of the checked operation *e* (values in *iv*, None: not known),
        for its error."""
        low, high = (True, True) if iv is None else (iv[0] < ast.INT_MIN, iv[1] > ast.INT_MAX)
        return self.const(_Op(e.pos, str(e), bool(ast.identifiers(e)), low, high))

    def sub(self, e: ast.Expr) -> tuple[str, str]:
        """A sub-function for a lazily evaluated operand: (function name, type)."""
        code, typ, _, _ = self.gen(e)
        name = f"_f{len(self.subfns)}"
        self.subfns.append((name, code))
        return name, typ

    def uses(self, e: ast.Expr) -> str:
        return repr(tuple(sorted({self.var_index[i.name] for i in ast.identifiers(e)})))

    def gen(self, e: ast.Expr) -> tuple[str, str, bool, _Interval | None]:
        """(code, type, holds an operation that can fail, interval of an int's values)."""
        if isinstance(e, ast.Literal):
            iv = (int(e.value), int(e.value)) if e.type == "int" else None
            return self.literal(e.value), e.type, False, iv
        if isinstance(e, ast.Ident):
            i = self.var_index[e.name]
            typ = self.var_types[i]
            iv = None
            if typ == "int":
                r = self.ranges[i] if self.ranges is not None and i < len(self.ranges) else None
                iv = _FULL if r is None else (int(r[0]), int(r[1]))
            return f"v[{i}]", typ, False, iv
        if isinstance(e, ast.Unary):
            a, t, c, iv = self.gen(e.operand)
            if e.op == "!":
                return f"np.logical_not({a})", "bool", c, None
            if t != "int":
                return f"(-{a})", t, c, None
            out = (-iv[1], -iv[0])  # type: ignore[index]
            if _within(out):
                return f"(-{a})", t, c, out
            return f"_ichk((-{a}), {self.op(e, out)})", t, True, _clamp(out)
        if isinstance(e, ast.Binary):
            return self.binary(e)
        if isinstance(e, ast.Ite):
            cond, _, cc, _ = self.gen(e.cond)
            a, ta, ca, iva = self.gen(e.then)
            b, tb, cb, ivb = self.gen(e.other)
            typ = "bool" if ta == "bool" else _numeric_type(ta, tb)
            iv = (min(iva[0], ivb[0]), max(iva[1], ivb[1])) if typ == "int" else None  # type: ignore[index]
            if ca or cb:
                fa, _ = self.sub(e.then)
                fb, _ = self.sub(e.other)
                uses = self.uses(ast.Binary("&", e.then, e.other))
                return f"_lazy_ite(v, {cond}, {fa}, {fb}, {uses}, {_DTYPE[typ]})", typ, True, iv
            if typ == "double":
                return f"np.where({cond}, {a}, {b}).astype(np.float64)[()]", typ, cc, iv
            return f"np.where({cond}, {a}, {b})[()]", typ, cc, iv
        if isinstance(e, ast.Call):
            return self.call(e)
        raise TypeError(f"cannot compile {e!r}")

    def binary(self, e: ast.Binary) -> tuple[str, str, bool, _Interval | None]:
        a, ta, ca, iva = self.gen(e.left)
        b, tb, cb, ivb = self.gen(e.right)
        op = e.op
        if op in ("&", "|", "=>") and cb:
            fb, _ = self.sub(e.right)
            uses = self.uses(e.right)
            if op == "&":   # right operand only where the left one holds
                return f"_lazy(v, {a}, {fb}, {uses}, np.bool_, False)", "bool", True, None
            if op == "|":
                return (f"np.logical_or({a}, _lazy(v, np.logical_not({a}), {fb}, {uses}, np.bool_, "
                        "False))"), "bool", True, None
            return (f"np.logical_or(np.logical_not({a}), _lazy(v, {a}, {fb}, {uses}, np.bool_, "
                    "False))"), "bool", True, None
        c = ca or cb
        if op in ("+", "-", "*"):
            typ = _numeric_type(ta, tb)
            if typ != "int":
                return f"({a} {op} {b})", typ, c, None
            (alo, ahi), (blo, bhi) = iva, ivb  # type: ignore[misc]
            if op == "+":
                iv = (alo + blo, ahi + bhi)
            elif op == "-":
                iv = (alo - bhi, ahi - blo)
            else:
                corners = (alo * blo, alo * bhi, ahi * blo, ahi * bhi)
                iv = (min(corners), max(corners))
            if _within(iv):
                return f"({a} {op} {b})", typ, c, iv
            return f"_ichk(({a} {op} {b}), {self.op(e, iv)})", typ, True, _clamp(iv)
        if op == "/":
            return f"np.true_divide({a}, {b})", "double", c, None
        if op == "^":
            return self.power(e, a, b, ta, tb, iva, ivb, c)
        if op in ("<", "<=", ">", ">="):
            return f"({a} {op} {b})", "bool", c, None
        if op in ("=", "<=>"):
            return f"({a} == {b})", "bool", c, None
        if op == "!=":
            return f"({a} != {b})", "bool", c, None
        if op == "&":
            return f"np.logical_and({a}, {b})", "bool", c, None
        if op == "|":
            return f"np.logical_or({a}, {b})", "bool", c, None
        if op == "=>":
            return f"np.logical_or(np.logical_not({a}), {b})", "bool", c, None
        raise TypeError(f"unknown operator {op!r}")

    def power(self, e: ast.Expr, a: str, b: str, ta: str, tb: str, iva: _Interval | None,
              ivb: _Interval | None, c: bool) -> tuple[str, str, bool, _Interval | None]:
        if not ta == tb == "int":
            return f"_fpow({a}, {b})", "double", c, None
        bound = _pow_bound(iva, ivb) if ivb[0] >= 0 else None  # type: ignore[arg-type,index]
        if bound is not None and bound <= ast.INT_MAX:
            return f"_upow({a}, {b})", "int", c, (0 if iva[0] >= 0 else -bound, bound)  # type: ignore[index]
        return f"_ipow({a}, {b}, {self.op(e)})", "int", True, _FULL

    def call(self, e: ast.Call) -> tuple[str, str, bool, _Interval | None]:
        parts = [self.gen(a) for a in e.args]
        codes = [p[0] for p in parts]
        types = [p[1] for p in parts]
        ivs = [p[3] for p in parts]
        c = any(p[2] for p in parts)
        name = e.name
        if name in ("min", "max"):
            fn = "np.minimum" if name == "min" else "np.maximum"
            out = codes[0]
            for x in codes[1:]:
                out = f"{fn}({out}, {x})"
            typ = _numeric_type(*types)
            iv = None
            if typ == "int":
                pick = min if name == "min" else max
                iv = (pick(v[0] for v in ivs), pick(v[1] for v in ivs))  # type: ignore[index]
            return out, typ, c, iv
        if name in ("floor", "ceil", "round"):
            if types[0] == "int":
                return codes[0], "int", c, ivs[0]
            inner = {"floor": f"np.floor({codes[0]})", "ceil": f"np.ceil({codes[0]})",
                     "round": f"np.floor({codes[0]} + 0.5)"}[name]
            return f"_toint({inner}, {name!r}, {self.op(e)})", "int", True, _FULL
        if name == "pow":
            return self.power(e, codes[0], codes[1], types[0], types[1], ivs[0], ivs[1], c)
        if name == "mod":
            (_, nhi) = ivs[1]  # type: ignore[misc]
            iv = (0, max(nhi - 1, 0))
            if ivs[1][0] > 0:  # type: ignore[index]
                return f"np.mod({codes[0]}, {codes[1]})[()]", "int", c, iv
            return f"_mod({codes[0]}, {codes[1]}, {self.pos(e.pos)})", "int", True, iv
        if name == "log":
            return f"np.true_divide(np.log({codes[0]}), np.log({codes[1]}))", "double", c, None
        raise TypeError(f"unknown function {name!r}")


def compile_expr(e: ast.Expr, var_index: Mapping[str, int] | None = None,
                 var_types: Sequence[str] = (),
                 ranges: Sequence[tuple[int, int] | None] | None = None) -> Compiled:
    """Compile the type-checked expression *e* over the variables *var_index*.

    ``var_types[i]`` is ``"int"`` or ``"bool"``; the function is called with
    ``v[i]`` the column of variable ``i`` (int64 or bool arrays of one length).
    ``ranges[i]``, when given, is ``(low, high)``: every value of int variable ``i`` the
    function will see lies in it (an operation that cannot overflow there is not
    checked); without it an int variable may take any int value.
    """
    g = _Gen(var_index or {}, var_types, ranges)
    code, typ, _, _ = g.gen(e)
    ns = dict(_NAMESPACE)
    ns.update(g.consts)
    for name, sub in g.subfns:
        ns[name] = eval(f"lambda v: {sub}", ns)  # noqa: S307 - our own generated code
    fn = eval(f"lambda v: {code}", ns)  # noqa: S307
    uses = tuple(sorted({g.var_index[i.name] for i in ast.identifiers(e)}))
    return Compiled(fn, typ, uses, code, not uses)


def _python(x: Any) -> int | float | bool:
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    return float(x)


def evaluate_constant(e: ast.Expr) -> int | float | bool:
    """The value of an expression without variables (after type checking)."""
    with np.errstate(all="ignore"):
        return _python(compile_expr(e).fn(()))


def fold(e: ast.Expr, var_types: Mapping[str, str] | None = None) -> ast.Expr:
    """*e* with every variable-free subexpression replaced by its value.

    Also ``true & e`` is ``e``, ``false & e`` is ``false`` (likewise for ``|``, ``=>``)
    and ``c ? a : b`` with a constant ``c`` is the branch it selects. A subexpression
    whose evaluation fails (e.g. ``mod(1, 0)``) raises :class:`EvalError`. The
    type of *e* (``var_types`` as for :func:`typecheck`) is kept: a double ``?:``
    folded to an int branch becomes a double.
    """
    return _fold(e, var_types or {})


def _as_double(e: ast.Expr, var_types: Mapping[str, str]) -> ast.Expr:
    if typecheck(e, var_types) != "int":
        return e
    if isinstance(e, ast.Literal):
        return ast.Literal(float(e.value), e.pos)
    return ast.Binary("+", e, ast.Literal(0.0), e.pos)


def _fold(e: ast.Expr, var_types: Mapping[str, str]) -> ast.Expr:
    kids = ast.children(e)
    if not kids:
        return e
    if isinstance(e, ast.Ite):
        cond = fold(e.cond)
        if isinstance(cond, ast.Literal):  # the other branch is never evaluated
            branch = _fold(e.then if cond.value else e.other, var_types)
            return _as_double(branch, var_types) if typecheck(e, var_types) == "double" else branch
        return ast.Ite(cond, _fold(e.then, var_types), _fold(e.other, var_types), e.pos)
    if isinstance(e, ast.Binary) and e.op in ("&", "|", "=>"):
        a = _fold(e.left, var_types)
        if isinstance(a, ast.Literal):  # short-circuit: decided by the left operand?
            if e.op == "&":
                return _fold(e.right, var_types) if a.value else ast.Literal(False, e.pos)
            if e.op == "|":
                return ast.Literal(True, e.pos) if a.value else _fold(e.right, var_types)
            return _fold(e.right, var_types) if a.value else ast.Literal(True, e.pos)
        b = _fold(e.right, var_types)
        if isinstance(b, ast.Literal):
            if e.op == "=>":
                return ast.Literal(True, e.pos) if b.value else ast.Unary("!", a, e.pos)
            absorbing = e.op == "|"
            return ast.Literal(absorbing, e.pos) if b.value == absorbing else a
        return ast.Binary(e.op, a, b, e.pos)
    new = tuple(_fold(k, var_types) for k in kids)
    if all(isinstance(k, ast.Literal) for k in new):
        return ast.Literal(_operator_value(e, new), e.pos)
    return ast.rebuild(e, new)


#: the compiled operator of each (node, operator, operand types): see _operator_value
_OPERATORS: dict[tuple, Compiled] = {}


def _operator_value(e: ast.Expr, operands: tuple[ast.Literal, ...]) -> int | float | bool:
    """The value of the operator of *e* (a unary, binary or call node) applied to the
    literal *operands*.

    The same compiled code as :func:`evaluate_constant` of the whole node, compiled once
    per operator and operand types with the operands as (unbounded) variables and called
    with their values, instead of once per node: a large model folds tens of thousands
    of such nodes. An evaluation error is raised by :func:`evaluate_constant` itself, so
    that its message shows the expression as written.
    """
    if isinstance(e, ast.Unary):
        key: tuple = ("u", e.op)
    elif isinstance(e, ast.Binary):
        key = ("b", e.op)
    elif isinstance(e, ast.Call):
        key = ("c", e.name)
    else:
        return evaluate_constant(ast.rebuild(e, operands))
    key += tuple(k.type for k in operands)
    f = _OPERATORS.get(key)
    if f is None:
        names = [f"_{i}" for i in range(len(operands))]
        template = ast.rebuild(e, tuple(ast.Ident(n, k.pos) for n, k in zip(names, operands)))
        f = compile_expr(template, {n: i for i, n in enumerate(names)},
                         [k.type for k in operands])
        _OPERATORS[key] = f
    with np.errstate(all="ignore"):
        try:   # the operands as the Python scalars a literal compiles to
            out = f.fn([k.value for k in operands])
        except EvalError:
            return evaluate_constant(ast.rebuild(e, operands))
    return _python(out)
