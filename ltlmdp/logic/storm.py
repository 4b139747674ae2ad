"""Write a formula in Storm's (PRISM's) property syntax, for cross-checks against Storm.

Storm's LTL path formulas know ``! & | X F G U`` and ``true``/``false``, with
two traps: its temporal operators bind *weaker* than ``&`` and ``|`` (so
``GF "a" & GF "b"`` means ``G F ("a" & G F "b")``), and it has no ``->``,
``<->``, ``xor``, ``W``, ``R`` or ``M`` between path formulas. :func:`to_storm`
therefore parenthesises every operand and rewrites the missing operators:

- ``a -> b`` = ``!a | b``; ``a <-> b`` = ``(a & b) | (!a & !b)``;
  ``a xor b`` = ``(a & !b) | (!a & b)`` (each operand is written twice, so
  nested equivalences grow exponentially);
- ``a W b`` = ``(a U b) | G a``; ``a R b`` = ``!(!a U !b)``; ``a M b`` = ``b U (a & b)``.

A negated constant is written as the other constant (Storm 2.0 fails on
``!false`` inside an LTL formula). Labels are written quoted; Storm's parser accepts only identifiers there
(letters, digits and ``_``, not starting with a digit), so any other label
name is an error unless *rename* maps it to one.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from ltlmdp.errors import LabelError
from ltlmdp.logic.ast import Formula

__all__ = ["to_storm", "storm_property", "storm_identifier"]

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def storm_identifier(name: str) -> str:
    """A Storm-safe label name for *name*: other characters become ``_`` (``x1<=30`` -> ``x1__30``),
    a leading digit gets a ``_`` in front. Distinct names can collide; callers check."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return "_" + out if not out or out[0].isdigit() else out


def to_storm(formula: Formula, *, rename: Mapping[str, str] | None = None) -> str:
    """*formula* as a Storm path formula (fully parenthesised; see the module notes).

    Raises
    ------
    LabelError
        If a label, after *rename*, is not an identifier Storm can parse.

    Examples
    --------
    >>> from ltlmdp.logic import parse
    >>> to_storm(parse("GF a & G (b -> F c)"))
    '(G (F "a")) & (G ((!"b") | (F "c")))'
    >>> to_storm(parse("a W b"))
    '("a" U "b") | (G "a")'
    """
    names = dict(rename or {})

    def atom(name: str) -> str:
        out = names.get(name, name)
        if not _IDENT.match(out):
            raise LabelError(f"label {out!r} cannot be written in Storm's property syntax "
                             f"(expected letters, digits and _, not starting with a digit; "
                             f"rename it, e.g. to {storm_identifier(out)!r})")
        return f'"{out}"'

    def go(f: Formula) -> str:
        op, args = f.op, f.args
        if op == "tt":
            return "true"
        if op == "ff":
            return "false"
        if op == "ap":
            return atom(f.name)
        if op == "!":
            return neg(args[0])
        if op in ("X", "F", "G"):
            return f"{op} " + wrap(args[0])
        if op in ("&", "|"):
            return f" {op} ".join(wrap(a) for a in args)
        a, b = args
        if op == "U":
            return f"{wrap(a)} U {wrap(b)}"
        if op == "->":
            return f"({neg(a)}) | {wrap(b)}"
        if op == "<->":
            return f"({wrap(a)} & {wrap(b)}) | (({neg(a)}) & ({neg(b)}))"
        if op == "xor":
            return f"({wrap(a)} & ({neg(b)})) | (({neg(a)}) & {wrap(b)})"
        if op == "W":
            return f"({wrap(a)} U {wrap(b)}) | (G {wrap(a)})"
        if op == "R":
            return f"!(({neg(a)}) U ({neg(b)}))"
        if op == "M":
            return f"{wrap(b)} U ({wrap(a)} & {wrap(b)})"
        raise ValueError(f"unknown operator {op!r}")  # pragma: no cover - the AST has no others

    def neg(f: Formula) -> str:
        # Storm 2.0 fails on a negated constant inside LTL ("unknown label '!(false)'")
        if f.op in ("tt", "ff"):
            return "false" if f.op == "tt" else "true"
        return "!" + wrap(f)

    def wrap(f: Formula) -> str:
        text = go(f)
        return text if f.op in ("ap", "tt", "ff") else f"({text})"

    return go(formula)


def storm_property(formula: Formula, *, minimize: bool = False,
                   rename: Mapping[str, str] | None = None) -> str:
    """``Pmax=? [ ... ]`` (or ``Pmin=?``) for *formula*, as Storm's ``parse_properties`` reads it."""
    return f"{'Pmin' if minimize else 'Pmax'}=? [ {to_storm(formula, rename=rename)} ]"
