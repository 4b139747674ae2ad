"""The ``"properties"`` of a JANI file as a PRISM property file (one checker for both).

:func:`read_properties` translates each property's expression into the property AST
of :mod:`ltlmdp.prism.props` (:class:`~ltlmdp.prism.ast.ProbOp`,
:class:`~ltlmdp.prism.ast.FilterOp`, :class:`~ltlmdp.prism.ast.Temporal`), so that
``ltlmdp check MODEL.jani --props MODEL.jani`` resolves and checks them as it does a
PRISM property file, with the same output:

- ``Pmin``/``Pmax`` around ``U``, ``F``, ``G``, ``W``, ``X`` (``step-bounds`` as step
  bounds), and ``P`` compared with a constant (``≥`` etc.): PRISM's ``Pmin=?``,
  ``P>=p`` ...;
- ``filter`` with ``min``, ``max``, ``sum``, ``avg``, ``count``, ``∀``, ``∃``,
  ``argmin``, ``argmax``; ``values`` over the initial states is PRISM's default filter
  (the value at the initial state, a range over several), over other states ``printall``;
  ``initial`` and ``deadlock`` are the labels ``"init"`` and ``"deadlock"``;
- identifiers: the model's global variables, its constants, and its transient Boolean
  variables as labels.

- ``Emin``/``Emax`` of a transient numeric variable (the reward structure of that name):
  PRISM's ``R{"exp"}min=? [ F reach ]``, or the total reward ``[ C ]`` without
  ``reach``; ``accumulate`` must take every part the variable has (``"steps"``: its
  values on edges, PRISM's action rewards; ``"exit"``: its values in locations, state
  rewards);
- ``Smin``/``Smax``: the long-run probability of a state formula (Storm's ``LRAmin=?``)
  or the long-run average of a reward variable (``R{"exp"}min=? [ S ]``).

- ``reward-bounds`` of one transient variable on ``F`` or ``U``, one end (``upper`` or
  ``lower``): Storm's ``F^{rew{"r"}<=d}`` / ``>=d``.

Kinds not supported are kept as :class:`~ltlmdp.prism.ast.Unsupported`, named per
property: expected rewards at instants (``step-instant``, ``time-instant``,
``reward-instants``) or of other expressions, ``time-bounds``, reward intervals and
several reward bounds. The path quantifiers ``∃``/``∀`` are PRISM's ``E``/``A``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from ltlmdp.errors import JaniError
from ltlmdp.jani.expressions import translate
from ltlmdp.jani.reader import load_json
from ltlmdp.prism import ast
from ltlmdp.prism.props.parse import Property, PropertyFile
from ltlmdp.util import did_you_mean

__all__ = ["read_properties", "properties_of"]

_FILTERS = {"min": "min", "max": "max", "sum": "sum", "avg": "avg", "count": "count",
            "∀": "forall", "∃": "exists", "argmin": "argmin", "argmax": "argmax",
            "values": "printall"}
_COMPARE = {"≥": ">=", "≤": "<=", ">": ">", "<": "<"}


class _Unsupported(Exception):
    def __init__(self, what: str, text: str | None = None) -> None:
        super().__init__(what)
        self.what = what
        self.text = text


def read_properties(path: str | os.PathLike[str], *, name: str | None = None,
                    constants: Mapping[str, Any] | None = None) -> PropertyFile:
    """The properties of the JANI file *path* (see the module docstring)."""
    src = name or str(path)
    return properties_of(load_json(path, src), source=src)


def properties_of(doc: Any, *, source: str = "<jani>") -> PropertyFile:
    """The properties of the JANI model *doc* (parsed JSON)."""
    if not isinstance(doc, dict):
        raise JaniError("expected an object (a JANI model)", source=source)
    names: dict[str, str] = {}     # identifier -> "var", "const", "label"
    for c in doc.get("constants", []) or []:
        if isinstance(c, dict) and isinstance(c.get("name"), str):
            names[c["name"]] = "const"
    numeric_transients = set()
    for v in doc.get("variables", []) or []:
        if isinstance(v, dict) and isinstance(v.get("name"), str):
            if v.get("transient"):
                t = v.get("type")
                if t == "bool":
                    names[v["name"]] = "label"
                else:
                    numeric_transients.add(v["name"])
            else:
                names[v["name"]] = "var"
    parts = _reward_parts(doc, numeric_transients)
    raw = doc.get("properties", [])
    if not isinstance(raw, list):
        raise JaniError("properties: expected a list of properties", source=source)
    out = []
    seen = set()
    for i, p in enumerate(raw):
        at = f"properties[{i}]"
        if not isinstance(p, dict):
            raise JaniError(f"{at}: expected an object, got {type(p).__name__}", source=source)
        pname = p.get("name")
        if not isinstance(pname, str) or not pname:
            raise JaniError(f"{at}: missing field 'name' (expected a name)", source=source)
        if pname in seen:
            raise JaniError(f"{at}: property {pname!r} is named twice", source=source)
        seen.add(pname)
        if "expression" not in p:
            raise JaniError(f"{at}: missing field 'expression' (expected an expression)",
                            source=source)
        try:
            e = _Translator(names, numeric_transients, source, parts).top(p["expression"],
                                                                           f"{at}.expression")
            text = str(e)
        except _Unsupported as exc:
            e = ast.Unsupported(exc.what, "double")
            text = exc.text or f"(JANI: {exc.what})"
        out.append(Property(pname, text, e, None))
    if not out:
        raise JaniError("properties: no properties (expected at least one)", source=source)
    return PropertyFile(source, (), (), (), tuple(out), "")


def _reward_parts(doc: dict, numeric: set[str]) -> dict[str, tuple[bool, bool]]:
    """Per transient numeric variable: is it assigned on an edge or a destination (a
    reward of the step), and given a value in a location (a reward of the state)?"""
    steps: set[str] = set()
    exits: set[str] = set()

    def refs(assignments) -> list[str]:
        return [a["ref"] for a in assignments or [] if isinstance(a, dict)
                and isinstance(a.get("ref"), str)]

    for aut in doc.get("automata", []) or []:
        if not isinstance(aut, dict):
            continue
        for loc in aut.get("locations", []) or []:
            if isinstance(loc, dict):
                exits.update(refs(loc.get("transient-values")))
        for edge in aut.get("edges", []) or []:
            if not isinstance(edge, dict):
                continue
            steps.update(refs(edge.get("assignments")))
            for d in edge.get("destinations", []) or []:
                if isinstance(d, dict):
                    steps.update(refs(d.get("assignments")))
    return {v: (v in steps, v in exits) for v in numeric}


class _Translator:
    def __init__(self, names: Mapping[str, str], numeric: set[str], source: str,
                 parts: Mapping[str, tuple[bool, bool]] | None = None) -> None:
        self.names = names
        self.numeric = numeric
        self.source = source
        self.parts = parts or {}    # transient variable -> (assigned on edges, in locations)

    def fail(self, message: str, at: str) -> JaniError:
        return JaniError(f"{at}: {message}", source=self.source)

    def name(self, n: str, at: str) -> ast.Expr:
        kind = self.names.get(n)
        if kind == "label":
            return ast.LabelRef(n)
        if kind in ("var", "const"):
            return ast.Ident(n)
        if n in self.numeric:
            raise _Unsupported(f"a transient numeric variable ({n!r}) outside a reward operator")
        raise self.fail(f"unknown identifier {n!r}{did_you_mean(n, list(self.names))} (a "
                        "property may use the global variables, the constants and the transient "
                        "Boolean variables)", at)

    def top(self, j: Any, at: str) -> ast.Expr:
        return translate(j, at, self.name, None, self.source, self.special)

    def special(self, x: dict, at: str, tr) -> ast.Expr | None:
        op = x["op"]

        def arg(key: str, how=tr) -> Any:
            if key not in x:
                raise self.fail(f"missing field {key!r} of operator {op!r}", at)
            return how(x[key], f"{at}.{key}")

        if op == "filter":
            fun = x.get("fun")
            if fun not in _FILTERS:
                raise self.fail(f"unknown filter function {fun!r} (expected one of "
                                f"{', '.join(_FILTERS)})", f"{at}.fun")
            values = arg("values")
            states = arg("states")
            if fun == "values" and isinstance(states, ast.LabelRef) and states.name == "init":
                return values             # PRISM's default filter: the value at the initial states
            return ast.FilterOp(_FILTERS[fun], values, states)
        if op == "initial":
            return ast.LabelRef("init")
        if op == "deadlock":
            return ast.LabelRef("deadlock")
        if op in ("Pmin", "Pmax"):
            return ast.ProbOp("min=?" if op == "Pmin" else "max=?", None, arg("exp", self.path))
        if op in ("Emin", "Emax"):
            return self.expected(x, at, "min=?" if op == "Emin" else "max=?")
        if op in ("Smin", "Smax"):
            query = "min=?" if op == "Smin" else "max=?"
            exp = x.get("exp")
            if isinstance(exp, str) and exp in self.numeric:   # a long-run average reward
                self.reward_parts(exp, x.get("accumulate", ["steps", "exit"]), f"{at}.accumulate")
                return ast.RewardOp(query, None, ast.RewardPath("S"), ast.LabelRef(exp))
            if "exp" not in x:
                raise self.fail("missing field 'exp' of operator " + repr(op), at)
            return ast.LongRunOp(query, None, self.top(exp, f"{at}.exp"), op="LRA")
        if op in ("∃", "∀"):
            if "exp" not in x:
                raise self.fail(f"missing field 'exp' of operator {op!r}", at)
            return ast.PathQuant("E" if op == "∃" else "A", self.path(x["exp"], f"{at}.exp"))
        if op in ("U", "F", "G", "W", "R", "X"):
            raise self.fail(f"the path operator {op!r} outside Pmin/Pmax", at)
        if op in _COMPARE:
            a, b = x.get("left"), x.get("right")
            for p_, bound, rel in ((a, b, _COMPARE[op]), (b, a, _FLIP[_COMPARE[op]])):
                if isinstance(p_, dict) and p_.get("op") in ("Pmin", "Pmax"):
                    side = "left" if p_ is a else "right"
                    inner = self.special(p_, f"{at}.{side}", tr)
                    other = "right" if side == "left" else "left"
                    return ast.ProbOp(rel, tr(bound, f"{at}.{other}"), inner.path)  # type: ignore[union-attr]
            return None
        return None

    def expected(self, x: dict, at: str, query: str) -> ast.Expr:
        """``Emin``/``Emax``: PRISM's ``R{"exp"}min=?`` of ``F reach`` (or of the total
        reward ``C`` without ``reach``), the reward structure of the transient variable
        *exp*."""
        rew = x.get("exp")
        for key, what in (("step-instant", "expected rewards at a step instant"),
                          ("time-instant", "expected rewards at a time instant"),
                          ("reward-instants", "expected rewards at reward instants")):
            if key in x:
                raise _Unsupported(what)
        if not (isinstance(rew, str) and rew in self.numeric):
            raise _Unsupported("an expected value of an expression other than a transient "
                               "numeric variable (a reward structure)")
        self.reward_parts(rew, x.get("accumulate"), f"{at}.accumulate")
        if "reach" in x:
            return ast.RewardOp(query, None, ast.RewardPath("F", self.top(x["reach"], f"{at}.reach")),
                                ast.LabelRef(rew))
        return ast.RewardOp(query, None, ast.RewardPath("C"), ast.LabelRef(rew))

    def reward_parts(self, rew: str, accumulate: Any, at: str) -> None:
        """Check that *accumulate* takes every part the variable *rew* has: its values on
        edges (``"steps"``: PRISM's action rewards) and in locations (``"exit"``: its state
        rewards); the reward structure of *rew* has both, so one left out cannot be told
        apart."""
        if not isinstance(accumulate, list) or not accumulate or any(
                a not in ("steps", "exit", "time") for a in accumulate):
            raise self.fail('expected a non-empty list of "steps", "exit" or "time"', at)
        steps, exits = self.parts.get(rew, (False, False))
        if (steps and "steps" not in accumulate) or (exits and "exit" not in accumulate):
            left = "steps" if steps and "steps" not in accumulate else "exit"
            raise _Unsupported(f"rewards accumulated without {left!r} of the variable {rew!r}, "
                               f"which has such values")

    def path(self, j: Any, at: str) -> ast.Expr:
        """A path formula: ``U``, ``W``, ``F``, ``G``, ``X`` over state formulas."""
        if not isinstance(j, dict) or j.get("op") not in ("U", "W", "F", "G", "X", "R"):
            return self.top(j, at)          # a state formula as a path formula
        op = j["op"]
        for key, what in (("time-bounds", "time-bounded operators (time-bounds)"),
                          ("reward-instants", "reward instants")):
            if key in j:
                raise _Unsupported(what)
        bound = None
        if "step-bounds" in j:
            bound = self.step_bound(j["step-bounds"], f"{at}.step-bounds")
        if "reward-bounds" in j:
            if bound is not None or op not in ("F", "U"):
                raise _Unsupported("reward-bounded operators (reward-bounds) beside step bounds "
                                   "or on an operator other than F and U")
            bound = self.reward_bound(j["reward-bounds"], f"{at}.reward-bounds")
        if op in ("F", "G", "X"):
            if "exp" not in j:
                raise self.fail(f"missing field 'exp' of operator {op!r}", at)
            return ast.Temporal(op, (self.path(j["exp"], f"{at}.exp"),), bound)
        for key in ("left", "right"):
            if key not in j:
                raise self.fail(f"missing field {key!r} of operator {op!r}", at)
        return ast.Temporal(op, (self.path(j["left"], f"{at}.left"),
                                 self.path(j["right"], f"{at}.right")), bound)

    def reward_bound(self, bounds: Any, at: str) -> ast.TimeBound:
        """One bound on the reward of a transient variable: Storm's ``F^{rew{"r"}<=d}``
        (upper) or ``>=d`` (lower); several bounds, or both ends, are not supported."""
        if not isinstance(bounds, list) or len(bounds) != 1 or not isinstance(bounds[0], dict):
            raise _Unsupported("reward-bounded operators (reward-bounds) with several bounds")
        rb = bounds[0]
        rew = rb.get("exp")
        if not (isinstance(rew, str) and rew in self.numeric):
            raise _Unsupported("a reward bound on an expression other than a transient numeric "
                               "variable")
        self.reward_parts(rew, rb.get("accumulate"), f"{at}[0].accumulate")
        b = rb.get("bounds")
        if not isinstance(b, dict):
            raise self.fail("expected an object with \"lower\" or \"upper\"", f"{at}[0].bounds")
        lo, hi = b.get("lower"), b.get("upper")
        if (lo is None) == (hi is None):
            raise _Unsupported("a reward interval (both \"lower\" and \"upper\")" if lo is not None
                               else "a reward bound without \"lower\" or \"upper\"")
        if hi is not None:
            rel = "<" if b.get("upper-exclusive") else "<="
            value = self.top(hi, f"{at}[0].bounds.upper")
        else:
            rel = ">" if b.get("lower-exclusive") else ">="
            value = self.top(lo, f"{at}[0].bounds.lower")
        return ast.TimeBound(rel, value, reward=ast.LabelRef(rew), rewarded=True)

    def step_bound(self, b: Any, at: str) -> ast.TimeBound:
        if not isinstance(b, dict):
            raise self.fail("expected an object with \"lower\" and/or \"upper\"", at)
        lo, hi = b.get("lower"), b.get("upper")
        lx, hx = bool(b.get("lower-exclusive")), bool(b.get("upper-exclusive"))
        if lo is None and hi is None:
            raise self.fail("expected \"lower\" and/or \"upper\"", at)
        if lo is not None and hi is not None:
            if lx or hx:
                raise _Unsupported("a step interval with an exclusive end")
            return ast.TimeBound("[]", self.top(lo, f"{at}.lower"), self.top(hi, f"{at}.upper"))
        if hi is not None:
            return ast.TimeBound("<" if hx else "<=", self.top(hi, f"{at}.upper"))
        return ast.TimeBound(">" if lx else ">=", self.top(lo, f"{at}.lower"))


_FLIP = {">=": "<=", "<=": ">=", ">": "<", "<": ">"}
