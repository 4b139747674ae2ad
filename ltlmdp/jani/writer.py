"""A checked PRISM program as a JANI model (``ltlmdp convert model.prism model.jani``).

:func:`to_jani` gives the JSON object, :func:`write_jani` writes it. The translation
is the plain one (as PRISM's and Storm's exporters do it):

- every variable is a global variable of its range and initial value (with
  ``init...endinit``: none, and the expression as ``restrict-initial``); constants are
  already substituted in a checked program;
- each module is an automaton with one location ``l``; each command an edge (silent
  for ``[]``), each update a destination;
- each action a synchronisation vector over the modules whose alphabet has it, with
  the action as result;
- each label a transient Boolean variable (``label_`` prefixed if the name is a
  variable's), set in the first automaton's location; each reward structure a
  transient real variable: its state rewards set in that location, its action
  rewards assigned on the destinations of the edges of the first module with the
  action (of every edge of the first module for the unlabelled items).

The expressions use the ``derived-operators`` feature (``⇒``, ``>``, ``≥``, ``min``,
``max``).
"""

from __future__ import annotations

import json
import os
from typing import Any

from ltlmdp.prism import ast
from ltlmdp.prism.program import Program
from ltlmdp.util import atomic_output

__all__ = ["to_jani", "write_jani"]

_BIN = {"&": "∧", "|": "∨", "=>": "⇒", "=": "=", "!=": "≠", "<": "<", "<=": "≤", ">": ">",
        ">=": "≥", "+": "+", "-": "-", "*": "*", "/": "/", "^": "pow"}


def expression(e: ast.Expr) -> Any:
    """The JANI expression of the PRISM expression *e* (over variables, no constants)."""
    if isinstance(e, ast.Literal):
        return e.value
    if isinstance(e, ast.Ident):
        return e.name
    if isinstance(e, ast.Unary):
        if e.op == "!":
            return {"op": "¬", "exp": expression(e.operand)}
        return {"op": "-", "left": 0, "right": expression(e.operand)}
    if isinstance(e, ast.Binary):
        if e.op == "<=>":
            return {"op": "=", "left": expression(e.left), "right": expression(e.right)}
        return {"op": _BIN[e.op], "left": expression(e.left), "right": expression(e.right)}
    if isinstance(e, ast.Ite):
        return {"op": "ite", "if": expression(e.cond), "then": expression(e.then),
                "else": expression(e.other)}
    if isinstance(e, ast.Call):
        args = [expression(a) for a in e.args]
        if e.name in ("floor", "ceil"):
            return {"op": e.name, "exp": args[0]}
        if e.name == "round":
            return {"op": "floor", "exp": {"op": "+", "left": args[0], "right": 0.5}}
        if e.name in ("min", "max"):
            out = args[0]
            for a in args[1:]:
                out = {"op": e.name, "left": out, "right": a}
            return out
        op = {"pow": "pow", "mod": "%", "log": "log"}[e.name]
        return {"op": op, "left": args[0], "right": args[1]}
    raise TypeError(f"not a model expression: {e!r}")


def _sum(items: list[Any]) -> Any:
    out = items[0]
    for x in items[1:]:
        out = {"op": "+", "left": out, "right": x}
    return out


def to_jani(program: Program, name: str = "model") -> dict:
    """The JANI model (a JSON object) of the checked *program*."""
    p = program
    names = {v.name for v in p.variables}
    variables = []
    for v in p.variables:
        t: Any = "bool" if v.is_bool else {"kind": "bounded", "base": "int", "lower-bound": v.low,
                                           "upper-bound": v.high}
        d: dict[str, Any] = {"name": v.name, "type": t}
        if p.init is None:
            d["initial-value"] = bool(v.init) if v.is_bool else v.init
        variables.append(d)
    transient_values = []
    for lab, e in p.labels.items():
        vn = lab if lab not in names else f"label_{lab}"
        while vn in names:
            vn += "_"
        names.add(vn)
        variables.append({"name": vn, "type": "bool", "transient": True, "initial-value": False})
        transient_values.append({"ref": vn, "value": expression(e)})
    reward_vars: dict[str, str] = {}
    for rm in p.rewards:
        vn = rm.name or "reward"
        while vn in names:
            vn += "_"
        names.add(vn)
        reward_vars[rm.name] = vn
        variables.append({"name": vn, "type": "real", "transient": True, "initial-value": 0.0})
        if rm.state_items:
            transient_values.append({"ref": vn, "value": _sum([
                {"op": "ite", "if": expression(g), "then": expression(val), "else": 0}
                for g, val, _ in rm.state_items])})
    # action rewards: on the edges of the first module with the action (or of module 0)
    first_with = {a: next(i for i, al in enumerate(p.alphabets) if a in al) for a in p.actions}
    automata = []
    for mi, mod in enumerate(p.modules):
        edges = []
        for c in p.commands:
            if c.module != mi:
                continue
            extra = []
            if c.action is None or first_with[c.action] == mi:
                for rm in p.rewards:
                    terms = [{"op": "ite", "if": expression(g), "then": expression(val), "else": 0}
                             for a, g, val, _ in rm.action_items if a == c.action]
                    if terms:
                        extra.append({"ref": reward_vars[rm.name], "value": _sum(terms)})
            dests = []
            for u in c.updates:
                assigns = [{"ref": p.variables[var].name, "value": expression(e)}
                           for var, e, _ in u.assignments]
                dests.append({"location": "l", "probability": {"exp": expression(u.prob)},
                              "assignments": assigns + extra})
            edge: dict[str, Any] = {"location": "l", "guard": {"exp": expression(c.guard)},
                                    "destinations": dests}
            if c.action is not None:
                edge["action"] = c.action
            edges.append(edge)
        loc: dict[str, Any] = {"name": "l"}
        if mi == 0 and transient_values:
            loc["transient-values"] = transient_values
        automata.append({"name": mod, "locations": [loc], "initial-locations": ["l"],
                         "edges": edges})
    doc: dict[str, Any] = {
        "jani-version": 1, "name": name, "type": p.kind, "features": ["derived-operators"],
        "actions": [{"name": a} for a in p.actions], "constants": [], "variables": variables,
        "automata": automata,
        "system": {"elements": [{"automaton": m} for m in p.modules],
                   "syncs": [{"synchronise": [a if a in al else None for al in p.alphabets],
                              "result": a} for a in p.actions]},
        "properties": [],
    }
    if p.init is not None:
        doc["restrict-initial"] = {"exp": expression(p.init)}
    return doc


def write_jani(program: Program, path: str | os.PathLike[str]) -> None:
    """Write *program* as a JANI file (a temporary file renamed, no partial file)."""
    doc = to_jani(program, name=os.path.splitext(os.path.basename(os.fspath(path)))[0])
    text = json.dumps(doc, ensure_ascii=False, indent=1)
    with atomic_output(path, "w") as fh:
        fh.write(text + "\n")
