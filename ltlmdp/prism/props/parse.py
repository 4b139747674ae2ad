"""The syntax of PRISM property files: text to a :class:`PropertyFile`.

A property file (``.props``, ``.pctl``) holds ``const``, ``formula`` and ``label``
declarations and properties, optionally named (``"c2": Pmin=? [...]``) and
separated by ``;`` or just by where the next one begins. It is parsed with the
grammar of the models (``prism.lark``, start symbol ``properties``): the same
expression sublanguage, with PRISM's operators on top (see the grammar for the
precedence; in PRISM ``G F a & b`` is ``G F (a & b)``).

- :func:`parse_properties` -- a file's text to a :class:`PropertyFile` (syntax only)
- :func:`read_properties` -- the same from a file
- :func:`write_parser_tables` -- rewrite the parser's tables after ``prism.lark`` changed

A new property operator starts here: its rule in ``prism.lark`` (beside ``prob_op``,
``reward_op``, ``time_op``, ``steady_op``, ``lra_op``), and its method of
:class:`_PropsToAst` making its node of :mod:`ltlmdp.prism.ast`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache

import lark

from ltlmdp import _lark
from ltlmdp.errors import PrismError
from ltlmdp.prism import ast
from ltlmdp.prism.parser import GRAMMAR, _Fail, _located, _p, _syntax_error, _ToAst, error_at
from ltlmdp.prism.props.storm_syntax import storm_hint
from ltlmdp.util import did_you_mean, read_input_text

__all__ = ["Property", "PropertyFile", "parse_properties", "read_properties",
           "write_parser_tables", "FILTER_OPS", "TABLES"]

#: the tables of the property-file parser (it keeps positions, the model parser does not)
TABLES = "prism_properties.lark.bin"
_OPTIONS = {"start": ["properties"], "maybe_placeholders": True, "propagate_positions": True}

#: filter operators and whether they give one value (print/argmin/argmax give a state set)
FILTER_OPS = {"min": True, "max": True, "argmin": False, "argmax": False, "count": True,
              "sum": True, "avg": True, "first": True, "range": True, "forall": True,
              "exists": True, "print": False, "printall": False, "state": True}
_FILTER_SYMBOLS = {"+": "sum", "&": "forall", "|": "exists"}


@lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    return _lark.load_parser("ltlmdp.prism", GRAMMAR, tables=TABLES, **_OPTIONS)


def write_parser_tables(path: str | None = None) -> None:
    """Rewrite ``prism_properties.lark.bin`` (or *path*) after ``prism.lark`` changed."""
    _lark.write_tables("ltlmdp.prism", GRAMMAR, path, tables=TABLES, **_OPTIONS)


# ---------------------------------------------------------------------- data
@dataclass(frozen=True)
class Property:
    """One property of a file: its *name* (or None), its *text* as written (comments,
    the name and the trailing ``;`` removed), its expression and where it starts."""

    name: str | None
    text: str
    expr: ast.Expr
    pos: ast.Pos | None


@dataclass(frozen=True)
class PropertyFile:
    """A parsed property file: declarations and properties in file order."""

    source: str
    constants: tuple[ast.Constant, ...]
    formulas: tuple[ast.Formula, ...]
    labels: tuple[ast.Label, ...]
    properties: tuple[Property, ...]
    text: str = field(default="", repr=False)

    def select(self, names: Sequence[str]) -> "PropertyFile":
        """The file with only the properties *names* (in the order given); a name the
        file does not have is a :class:`PrismError` naming those it has."""
        by = {p.name: p for p in self.properties if p.name is not None}
        out = []
        for n in names:
            if n not in by:
                have = ", ".join(repr(k) for k in by) or "none (no property is named)"
                raise PrismError(f"--property {n}: the file has no property named {n!r}"
                                 f"{did_you_mean(n, by)} (its named properties: {have})",
                                 source=self.source)
            out.append(by[n])
        return replace(self, properties=tuple(out))


# -------------------------------------------------------------------- parser
class _PropsToAst(_ToAst):
    """The model transformer plus the property operators."""

    def _temporal(op):  # noqa: N805 - a factory run in the class body
        def rule(self, items):
            tok, bound, operand = items
            return ast.Temporal(op, (operand,), bound, _p(tok))
        return rule

    next = _temporal("X")
    eventually = _temporal("F")
    always = _temporal("G")
    del _temporal

    def _binary_temporal(op):  # noqa: N805
        def rule(self, items):
            left, _tok, bound, right = items
            return ast.Temporal(op, (left, right), bound, getattr(left, "pos", None) or _p(_tok))
        return rule

    until = _binary_temporal("U")
    weak_until = _binary_temporal("W")
    release = _binary_temporal("R")
    del _binary_temporal

    def time_bound(self, items):
        op, value = items
        return ast.TimeBound(str(op), value, None, _p(op))

    def interval_bound(self, items):
        return ast.TimeBound("[]", items[0], items[1], _p(items))

    def head_query(self, items):
        return ("=?", None, _p(items[0]))

    def head_minmax(self, items):
        word = str(items[-1])
        return (("min=?" if word.endswith("min") else "max=?"), None, _p(items[0]))

    def head_bound(self, items):
        return (str(items[1]), items[2], _p(items[0]))

    def old_filter(self, items):
        states, *words = items
        return (states, [str(w) for w in words])

    @staticmethod
    def _filtered(op: ast.Expr, bound, flt, pos) -> ast.Expr:
        """*op*, inside the invisible filter of ``[... {states}{min}{max}]`` if written."""
        if flt is None:
            return op
        states, words = flt
        if bound is not None:     # P~p[... {states}]: true in all of them
            fop = "forall"
        else:
            mn, mx = "min" in words, "max" in words
            fop = "range" if mn and mx else "min" if mn else "max" if mx else "first"
        return ast.FilterOp(fop, op, states, True, pos)

    def prob_op(self, items):
        (query, bound, pos), path, flt = items
        return self._filtered(ast.ProbOp(query, bound, path, pos), bound, flt, pos)

    # R{"name"}max=? [ ... ]: heads give (query, bound, reward structure, position)
    def reward_index(self, items):
        return items[0]

    def rhead_query(self, items):
        return ("=?", None, items[1], _p(items[0]))

    def rhead_minmax(self, items):
        word = str(items[2])
        return ("min=?" if word == "min" else "max=?", None, items[1], _p(items[0]))

    def rhead_word(self, items):
        return ("min=?" if str(items[0]).endswith("min") else "max=?", None, None, _p(items[0]))

    def rhead_bound(self, items):
        return (str(items[2]), items[3], items[1], _p(items[0]))

    def rb_total(self, items):
        return ast.RewardPath("C", pos=_p(items[0]))

    def rb_cumulative(self, items):
        return ast.RewardPath("C", steps=items[1], pos=_p(items[0]))

    def rb_cumulative_discount(self, items):
        return ast.RewardPath("C", steps=items[1], discount=items[3], pos=_p(items[0]))

    def rb_discount(self, items):
        return ast.RewardPath("C", discount=items[-1], pos=_p(items[0]))

    def rb_instant(self, items):
        return ast.RewardPath("I", steps=items[1], pos=_p(items[0]))

    def rb_reach(self, items):
        return ast.RewardPath("F", target=items[1], pos=_p(items[0]))

    def rb_longrun(self, items):
        return ast.RewardPath("S", pos=_p(items[0]))

    def reward_op(self, items):
        (query, bound, ref, pos), body, flt = items
        op = ast.RewardOp(query, bound, body, reward=ref, op="R", pos=pos)
        return self._filtered(op, bound, flt, pos)

    def time_head(self, items):
        word = str(items[0])
        query = "min=?" if word.endswith("min") else "max=?" if word.endswith("max") else "=?"
        return (query, _p(items[0]))

    def time_op(self, items):
        (query, pos), tok, path, flt = items
        op = ast.RewardOp(query, None, ast.RewardPath("F", target=path, pos=_p(tok)), op="T",
                          pos=pos)
        return self._filtered(op, None, flt, pos)

    def steady_op(self, items):
        (query, bound, pos), operand, flt = items
        return self._filtered(ast.LongRunOp(query, bound, operand, op="S", pos=pos), bound, flt,
                              pos)

    def lra_head(self, items):
        word = str(items[0])
        query = "min=?" if word.endswith("min") else "max=?" if word.endswith("max") else "=?"
        return (query, None, _p(items[0]))

    def lra_op(self, items):
        (query, bound, pos), operand, flt = items
        return self._filtered(ast.LongRunOp(query, bound, operand, op="LRA", pos=pos), bound,
                              flt, pos)

    # Storm's F^{rew{"r"}<=d}: a bound on the reward accumulated; F^{steps<=k}: a step bound
    def storm_bound(self, items):
        return items[0]

    def reward_bound(self, items):
        tok, ref, op, value = items
        return ast.TimeBound(str(op), value, None, _p(tok), reward=ref, rewarded=True)

    def steps_bound(self, items):
        _tok, op, value = items
        return ast.TimeBound(str(op), value, None, _p(_tok))

    def filter_op(self, items):
        tok, name, operand, states = items
        op = _FILTER_SYMBOLS.get(str(name), str(name))
        if op not in FILTER_OPS:
            raise _Fail(f"unknown filter operator {str(name)!r} (expected one of "
                        f"{', '.join(FILTER_OPS)})", _p(name))
        return ast.FilterOp(op, operand, states, False, _p(tok))

    def multi_op(self, items):
        tok, *objectives = items
        if len(objectives) == 1:
            return objectives[0]
        return ast.Unsupported("multi-objective queries (multi with several objectives)",
                               "double", _p(tok))

    def exists_op(self, items):
        return ast.PathQuant("E", items[1], _p(items[0]))

    def forall_op(self, items):
        return ast.PathQuant("A", items[1], _p(items[0]))

    @lark.v_args(meta=True)
    def property(self, meta, items):
        name, expr, _semi = items
        return ("property", None if name is None else str(name)[1:-1], expr, meta)

    def properties(self, items):
        return items


#: the message of a call of a function that is a temporal operator word (``F("a")``)
_CALL = re.compile(r"unknown function '([XFG]+)'")


def _failure_offset(exc: Exception, text: str) -> int | None:
    """Where in *text* parsing failed: the token not expected, or the end of the name
    of a function called ``F``, ``GF``, ... (Storm's ``F("a")``); None: elsewhere."""
    if isinstance(exc, lark.exceptions.VisitError) and isinstance(exc.orig_exc, _Fail):
        m = _CALL.match(str(exc.orig_exc))
        pos = exc.orig_exc.pos
        if m is None or pos is None:
            return None
        lines = text.split("\n")
        start = sum(len(x) + 1 for x in lines[:pos.line - 1]) + pos.column - 1
        return start + len(m.group(1)) if text.startswith(m.group(1), start) else None
    if isinstance(exc, lark.exceptions.UnexpectedToken) and exc.token.type != "$END":
        return exc.token.start_pos
    if isinstance(exc, lark.exceptions.UnexpectedCharacters):
        return exc.pos_in_stream
    return None


def _fails_at(text: str) -> int | None:
    """None if *text* parses as a property file, else where it fails (its length when
    not known)."""
    try:
        _PropsToAst().transform(_parser().parse(text, start="properties"))
    except (lark.exceptions.VisitError, lark.exceptions.LarkError) as exc:
        at = _failure_offset(exc, text)
        return len(text) if at is None else at
    return None


def _with_storm_hint(err: PrismError, text: str, at: int | None) -> PrismError:
    """*err*, with how to write the property for PRISM where Storm's grammar reads it."""
    hint = None if at is None else storm_hint(text, at, _fails_at)
    if hint is None:
        return err
    return PrismError(f"{err.message}; {hint}", source=err.source, line=err.line,
                      column=err.column, detail=err.detail)


_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def _property_text(text: str, start: int, end: int) -> str:
    src = _COMMENT.sub(" ", text[start:end])
    src = re.sub(r'^\s*"[^"\n]*"\s*:', "", src)      # the name
    src = src.strip()
    if src.endswith(";"):
        src = src[:-1]
    return " ".join(src.split())


def parse_properties(text: str, *, source: str = "<properties>") -> PropertyFile:
    """Parse the text of a property file.

    Raises
    ------
    PrismError
        For a syntax error (with line, column and a caret ``detail``), a second
        declaration of a name or a second property of one name.

    Examples
    --------
    >>> pf = parse_properties('const int k = 2;\\n"r": Pmax=? [ F<=k "goal" ];\\nP>=0.5 [ G F x=1 ]')
    >>> [(p.name, p.text) for p in pf.properties]
    [('r', 'Pmax=? [ F<=k "goal" ]'), (None, 'P>=0.5 [ G F x=1 ]')]
    """
    if not text.strip() or not _COMMENT.sub("", text).strip():
        raise PrismError("no properties (expected at least one property, e.g. "
                         "Pmax=? [ F \"goal\" ])", source=source, line=1)
    try:
        items = _PropsToAst().transform(_parser().parse(text, start="properties"))
    except lark.exceptions.VisitError as exc:
        if isinstance(exc.orig_exc, _Fail):
            raise _with_storm_hint(_located(exc.orig_exc, text, source), text,
                                   _failure_offset(exc, text)) from None
        raise
    except lark.exceptions.LarkError as exc:
        raise _with_storm_hint(_syntax_error(exc, text, source, "property file"), text,
                               _failure_offset(exc, text)) from None
    if not isinstance(items, list):
        items = [items]
    consts, formulas, labels, props = [], [], [], []
    seen: dict[str, ast.Pos | None] = {}
    names: dict[str, ast.Pos | None] = {}

    def clash(name: str, pos: ast.Pos | None, what: str) -> None:
        if name in seen:
            first = seen[name]
            raise error_at(f"a second declaration of {name!r} (the first is at line "
                           f"{first.line if first else '?'})", pos, source, text)
        seen[name] = pos

    for it in items:
        if isinstance(it, ast.Constant):
            clash(it.name, it.pos, "constant")
            consts.append(it)
        elif isinstance(it, ast.Formula):
            clash(it.name, it.pos, "formula")
            formulas.append(it)
        elif isinstance(it, ast.Label):
            clash('"' + it.name + '"', it.pos, "label")
            labels.append(it)
        else:
            _, name, expr, meta = it
            pos = ast.Pos(meta.line, meta.column)
            if name is not None:
                if name in names:
                    first = names[name]
                    raise error_at(f"a second property named {name!r} (the first is at line "
                                   f"{first.line if first else '?'})", pos, source, text)
                names[name] = pos
            props.append(Property(name, _property_text(text, meta.start_pos, meta.end_pos),
                                  expr, pos))
    if not props:
        raise PrismError("no properties (the file only declares constants, formulas or "
                         "labels; expected at least one property)", source=source)
    return PropertyFile(source, tuple(consts), tuple(formulas), tuple(labels), tuple(props), text)


def read_properties(path: str | os.PathLike[str], *, name: str | None = None) -> PropertyFile:
    """Parse the property file *path*."""
    src = name or os.fspath(path)
    return parse_properties(read_input_text(path, "property file", PrismError, src), source=src)


