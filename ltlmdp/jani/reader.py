"""A JANI model file (jani-spec.org) to a checked program, ready for the explorer.

:func:`read_program` parses the JSON (a UTF-8 byte-order mark is allowed), checks it
and translates it into a :class:`JaniProgram`: the same checked form a PRISM
program has (:class:`ltlmdp.prism.program.Program`), with the JSON path of every
construct kept, so that its state generator (:mod:`ltlmdp.jani.generator`) and
every error name the construct as ``automata[0].edges[3].destinations[1]``.

The translation:

- constants: evaluated by PRISM's constants table (``--const`` gives the undefined
  ones); ``int``, ``bool``, ``real`` and bounded types;
- variables: global ones, then each automaton's local ones (named ``AUTOMATON.x``
  when the name is also used elsewhere); bounded ``int`` and ``bool``;
  transient variables (any of ``bool``/``int``/``real``) are no state: their value
  in a state is the one its location's ``transient-values`` give (else the initial
  value), and they become labels (Boolean ones) and reward structures (numeric ones);
- an automaton with more than one location gets a location variable
  (``AUTOMATON.location``, the index of the location in the file);
- an edge is a command of its automaton: its guard (and its source location), its
  destinations the command's updates; assignments are applied in the order of their
  ``index`` (each group sees the values the groups before it wrote);
- ``system``: the silent edges (no ``action``) of every automaton interleave; each
  synchronisation vector is an action (named by its ``result``) in which every
  automaton it names takes part with its edges of the named action; an edge whose
  action no vector names is never taken;
- initial states: every variable's initial value (all values of its range if it
  has none), the initial locations, and ``restrict-initial``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ltlmdp.errors import FormatError, InputFileNotFound, JaniError
from ltlmdp.prism import ast
from ltlmdp.prism.compile import EvalError, ExprTypeError, fold, typecheck
from ltlmdp.prism.passes import constants as constant_table
from ltlmdp.prism.program import CheckedCommand, CheckedUpdate, Program, RewardModel, Var
from ltlmdp.jani.expressions import _kind, identifiers_of, translate
from ltlmdp.util import did_you_mean

__all__ = ["JaniProgram", "read_program", "parse_program", "load_json", "SUPPORTED_FEATURES",
           "MODEL_TYPES"]

#: the ``features`` a file may declare
SUPPORTED_FEATURES = ("derived-operators", "state-exit-rewards")
#: the model types read
MODEL_TYPES = ("dtmc", "mdp")


@dataclass(frozen=True)
class Transient:
    """A transient variable: its type, initial value and the JSON path of its declaration."""

    name: str
    type: str                # "bool", "int", "double"
    init: ast.Expr
    path: str
    value: ast.Expr | None = None    # its value in a state (locations' transient-values), folded


@dataclass(frozen=True)
class JaniProgram(Program):
    """A checked JANI model: a :class:`~ltlmdp.prism.program.Program` whose positions index
    ``paths`` (JSON paths), plus what its properties need."""

    paths: tuple[str, ...] = field(default=(), repr=False)
    #: the file's ``properties`` (JSON) and their path
    properties: tuple[Any, ...] = field(default=(), repr=False)
    #: identifier in the file's global scope -> the program's variable name
    global_names: Mapping[str, str] = field(default_factory=dict, repr=False)
    transients: Mapping[str, Transient] = field(default_factory=dict, repr=False)
    #: per command, its choice's name for a silent edge (``AUTOMATON:EDGE``)
    edge_names: tuple[str, ...] = field(default=(), repr=False)
    #: per action (synchronisation vector), the name its choices carry: the vector's result
    #: (``actions`` are unique: a result of several vectors gets primes there)
    action_results: tuple[str, ...] = field(default=(), repr=False)

    def path(self, pos: ast.Pos | None) -> str | None:
        if pos is None or not 1 <= pos.line <= len(self.paths):
            return None
        return self.paths[pos.line - 1]

    def error(self, message: str, pos: ast.Pos | None, detail: str | None = None) -> JaniError:
        """A :class:`JaniError` naming the JSON path of *pos*."""
        p = self.path(pos)
        return JaniError(f"{p}: {message}" if p else message, source=self.source, detail=detail)


def load_json(path: str | os.PathLike[str], name: str | None = None) -> Any:
    """The JSON value of the file *path* (a UTF-8 byte-order mark allowed)."""
    src = name or str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputFileNotFound("no such file (expected a JANI model file)", source=src) from None
    except OSError as exc:
        raise FormatError(f"cannot read the file: {exc.strerror}", source=src) from None
    return parse_json(data, src)


def parse_json(data: bytes | str, source: str) -> Any:
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            line = data[: exc.start].count(b"\n") + 1
            raise JaniError("not UTF-8 text (expected a JANI model file)", source=source,
                            line=line) from None
    else:
        text = data[1:] if data.startswith("\ufeff") else data
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise JaniError(f"not JSON: {exc.msg} (expected a JANI model file)", source=source,
                        line=exc.lineno, column=exc.colno) from None
    except RecursionError:
        raise JaniError("JSON nested too deeply", source=source) from None


def read_program(path: str | os.PathLike[str], constants: Mapping[str, Any] | None = None, *,
                 name: str | None = None) -> JaniProgram:
    """Read and check the JANI file *path* with the values of its undefined *constants*."""
    src = name or str(path)
    return parse_program(load_json(path, src), constants, source=src)


_TYPES = {"int": "int", "bool": "bool", "real": "double"}


class _Reader:
    def __init__(self, doc: Any, source: str, given: Mapping[str, Any]) -> None:
        self.doc = doc
        self.source = source
        self.given = dict(given)
        self.paths: list[str] = []

    # ------------------------------------------------------------ JSON access
    def fail(self, message: str, at: str) -> JaniError:
        return JaniError(f"{at}: {message}" if at else message, source=self.source)

    def pos(self, at: str) -> ast.Pos:
        self.paths.append(at)
        return ast.Pos(len(self.paths), 0)

    def obj(self, x: Any, at: str) -> dict:
        if not isinstance(x, dict):
            raise self.fail(f"expected an object, got {_kind(x)}", at)
        return x

    def get(self, o: dict, key: str, at: str, kind: type | tuple[type, ...], want: str,
            default: Any = ...) -> Any:
        if key not in o:
            if default is not ...:
                return default
            raise self.fail(f"missing field {key!r} (expected {want})", at)
        v = o[key]
        bad = not isinstance(v, kind) or (isinstance(v, bool) and bool not in (
            kind if isinstance(kind, tuple) else (kind,)))
        if bad:
            raise self.fail(f"expected {want}, got {_kind(v)}", f"{at}.{key}" if at else key)
        return v

    def name_of(self, o: dict, at: str) -> str:
        n = self.get(o, "name", at, str, "a name")
        if not n:
            raise self.fail("empty name", f"{at}.name")
        return n

    # ------------------------------------------------------------ expressions
    def expr(self, j: Any, at: str, scope: Mapping[str, str]) -> ast.Expr:
        """The AST of *j* at *at*, identifiers mapped by *scope* (JANI name -> program name)."""
        p = self.pos(at)

        def name(n: str, where: str) -> ast.Expr:
            if n in scope:
                return ast.Ident(scope[n], p)
            raise self.fail(f"unknown identifier {n!r}{did_you_mean(n, scope)}", where)

        return translate(j, at, name, p, self.source)

    def wrapped(self, o: dict, key: str, at: str, scope: Mapping[str, str],
                default: ast.Expr) -> ast.Expr:
        """A guard or probability: ``{"exp": E}`` (``comment`` allowed), or *default*."""
        if key not in o:
            return default
        w = self.obj(o[key], f"{at}.{key}")
        if "exp" not in w:
            raise self.fail("missing field 'exp' (expected an expression)", f"{at}.{key}")
        return self.expr(w["exp"], f"{at}.{key}.exp", scope)

    def resolve(self, e: ast.Expr, want: str, what: str, var_types: Mapping[str, str]) -> ast.Expr:
        """*e* with constants substituted, type-checked (bool / number / int) and folded."""
        e = constant_table.substitute(e, self.values)
        try:
            typ = typecheck(e, var_types)
        except ExprTypeError as exc:
            raise self.error(f"{exc.message} (in {what})", exc.pos or e.pos) from None
        if want == "bool" and typ != "bool":
            raise self.error(f"{what} must be a Boolean, but {str(e)!r} is a number", e.pos)
        if want in ("number", "int", "double") and typ == "bool":
            raise self.error(f"{what} must be a number, but {str(e)!r} is a Boolean", e.pos)
        if want == "int" and typ == "double":
            raise self.error(f"{what} must be an integer, but {str(e)!r} is a real", e.pos)
        try:
            return fold(e, var_types)
        except EvalError as exc:
            raise self.error(f"{exc.message} (in {what})", exc.pos or e.pos) from None

    def error(self, message: str, pos: ast.Pos | None) -> JaniError:
        if pos is not None and 1 <= pos.line <= len(self.paths):
            return self.fail(message, self.paths[pos.line - 1])
        return self.fail(message, "")

    def constant_value(self, e: ast.Expr, want: str, what: str) -> Any:
        out = self.resolve(e, want, what, {})
        if not isinstance(out, ast.Literal):
            raise self.error(f"{what} must be a constant expression", e.pos)
        return out.value

    # ------------------------------------------------------------------ read
    def read(self) -> JaniProgram:
        doc = self.obj(self.doc, "")
        for key in ("jani-version", "automata", "system"):
            if key not in doc:
                raise self.fail(f"missing field {key!r} (expected a JANI model: an object with "
                                "\"jani-version\", \"type\", \"automata\" and \"system\")", "")
        feats = self.get(doc, "features", "", list, "a list of feature names", [])
        for i, f in enumerate(feats):
            if f not in SUPPORTED_FEATURES:
                raise self.fail(f"the feature {f!r} is not supported (supported: "
                                f"{', '.join(SUPPORTED_FEATURES)})", f"features[{i}]")
        kind = self.get(doc, "type", "", str, "a model type")
        if kind not in MODEL_TYPES:
            raise self.fail(f"the model type {kind!r} is not supported (expected "
                            f"{' or '.join(MODEL_TYPES)})", "type")
        self.kind = kind
        actions = self.get(doc, "actions", "", list, "a list of actions", [])
        self.actions: list[str] = []
        for i, a in enumerate(actions):
            a = self.obj(a, f"actions[{i}]")
            n = self.name_of(a, f"actions[{i}]")
            if n in self.actions:
                raise self.fail(f"action {n!r} is declared twice", f"actions[{i}]")
            self.actions.append(n)
        self.read_constants(doc)
        self.read_variables(doc)
        return self.read_system(doc)

    def read_type(self, t: Any, at: str, what: str) -> tuple[str, Any, Any]:
        """(``int``/``bool``/``double``, lower bound, upper bound) of a JANI type."""
        if isinstance(t, str):
            if t in _TYPES:
                return _TYPES[t], None, None
            raise self.fail(f"the type {t!r} of {what} is not supported (expected bool, int, real "
                            "or a bounded int)", at)
        t = self.obj(t, at)
        k = self.get(t, "kind", at, str, "\"bounded\"")
        if k != "bounded":
            raise self.fail(f"the type kind {k!r} of {what} is not supported (expected "
                            "\"bounded\")", f"{at}.kind")
        base = self.get(t, "base", at, str, "\"int\" or \"real\"")
        if base not in ("int", "real"):
            raise self.fail(f"the bounded base type {base!r} (expected int or real)", f"{at}.base")
        return _TYPES[base], t.get("lower-bound"), t.get("upper-bound")

    def read_constants(self, doc: dict) -> None:
        decls = []
        self.const_types: dict[str, str] = {}
        scope: dict[str, str] = {}
        raw = self.get(doc, "constants", "", list, "a list of constants", [])
        for i, c in enumerate(raw):
            at = f"constants[{i}]"
            c = self.obj(c, at)
            n = self.name_of(c, at)
            if n in scope:
                raise self.fail(f"constant {n!r} is declared twice", at)
            typ, _, _ = self.read_type(c.get("type"), f"{at}.type", f"constant {n!r}") \
                if "type" in c else (None, None, None)
            if typ is None:
                raise self.fail("missing field 'type' (expected a type)", at)
            scope[n] = n
            self.const_types[n] = typ
            decls.append((n, typ, c, at))
        for n, typ, c, at in decls:
            if n in self.given and "value" in c:
                raise self.fail(f"--const {n}: the model already defines {n!r} (at {at}.value)", "")
        out = []
        for n, typ, c, at in decls:
            val = self.expr(c["value"], f"{at}.value", scope) if "value" in c else None
            out.append(ast.Constant(n, typ, val, self.pos(at)))
        self.const_decls = out
        self.values = constant_table.evaluate(out, self.given, owner="model", fail=self.error,
                                              source=self.source)

    def read_variables(self, doc: dict) -> None:
        """Declarations of the global and local variables (their names and JSON)."""
        self.autos = self.get(doc, "automata", "", list, "a list of automata")
        if not self.autos:
            raise self.fail("no automata (expected at least one)", "automata")
        self.decls: list[tuple[str, str | None, dict, str]] = []   # (JANI name, automaton, json, path)
        count: dict[str, int] = {}
        for i, v in enumerate(self.get(doc, "variables", "", list, "a list of variables", [])):
            at = f"variables[{i}]"
            v = self.obj(v, at)
            n = self.name_of(v, at)
            if n in self.values:
                raise self.fail(f"variable {n!r} has the name of a constant", at)
            if any(d[0] == n and d[1] is None for d in self.decls):
                raise self.fail(f"variable {n!r} is declared twice", at)
            self.decls.append((n, None, v, at))
            count[n] = count.get(n, 0) + 1
        self.auto_names: list[str] = []
        for ai, a in enumerate(self.autos):
            at = f"automata[{ai}]"
            a = self.obj(a, at)
            an = self.name_of(a, at)
            if an in self.auto_names:
                raise self.fail(f"automaton {an!r} is declared twice", at)
            self.auto_names.append(an)
            seen = set()
            for i, v in enumerate(self.get(a, "variables", at, list, "a list of variables", [])):
                vat = f"{at}.variables[{i}]"
                v = self.obj(v, vat)
                n = self.name_of(v, vat)
                if n in seen:
                    raise self.fail(f"variable {n!r} is declared twice in automaton {an!r}", vat)
                if any(d[0] == n and d[1] is None for d in self.decls):
                    raise self.fail(f"local variable {n!r} has the name of a global variable", vat)
                if n in self.values:
                    raise self.fail(f"variable {n!r} has the name of a constant", vat)
                seen.add(n)
                self.decls.append((n, an, v, vat))
                count[n] = count.get(n, 0) + 1
        self.count = count

    # ---------------------------------------------------------------- system
    def read_system(self, doc: dict) -> JaniProgram:
        system = self.obj(doc["system"], "system")
        elements = self.get(system, "elements", "system", list, "a list of automaton instances")
        if not elements:
            raise self.fail("no elements (expected at least one automaton)", "system.elements")
        used: list[int] = []
        for i, el in enumerate(elements):
            at = f"system.elements[{i}]"
            el = self.obj(el, at)
            an = self.get(el, "automaton", at, str, "an automaton name")
            if an not in self.auto_names:
                raise self.fail(f"unknown automaton {an!r}{did_you_mean(an, self.auto_names)}",
                                f"{at}.automaton")
            if self.auto_names.index(an) in used:
                raise self.fail(f"automaton {an!r} is used twice (not supported)", f"{at}.automaton")
            if el.get("input-enable"):
                raise self.fail("input-enable is not supported", f"{at}.input-enable")
            used.append(self.auto_names.index(an))
        # names: a local variable is AUTOMATON.x if x is declared more than once
        taken: set[str] = set(self.values)
        var_name: dict[tuple[str | None, str], str] = {}
        for n, an, _, _ in self.decls:
            full = n if an is None or self.count[n] == 1 else f"{an}.{n}"
            var_name[(an, n)] = full
            taken.add(full)
        variables: list[Var] = []
        transients: dict[str, Transient] = {}
        var_types: dict[str, str] = {}
        inits: list[tuple[int, ast.Expr | None]] = []
        has_free = False
        for n, an, v, at in self.decls:
            if an is not None and self.auto_names.index(an) not in used:
                continue
            full = var_name[(an, n)]
            typ, lo_j, hi_j = self.read_type(v.get("type"), f"{at}.type", f"variable {n!r}") \
                if "type" in v else (None, None, None)
            if typ is None:
                raise self.fail("missing field 'type' (expected a type)", at)
            transient = self.get(v, "transient", at, bool, "true or false", False)
            scope = self.const_scope()
            if transient:
                if "initial-value" not in v:
                    raise self.fail(f"transient variable {n!r} has no initial value (expected "
                                    "\"initial-value\")", at)
                init = self.resolve(self.expr(v["initial-value"], f"{at}.initial-value", scope),
                                    "bool" if typ == "bool" else "number",
                                    f"the initial value of {n!r}", {})
                transients[full] = Transient(full, typ, init, at)
                continue
            if typ == "double":
                raise self.fail(f"variable {n!r} is a non-transient real (not supported; only "
                                "transient reals, as rewards, are)", f"{at}.type")
            if typ == "int" and (lo_j is None or hi_j is None):
                raise self.fail(f"variable {n!r} is an unbounded int (not supported; expected "
                                "a bounded int with \"lower-bound\" and \"upper-bound\")", f"{at}.type")
            if typ == "bool":
                lo, hi = 0, 1
            else:
                lo = self.constant_value(self.expr(lo_j, f"{at}.type.lower-bound", scope), "int",
                                         f"the lower bound of {n!r}")
                hi = self.constant_value(self.expr(hi_j, f"{at}.type.upper-bound", scope), "int",
                                         f"the upper bound of {n!r}")
                if lo > hi:
                    raise self.fail(f"variable {n!r} has the empty range [{lo}..{hi}]", f"{at}.type")
            init = None
            if "initial-value" in v:
                iv = self.constant_value(self.expr(v["initial-value"], f"{at}.initial-value", scope),
                                         "bool" if typ == "bool" else "int",
                                         f"the initial value of {n!r}")
                init = int(iv)
                if not lo <= init <= hi:
                    raise self.fail(f"the initial value {init} of {n!r} is outside its range "
                                    f"[{lo}..{hi}]", f"{at}.initial-value")
            else:
                has_free = True
            variables.append(Var(full, len(variables), lo, hi, init, typ == "bool", an, self.pos(at)))
            var_types[full] = typ
        # location variables, locations and their transient values
        autos = []
        for ai in used:
            at = f"automata[{ai}]"
            a = self.autos[ai]
            an = self.auto_names[ai]
            locs = self.get(a, "locations", at, list, "a list of locations")
            if not locs:
                raise self.fail("no locations (expected at least one)", f"{at}.locations")
            lnames: list[str] = []
            for li, loc in enumerate(locs):
                loc = self.obj(loc, f"{at}.locations[{li}]")
                ln = self.name_of(loc, f"{at}.locations[{li}]")
                if ln in lnames:
                    raise self.fail(f"location {ln!r} is declared twice", f"{at}.locations[{li}]")
                if "time-progress" in loc:
                    raise self.fail("time-progress conditions are not supported (expected a dtmc "
                                    "or mdp without them)", f"{at}.locations[{li}].time-progress")
                lnames.append(ln)
            ilocs = self.get(a, "initial-locations", at, list, "a list of location names")
            if not ilocs:
                raise self.fail("no initial location (expected one)", f"{at}.initial-locations")
            init_idx = []
            for k, ln in enumerate(ilocs):
                if ln not in lnames:
                    raise self.fail(f"unknown location {ln!r}{did_you_mean(str(ln), lnames)}",
                                    f"{at}.initial-locations[{k}]")
                init_idx.append(lnames.index(ln))
            loc_var = None
            if len(lnames) > 1:
                vn = f"{an}.location"
                while vn in taken:
                    vn += "_"
                taken.add(vn)
                loc_var = len(variables)
                one = len(init_idx) == 1
                if not one:
                    has_free = True
                variables.append(Var(vn, loc_var, 0, len(lnames) - 1, init_idx[0] if one else None,
                                     False, an, self.pos(f"{at}.locations")))
                var_types[vn] = "int"
            autos.append((ai, an, a, lnames, init_idx, loc_var))
        if not variables:
            raise self.fail("the model has no state variables (expected at least one variable or "
                            "an automaton with more than one location)", "")
        self.var_types = var_types
        vi = {v.name: v.index for v in variables}
        # scopes: JANI identifier -> program name
        gscope = self.const_scope()
        for (an, n), full in var_name.items():
            if an is None:
                gscope[n] = full
        scopes = {}
        for ai, an, a, _, _, _ in autos:
            s = dict(gscope)
            for (an2, n), full in var_name.items():
                if an2 == an:
                    s[n] = full
            scopes[an] = s
        # transient values of locations: name -> list of (location guard, value)
        tv_items: dict[str, list[tuple[ast.Expr, ast.Expr, str]]] = {}
        for ai, an, a, lnames, _, loc_var in autos:
            at = f"automata[{ai}]"
            for li, loc in enumerate(a["locations"]):
                for k, t in enumerate(self.get(loc, "transient-values", f"{at}.locations[{li}]", list,
                                               "a list of transient values", [])):
                    tat = f"{at}.locations[{li}].transient-values[{k}]"
                    t = self.obj(t, tat)
                    ref = self.get(t, "ref", tat, str, "a transient variable")
                    full = scopes[an].get(ref)
                    if full not in transients:
                        raise self.fail(f"{ref!r} is not a transient variable"
                                        f"{did_you_mean(ref, [x for x in scopes[an] if scopes[an][x] in transients])}",
                                        f"{tat}.ref")
                    if "value" not in t:
                        raise self.fail("missing field 'value' (expected an expression)", tat)
                    val = self.expr(t["value"], f"{tat}.value", scopes[an])
                    g = ast.Literal(True) if loc_var is None else ast.Binary(
                        "=", ast.Ident(variables[loc_var].name), ast.Literal(li))
                    tv_items.setdefault(full, []).append((g, val, tat))
        for full, items in tv_items.items():
            ats = {it[2].split(".locations")[0] for it in items}
            if len(ats) > 1:
                raise self.fail(f"transient variable {full!r} gets values in the locations of "
                                "more than one automaton (not supported)", sorted(ats)[1])
        # a transient's value in a state, in terms of the state variables
        tvalue: dict[str, ast.Expr] = {}

        def value_of(full: str, chain: tuple[str, ...]) -> ast.Expr:
            if full in tvalue:
                return tvalue[full]
            if full in chain:
                raise self.fail(f"transient variable {full!r} is defined in terms of itself",
                                transients[full].path)
            t = transients[full]
            e: ast.Expr = t.init
            for g, val, tat in reversed(tv_items.get(full, [])):
                val = self.subst_transients(val, lambda n: value_of(n, chain + (full,)), transients)
                val = self.resolve(val, "bool" if t.type == "bool" else "number",
                                   f"the value of {full!r}", var_types)
                e = val if isinstance(g, ast.Literal) else ast.Ite(g, val, e)
            e = self.resolve(e, "bool" if t.type == "bool" else "number", f"the value of {full!r}",
                             var_types)
            tvalue[full] = e
            return e

        for full in transients:
            value_of(full, ())
        transients = {k: Transient(t.name, t.type, t.init, t.path, tvalue[k])
                      for k, t in transients.items()}
        self.transients = transients
        # edges
        syncs = self.read_syncs(system, [self.auto_names[ai] for ai in used], autos)
        commands: list[CheckedCommand] = []
        edge_names: list[str] = []
        action_names: list[str] = []
        results: list[str] = []
        alphabets: list[set[str]] = [set() for _ in autos]
        rewards_steps: dict[str, list[tuple[str | None, ast.Expr, ast.Expr, ast.Pos | None]]] = {}
        # per automaton: its edges, translated once
        edges_of: list[list[tuple[str | None, CheckedCommand, dict[str, ast.Expr]]]] = []
        for mi, (ai, an, a, lnames, _, loc_var) in enumerate(autos):
            edges_of.append(self.read_edges(mi, ai, an, a, lnames, loc_var, variables, vi, scopes[an],
                                            transients))
        for mi, edges in enumerate(edges_of):
            for ei, (act, cmd, rew) in enumerate(edges):
                if act is None:
                    commands.append(cmd)
                    edge_names.append(f"{autos[mi][1]}:{ei}")
                    for r, val in rew.items():
                        rewards_steps.setdefault(r, []).append((f"#{len(commands) - 1}", cmd.guard, val,
                                                                cmd.pos))
        for k, (result, parts) in enumerate(syncs):
            # the edges of each automaton taking part, each a copy with the vector's action
            if any(not [e for e in edges_of[mi] if e[0] == act] for mi, act in parts):
                continue                  # some automaton has no edge with its action: never
            name = shown = result if result is not None else f"syncs[{k}]"
            while name in action_names:
                name += "'"
            action_names.append(name)
            results.append(shown)
            for mi, act in parts:
                alphabets[mi].add(name)
                mine = [e for e in edges_of[mi] if e[0] == act]
                # a choice's action reward is found by its action and state: the automaton's
                # edges with the action must all give the same rewards (then one item does)
                differ = next((e for e in mine if e[2] != mine[0][2]), None)
                if differ is not None:
                    raise self.error(
                        f"the edges of automaton {autos[mi][1]!r} with the synchronised action "
                        f"{act!r} assign different action rewards (transient numeric variables "
                        f"{', '.join(sorted(set(differ[2]) | set(mine[0][2])))}; not supported: "
                        "the edges of one automaton with a synchronised action must give the same "
                        "rewards)", differ[1].pos)
                for r, val in mine[0][2].items():
                    rewards_steps.setdefault(r, []).append((name, ast.Literal(True), val,
                                                            mine[0][1].pos))
                for e_act, cmd, rew in mine:
                    commands.append(CheckedCommand(mi, name, cmd.guard, cmd.updates, cmd.pos))
                    edge_names.append(name)
        # labels and rewards from the transient variables
        labels = {n: t.value for n, t in transients.items() if t.type == "bool"}
        rewards = []
        for n, t in transients.items():
            if t.type == "bool":
                continue
            sitems = []
            if n in tv_items:
                sitems.append((ast.Literal(True), t.value, self.pos(t.path)))
            aitems = tuple(rewards_steps.get(n, ()))
            if sitems or aitems:
                rewards.append(RewardModel(n, tuple(sitems), aitems))
        # initial states
        init = None
        restrict = []
        if "restrict-initial" in doc:
            restrict.append(self.restrict(doc["restrict-initial"], "restrict-initial", gscope))
        for ai, an, a, lnames, init_idx, loc_var in autos:
            if "restrict-initial" in a:
                restrict.append(self.restrict(a["restrict-initial"], f"automata[{ai}].restrict-initial",
                                              scopes[an]))
            if loc_var is not None and len(init_idx) > 1:
                e = None
                for li in init_idx:
                    x = ast.Binary("=", ast.Ident(variables[loc_var].name), ast.Literal(li))
                    e = x if e is None else ast.Binary("|", e, x)
                restrict.append(e)
        restrict = [r for r in restrict if not (isinstance(r, ast.Literal) and r.value is True)]
        if has_free or restrict:
            parts_ = [ast.Binary("=", ast.Ident(v.name), ast.Literal(bool(v.init) if v.is_bool else v.init))
                      for v in variables if v.init is not None] + restrict
            init = parts_[0] if parts_ else ast.Literal(True)
            for x in parts_[1:]:
                init = ast.Binary("&", init, x)
            init = fold(init, var_types)
            variables = [Var(v.name, v.index, v.low, v.high, None, v.is_bool, v.module, v.pos)
                         for v in variables]
        props = self.get(doc, "properties", "", list, "a list of properties", [])
        return JaniProgram(
            source=self.source, kind=self.kind, variables=tuple(variables),
            modules=tuple(a[1] for a in autos), module_bases=tuple(a[1] for a in autos),
            commands=tuple(commands), actions=tuple(action_names),
            alphabets=tuple(frozenset(s) for s in alphabets), labels=labels,
            rewards=tuple(rewards), init=init, constants=self.values, formulas={}, text="",
            paths=tuple(self.paths), properties=tuple(props), global_names=gscope,
            transients=transients, edge_names=tuple(edge_names), action_results=tuple(results))

    def const_scope(self) -> dict[str, str]:
        return {n: n for n in self.values}

    def restrict(self, j: Any, at: str, scope: Mapping[str, str]) -> ast.Expr:
        o = self.obj(j, at)
        if "exp" not in o:
            raise self.fail("missing field 'exp' (expected an expression)", at)
        return self.resolve(self.expr(o["exp"], f"{at}.exp", scope), "bool", "restrict-initial",
                            self.var_types)

    @staticmethod
    def subst_transients(e: ast.Expr, value, transients) -> ast.Expr:
        return ast.substitute(e, lambda n: value(n.name) if isinstance(n, ast.Ident)
                              and n.name in transients else None)

    def read_syncs(self, system: dict, names: list[str], autos) -> list[tuple[str | None, list[tuple[int, str]]]]:
        out = []
        raw = self.get(system, "syncs", "system", list, "a list of synchronisation vectors", [])
        for k, s in enumerate(raw):
            at = f"system.syncs[{k}]"
            s = self.obj(s, at)
            vec = self.get(s, "synchronise", at, list, "a list of action names (or null)")
            if len(vec) != len(names):
                raise self.fail(f"the vector has {len(vec)} entries for {len(names)} automata "
                                "(expected one per element of system.elements)", f"{at}.synchronise")
            parts = []
            for mi, act in enumerate(vec):
                if act is None:
                    continue
                if not isinstance(act, str):
                    raise self.fail(f"expected an action name or null, got {_kind(act)}",
                                    f"{at}.synchronise[{mi}]")
                if act not in self.actions:
                    raise self.fail(f"unknown action {act!r}{did_you_mean(act, self.actions)}",
                                    f"{at}.synchronise[{mi}]")
                parts.append((mi, act))
            if not parts:
                raise self.fail("the vector names no action (expected at least one)",
                                f"{at}.synchronise")
            result = self.get(s, "result", at, str, "an action name", None)
            if result is not None and result not in self.actions:
                raise self.fail(f"unknown action {result!r}{did_you_mean(result, self.actions)}",
                                f"{at}.result")
            out.append((result, parts))
        return out

    def read_edges(self, mi: int, ai: int, an: str, a: dict, lnames: list[str], loc_var: int | None,
                   variables: list[Var], vi: dict[str, int], scope: Mapping[str, str],
                   transients: Mapping[str, Transient]):
        """Each edge of automaton *ai*: (action or None, its command, its action rewards)."""
        at0 = f"automata[{ai}]"
        out = []
        var_types = self.var_types
        tvals = {n: t.value for n, t in transients.items()}
        for ei, e in enumerate(self.get(a, "edges", at0, list, "a list of edges", [])):
            at = f"{at0}.edges[{ei}]"
            e = self.obj(e, at)
            src = self.get(e, "location", at, str, "a location name")
            if src not in lnames:
                raise self.fail(f"unknown location {src!r}{did_you_mean(src, lnames)}", f"{at}.location")
            act = self.get(e, "action", at, str, "an action name", None)
            if act is not None and act not in self.actions:
                raise self.fail(f"unknown action {act!r}{did_you_mean(act, self.actions)}", f"{at}.action")
            if "rate" in e:
                raise self.fail("edge rates are not supported (expected a dtmc or mdp)", f"{at}.rate")
            epos = self.pos(at)
            g = self.wrapped(e, "guard", at, scope, ast.Literal(True, epos))
            g = self.subst_transients(g, tvals.__getitem__, transients)
            guard = self.resolve(g, "bool", "the guard", var_types)
            if loc_var is not None:
                guard = fold(ast.Binary("&", ast.Binary(
                    "=", ast.Ident(variables[loc_var].name, epos), ast.Literal(lnames.index(src), epos),
                    epos), guard, epos), var_types)
            dests = self.get(e, "destinations", at, list, "a list of destinations")
            if not dests:
                raise self.fail("no destinations (expected at least one)", f"{at}.destinations")
            ups = []
            per_dest: dict[str, list[tuple[int, ast.Expr, ast.Expr]]] = {}
            edge_tr: dict[str, ast.Expr] = {}
            for k, s in enumerate(self.get(e, "assignments", at, list, "a list of assignments", [])):
                sat = f"{at}.assignments[{k}]"
                s = self.obj(s, sat)
                ref = self.get(s, "ref", sat, str, "a variable name")
                if scope.get(ref) not in transients:
                    raise self.fail(f"an edge's own assignments may set transient variables only "
                                    f"({ref!r} is not one)", f"{sat}.ref")
                edge_tr[scope[ref]] = self.expr(s.get("value"), f"{sat}.value", scope)
            for di, d in enumerate(dests):
                dat = f"{at}.destinations[{di}]"
                d = self.obj(d, dat)
                dloc = self.get(d, "location", dat, str, "a location name")
                if dloc not in lnames:
                    raise self.fail(f"unknown location {dloc!r}{did_you_mean(dloc, lnames)}",
                                    f"{dat}.location")
                dpos = self.pos(dat)
                p = self.wrapped(d, "probability", dat, scope, ast.Literal(1, dpos))
                p = self.subst_transients(p, tvals.__getitem__, transients)
                prob = self.resolve(p, "number", "the probability", var_types)
                assigns, trans = self.assignments(d, dat, scope, transients, tvals, vi)
                if loc_var is not None:
                    assigns.append((loc_var, ast.Literal(lnames.index(dloc), dpos), dpos))
                for n, val in {**edge_tr, **trans}.items():
                    r = self.resolve(self.subst_transients(val, tvals.__getitem__, transients),
                                     "number" if transients[n].type != "bool" else "bool",
                                     f"the value of {n!r}", var_types)
                    if transients[n].type == "bool":
                        continue
                    per_dest.setdefault(n, []).append((di, prob, r))
                ups.append(CheckedUpdate(prob, tuple(assigns), dpos))
            rew: dict[str, ast.Expr] = {}
            for n, items in per_dest.items():     # the expected value over the destinations
                if len(items) == len(dests) and all(r == items[0][2] for _, _, r in items):
                    rew[n] = items[0][2]          # the same value on every destination
                    continue
                e = None
                for _, prob, r in items:
                    term = ast.Binary("*", prob, r, r.pos)
                    e = term if e is None else ast.Binary("+", e, term, r.pos)
                rew[n] = fold(e, var_types)
            out.append((act, CheckedCommand(mi, act, guard, tuple(ups), epos), rew))
        return out

    def assignments(self, d: dict, dat: str, scope: Mapping[str, str], transients, tvals,
                    var_index: Mapping[str, int]):
        """A destination's assignments to state variables, each group (by ``index``) seeing
        the values of the groups before it, and its transient assignments."""
        raw = self.get(d, "assignments", dat, list, "a list of assignments", [])
        groups: dict[int, list[tuple[str, ast.Expr, ast.Pos, str]]] = {}
        for k, s in enumerate(raw):
            sat = f"{dat}.assignments[{k}]"
            s = self.obj(s, sat)
            ref = self.get(s, "ref", sat, str, "a variable name")
            if ref not in scope or scope[ref] in self.values:
                raise self.fail(f"unknown variable {ref!r}"
                                f"{did_you_mean(ref, [x for x in scope if scope[x] not in self.values])}",
                                f"{sat}.ref")
            if "value" not in s:
                raise self.fail("missing field 'value' (expected an expression)", sat)
            idx = self.get(s, "index", sat, int, "an integer", 0)
            full = scope[ref]
            groups.setdefault(idx, []).append((full, self.expr(s["value"], f"{sat}.value", scope),
                                              self.pos(sat), sat))
        current: dict[str, ast.Expr] = {}
        trans: dict[str, ast.Expr] = {}
        written: dict[str, tuple[ast.Expr, ast.Pos, str]] = {}
        for idx in sorted(groups):
            new = {}
            for full, val, pos, sat in groups[idx]:
                if full in new:
                    raise self.fail(f"{full!r} is assigned twice in one index group", sat)
                cur = {**current, **{k: v for k, v in trans.items()}}
                val = ast.substitute(val, lambda n: cur.get(n.name) if isinstance(n, ast.Ident) else None)
                new[full] = (val, pos, sat)
            for full, (val, pos, sat) in new.items():
                if full in transients:
                    trans[full] = val
                else:
                    current[full] = val
                    written[full] = (val, pos, sat)
        out = []
        for full, (val, pos, sat) in written.items():
            val = self.subst_transients(val, tvals.__getitem__, transients)
            is_bool = self.var_types[full] == "bool"
            r = self.resolve(val, "bool" if is_bool else "int", f"the new value of {full!r}",
                             self.var_types)
            out.append((var_index[full], r, pos))
        return out, trans


def parse_program(doc: Any, constants: Mapping[str, Any] | None = None, *,
                  source: str = "<jani>") -> JaniProgram:
    """Check the JANI model *doc* (parsed JSON) with the values of its undefined *constants*."""
    return _Reader(doc, source, constants or {}).read()
