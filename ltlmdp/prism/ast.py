"""The typed, frozen AST of PRISM model files and expressions.

Every node keeps its source position (``pos``: 1-based line and column), which
takes no part in equality. ``str(e)`` of an expression prints PRISM syntax with
the parentheses its precedence needs, so ``parse_expression(str(e)) == e``.

Expressions: :class:`Literal` (int, double or bool), :class:`Ident` (a variable,
constant or formula), :class:`LabelRef` (``"name"``), :class:`Unary` (``-``, ``!``),
:class:`Binary` (``+ - * / ^ < <= > >= = != & | => <=>``), :class:`Ite`
(``c ? a : b``) and :class:`Call` (``min max floor ceil round pow mod log``).

Property files add :class:`Temporal` (``X F G U W R`` with an optional step or reward
:class:`TimeBound`), :class:`ProbOp` (``P=?``, ``Pmax=?``, ``P>=p`` ... around a path
formula), :class:`RewardOp` (``R{"r"}max=?``, ``R>=r``, Storm's ``Tmin=?`` ... around a
:class:`RewardPath`: ``F phi``, ``C``, ``C<=k``, ``I=k``, ``S``, the discounted forms),
:class:`LongRunOp` (``S=? [ phi ]``, Storm's ``LRAmax=? [ phi ]``), :class:`PathQuant`
(the path quantifiers ``E [ phi ]`` and ``A [ phi ]``), :class:`FilterOp`
(``filter(op, prop, states)``) and :class:`Unsupported` (parsed, not checked: a
multi-objective query, kept as its text).

Declarations: :class:`ModelFile` holds the model type, :class:`Constant`,
:class:`Formula`, :class:`Label`, global :class:`Variable` declarations,
:class:`Module` and :class:`RenamedModule`, :class:`RewardStruct` and the
``init ... endinit`` expression, in the order of the file.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import NamedTuple, Union

__all__ = [
    "Pos", "Expr", "Literal", "Ident", "LabelRef", "Unary", "Binary", "Ite", "Call",
    "TimeBound", "Temporal", "ProbOp", "RewardOp", "RewardPath", "LongRunOp", "PathQuant",
    "FilterOp", "Unsupported",
    "FUNCTIONS", "BINARY_OPS", "INT_MIN", "INT_MAX", "INT_RANGE", "Constant", "Formula", "Label", "Variable", "Assignment",
    "Update", "Command", "Module", "RenamedModule", "RewardItem", "RewardStruct", "ModelFile",
    "identifiers", "substitute", "walk", "children", "rebuild",
]


class Pos(NamedTuple):
    """A 1-based source position."""

    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.line}:{self.column}"


def _pos() -> Pos | None:
    return field(default=None, compare=False, repr=False)  # type: ignore[return-value]


#: built-in functions and their numbers of arguments (``None``: two or more)
FUNCTIONS: dict[str, int | None] = {
    "min": None, "max": None, "floor": 1, "ceil": 1, "round": 1, "pow": 2, "mod": 2, "log": 2,
}

#: the int type is PRISM's, Java's int: 32-bit; a value outside is an error, never wrapped
INT_MIN, INT_MAX = -(1 << 31), (1 << 31) - 1
#: how messages name that range
INT_RANGE = f"PRISM's 32-bit int range [{INT_MIN}, {INT_MAX}]"

#: binary operators, loosest first, with their precedence levels (see ``prism.lark``)
BINARY_OPS: dict[str, int] = {
    "=>": 1, "<=>": 2, "|": 3, "&": 4, "=": 6, "!=": 6, "<": 7, "<=": 7, ">": 7, ">=": 7,
    "+": 8, "-": 8, "*": 9, "/": 9, "^": 10,
}
_NOT, _NEG, _ATOM = 5, 11, 12
#: temporal operators bind looser than everything else; binary ones loosest
_TEMPORAL_BINARY, _TEMPORAL_UNARY = -2, -1


@dataclass(frozen=True)
class Expr:
    """Base class of expressions."""

    def __str__(self) -> str:
        return _show(self)

    @property
    def precedence(self) -> int:
        return _ATOM


@dataclass(frozen=True)
class Literal(Expr):
    """An int, double or bool constant."""

    value: int | float | bool
    pos: Pos | None = _pos()

    @property
    def type(self) -> str:
        if isinstance(self.value, bool):
            return "bool"
        return "int" if isinstance(self.value, int) else "double"

    @property
    def precedence(self) -> int:
        return _NEG if not isinstance(self.value, bool) and self.value < 0 else _ATOM


@dataclass(frozen=True)
class Ident(Expr):
    """A variable, constant or formula name."""

    name: str
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class LabelRef(Expr):
    """A quoted label name ``"name"`` (in atoms and property files)."""

    name: str
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Unary(Expr):
    """``-operand`` or ``!operand``."""

    op: str
    operand: Expr
    pos: Pos | None = _pos()

    @property
    def precedence(self) -> int:
        return _NEG if self.op == "-" else _NOT


@dataclass(frozen=True)
class Binary(Expr):
    """``left op right``."""

    op: str
    left: Expr
    right: Expr
    pos: Pos | None = _pos()

    @property
    def precedence(self) -> int:
        return BINARY_OPS[self.op]


@dataclass(frozen=True)
class Ite(Expr):
    """``cond ? then : other``."""

    cond: Expr
    then: Expr
    other: Expr
    pos: Pos | None = _pos()

    @property
    def precedence(self) -> int:
        return 0


@dataclass(frozen=True)
class Call(Expr):
    """A built-in function applied to its arguments."""

    name: str
    args: tuple[Expr, ...]
    pos: Pos | None = _pos()


def _bound_text(v: Expr) -> str:
    """A bound as written after ``<=``: plain for a name or a number, else parenthesised."""
    text = _show(v)
    plain = isinstance(v, (Ident, Literal)) and text[:1] not in "(-"
    return text if plain else "(" + text + ")"


@dataclass(frozen=True)
class TimeBound:
    """A bound of a temporal operator: ``op`` is ``<= < >= > =`` (bound ``low``) or
    ``[]`` (the interval ``[low, high]``). A step bound, or with *rewarded* a bound on the
    reward accumulated (Storm's ``F^{rew{"r"}<=d}``): *reward* names the structure (a
    :class:`LabelRef` by name, another expression by index, None: the first one)."""

    op: str
    low: Expr
    high: Expr | None = None
    pos: Pos | None = _pos()
    reward: Expr | None = None
    rewarded: bool = False

    def __str__(self) -> str:
        if self.rewarded:
            ref = "" if self.reward is None else "{" + _show(self.reward) + "}"
            return f"^{{rew{ref}{self.op}{_show(self.low)}}}"
        if self.op == "[]":
            return f"[{_show(self.low)},{_show(self.high)}]"  # type: ignore[arg-type]
        return f"{self.op}{_bound_text(self.low)}"


@dataclass(frozen=True)
class Temporal(Expr):
    """A temporal operator of a path formula: ``X F G`` (one operand) or ``U W R`` (two)."""

    op: str
    operands: tuple[Expr, ...]
    bound: TimeBound | None = None
    pos: Pos | None = _pos()

    @property
    def precedence(self) -> int:
        return _TEMPORAL_UNARY if len(self.operands) == 1 else _TEMPORAL_BINARY


@dataclass(frozen=True)
class ProbOp(Expr):
    """``P`` around a path formula: *query* is ``"=?"``, ``"min=?"``, ``"max=?"`` or the
    relation ``< <= > >=`` of ``P~p`` (then *bound* is ``p``)."""

    query: str
    bound: Expr | None
    path: Expr
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class RewardPath(Expr):
    """The reward formula inside ``R[...]``: *op* ``"F"`` (the reward accumulated until
    *target* holds), ``"C"`` (total; with *steps* ``k`` cumulative ``C<=k``; with
    *discount* ``g`` discounted, ``Cdiscount=g`` / ``C<=k discount=g``), ``"I"`` (the
    state reward at step *steps*, ``I=k``) or ``"S"`` (long-run average, also written
    ``LRA`` and ``MP``)."""

    op: str
    target: Expr | None = None
    steps: Expr | None = None
    discount: Expr | None = None
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class RewardOp(Expr):
    """``R`` around a :class:`RewardPath` (or Storm's ``T``: *op* ``"T"``, the expected
    number of steps of ``F phi``): *query* as for :class:`ProbOp` (``"=?"``, ``"min=?"``,
    ``"max=?"`` or a relation with *bound*); *reward* names the reward structure (a
    :class:`LabelRef` by name, another expression by index, None: the first one)."""

    query: str
    bound: Expr | None
    path: RewardPath
    reward: Expr | None = None
    op: str = "R"
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class LongRunOp(Expr):
    """The long-run (steady-state) probability of a state formula: PRISM's ``S=?`` /
    ``S~p`` (*op* ``"S"``) or Storm's ``LRA=?``, ``LRAmin=?``, ``LRAmax=?`` (*op*
    ``"LRA"``); *query* and *bound* as for :class:`ProbOp`."""

    query: str
    bound: Expr | None
    operand: Expr
    op: str = "S"
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class PathQuant(Expr):
    """A path quantifier around a path formula: *op* ``"E"`` (some path from the state
    satisfies it) or ``"A"`` (every path does)."""

    op: str
    path: Expr
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class FilterOp(Expr):
    """``filter(op, operand, states)`` (*states* None: every state). *invisible*: not
    written as such (``{states}`` inside a ``P[...]``, or the default filter PRISM adds)."""

    op: str
    operand: Expr
    states: Expr | None = None
    invisible: bool = False
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Unsupported(Expr):
    """A property operator that is parsed but not checked (a multi-objective query):
    *what* names it, *type* is the type of its value (``"double"`` or ``"bool"``)."""

    what: str
    type: str
    pos: Pos | None = _pos()


def _literal_text(v: int | float | bool) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    r = repr(float(v))
    if r in ("inf", "-inf", "nan"):
        return {"inf": "(1/0)", "-inf": "(-1/0)", "nan": "(0/0)"}[r]
    return r


def _head(word: str, query: str, bound: Expr | None) -> str:
    """``P=?``, ``Pmax=?``, ``P>=0.5``, ``R{"r"}min=?``, ... (*word* with its reward index)."""
    if query in ("=?", "min=?", "max=?"):
        return word + query
    return f"{word}{query}{_show(bound)}"  # type: ignore[arg-type]


def _show(e: Expr) -> str:
    def wrap(sub: Expr, ok: bool) -> str:
        text = _show(sub)
        return text if ok else f"({text})"

    if isinstance(e, Literal):
        return _literal_text(e.value)
    if isinstance(e, Ident):
        return e.name
    if isinstance(e, LabelRef):
        return f'"{e.name}"'
    if isinstance(e, Unary):
        if e.op == "-":
            return "-" + wrap(e.operand, e.operand.precedence >= _NEG)
        return "!" + wrap(e.operand, e.operand.precedence >= _NOT)
    if isinstance(e, Binary):
        p = e.precedence
        if e.op == "^":  # right-associative, operands unary
            return f"{wrap(e.left, e.left.precedence >= _ATOM)} ^ {wrap(e.right, e.right.precedence >= p)}"
        if p in (6, 7):  # a comparison of comparisons would not type-check; bracket it
            return f"{wrap(e.left, e.left.precedence > p)} {e.op} {wrap(e.right, e.right.precedence > p)}"
        return f"{wrap(e.left, e.left.precedence >= p)} {e.op} {wrap(e.right, e.right.precedence > p)}"
    if isinstance(e, Ite):
        return (f"{wrap(e.cond, e.cond.precedence >= 1)} ? {wrap(e.then, e.then.precedence >= 1)}"
                f" : {_show(e.other)}")
    if isinstance(e, Call):
        return f"{e.name}({', '.join(_show(a) for a in e.args)})"
    if isinstance(e, Temporal):
        b = "" if e.bound is None else str(e.bound)
        if len(e.operands) == 1:
            sub = e.operands[0]
            return f"{e.op}{b} {wrap(sub, sub.precedence >= _TEMPORAL_UNARY)}"
        a, c = e.operands
        return (f"{wrap(a, a.precedence >= _TEMPORAL_UNARY)} {e.op}{b} "
                f"{wrap(c, c.precedence >= _TEMPORAL_UNARY)}")
    if isinstance(e, ProbOp):
        return f"{_head('P', e.query, e.bound)} [ {_show(e.path)} ]"
    if isinstance(e, RewardOp):
        ref = "" if e.reward is None else "{" + _show(e.reward) + "}"
        return f"{_head(e.op + ref, e.query, e.bound)} [ {_show(e.path)} ]"
    if isinstance(e, RewardPath):
        if e.op == "F":
            return f"F {_show(e.target)}"  # type: ignore[arg-type]
        if e.op == "C":
            text = "C" if e.steps is None else f"C<={_bound_text(e.steps)}"
            if e.discount is not None:
                text += ("discount=" if e.steps is None else " discount=") + _show(e.discount)
            return text
        if e.op == "I":
            return f"I={_bound_text(e.steps)}"  # type: ignore[arg-type]
        return e.op
    if isinstance(e, LongRunOp):
        return f"{_head(e.op, e.query, e.bound)} [ {_show(e.operand)} ]"
    if isinstance(e, PathQuant):
        return f"{e.op} [ {_show(e.path)} ]"
    if isinstance(e, FilterOp):
        rest = "" if e.states is None else f", {_show(e.states)}"
        return f"filter({e.op}, {_show(e.operand)}{rest})"
    if isinstance(e, Unsupported):
        return f"<{e.what}>"
    raise TypeError(f"not an expression: {e!r}")


def _index(ref: Expr | None) -> Expr | None:
    """A reward structure given by index (an expression over constants) is a child; one
    given by name (a :class:`LabelRef`, which is no label) is not."""
    return None if ref is None or isinstance(ref, LabelRef) else ref


def children(e: Expr) -> tuple[Expr, ...]:
    if isinstance(e, Unary):
        return (e.operand,)
    if isinstance(e, Binary):
        return (e.left, e.right)
    if isinstance(e, Ite):
        return (e.cond, e.then, e.other)
    if isinstance(e, Call):
        return e.args
    if isinstance(e, Temporal):
        b = e.bound
        if b is None:
            return e.operands
        return e.operands + tuple(x for x in (b.low, b.high, _index(b.reward)) if x is not None)
    if isinstance(e, ProbOp):
        return (e.path,) if e.bound is None else (e.path, e.bound)
    if isinstance(e, RewardOp):
        return tuple(x for x in (e.path, e.bound, _index(e.reward)) if x is not None)
    if isinstance(e, RewardPath):
        return tuple(x for x in (e.target, e.steps, e.discount) if x is not None)
    if isinstance(e, LongRunOp):
        return (e.operand,) if e.bound is None else (e.operand, e.bound)
    if isinstance(e, PathQuant):
        return (e.path,)
    if isinstance(e, FilterOp):
        return (e.operand,) if e.states is None else (e.operand, e.states)
    return ()


def walk(e: Expr) -> Iterator[Expr]:
    """Every node of *e*, parents before children."""
    stack = [e]
    while stack:
        node = stack.pop()
        yield node
        stack.extend(reversed(children(node)))


def identifiers(e: Expr) -> list[Ident]:
    """The :class:`Ident` nodes of *e* in source order."""
    return [n for n in walk(e) if isinstance(n, Ident)]


def rebuild(e: Expr, kids: tuple[Expr, ...]) -> Expr:
    """*e* with its children replaced by *kids* (same position)."""
    if isinstance(e, Unary):
        return Unary(e.op, kids[0], e.pos)
    if isinstance(e, Binary):
        return Binary(e.op, kids[0], kids[1], e.pos)
    if isinstance(e, Ite):
        return Ite(kids[0], kids[1], kids[2], e.pos)
    if isinstance(e, Call):
        return Call(e.name, tuple(kids), e.pos)
    if isinstance(e, Temporal):
        k = len(e.operands)
        b = e.bound
        if b is not None:
            rest = iter(kids[k:])
            b = replace(b, low=next(rest), high=next(rest) if b.high is not None else None,
                        reward=next(rest) if _index(b.reward) is not None else b.reward)
        return Temporal(e.op, tuple(kids[:k]), b, e.pos)
    if isinstance(e, ProbOp):
        return ProbOp(e.query, kids[1] if e.bound is not None else None, kids[0], e.pos)
    if isinstance(e, RewardOp):
        rest = iter(kids[1:])
        return replace(e, path=kids[0], bound=next(rest) if e.bound is not None else None,
                       reward=next(rest) if _index(e.reward) is not None else e.reward)
    if isinstance(e, RewardPath):
        it = iter(kids)
        return replace(e, **{f: next(it) for f in ("target", "steps", "discount")
                             if getattr(e, f) is not None})
    if isinstance(e, LongRunOp):
        return replace(e, operand=kids[0], bound=kids[1] if e.bound is not None else None)
    if isinstance(e, PathQuant):
        return PathQuant(e.op, kids[0], e.pos)
    if isinstance(e, FilterOp):
        return FilterOp(e.op, kids[0], kids[1] if e.states is not None else None, e.invisible, e.pos)
    return e


def substitute(e: Expr, leaf: Callable[[Expr], Expr | None]) -> Expr:
    """*e* with every leaf for which ``leaf(node)`` is not ``None`` replaced by that result."""
    kids = children(e)
    if not kids:
        out = leaf(e)
        return e if out is None else out
    new = tuple(substitute(k, leaf) for k in kids)
    if all(a is b for a, b in zip(new, kids)):
        return e
    return rebuild(e, new)


# ------------------------------------------------------------- declarations
@dataclass(frozen=True)
class Constant:
    """``const [type] name [= value];`` (``type`` is None when not written: an int)."""

    name: str
    type: str | None
    value: Expr | None
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Formula:
    """``formula name = expr;``"""

    name: str
    expr: Expr
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Label:
    """``label "name" = expr;``"""

    name: str
    expr: Expr
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Variable:
    """``name : [low..high] [init e];`` (``kind="range"``), ``bool``, ``int`` or ``clock``."""

    name: str
    kind: str
    low: Expr | None
    high: Expr | None
    init: Expr | None
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Assignment:
    """``(var' = expr)``"""

    var: str
    expr: Expr
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Update:
    """``prob : assignments`` (``prob`` None when omitted: probability 1)."""

    prob: Expr | None
    assignments: tuple[Assignment, ...]
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Command:
    """``[action] guard -> updates;`` (``action`` None for ``[]``)."""

    action: str | None
    guard: Expr
    updates: tuple[Update, ...]
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Module:
    """``module name ... endmodule``"""

    name: str
    variables: tuple[Variable, ...]
    commands: tuple[Command, ...]
    pos: Pos | None = _pos()
    invariant: Expr | None = None


@dataclass(frozen=True)
class RenamedModule:
    """``module name = base [old=new, ...] endmodule``"""

    name: str
    base: str
    renames: tuple[tuple[str, str], ...]
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class RewardItem:
    """``[action] guard : value;`` (``is_action``) or ``guard : value;``.

    ``action`` is None for a state reward or a ``[]`` action reward.
    """

    is_action: bool
    action: str | None
    guard: Expr
    value: Expr
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class RewardStruct:
    """``rewards ["name"] items endrewards``"""

    name: str | None
    items: tuple[RewardItem, ...]
    pos: Pos | None = _pos()


Declaration = Union[Constant, Formula, Label, Variable, Module, RenamedModule, RewardStruct]


@dataclass(frozen=True)
class ModelFile:
    """A parsed model file, before any semantic check.

    ``model_type`` is the keyword as written (None if absent); ``source`` the file name.
    """

    model_type: str | None
    constants: tuple[Constant, ...]
    formulas: tuple[Formula, ...]
    labels: tuple[Label, ...]
    globals: tuple[Variable, ...]
    modules: tuple[Module | RenamedModule, ...]
    rewards: tuple[RewardStruct, ...]
    init: Expr | None
    source: str = "<model>"
    model_type_pos: Pos | None = _pos()
    system_pos: Pos | None = _pos()
    text: str = field(default="", compare=False, repr=False)
