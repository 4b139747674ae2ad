"""``ltlmdp check MODEL --props FILE`` and ``--prop TEXT``: PRISM properties.

The property file is parsed first (its undefined constants are known then, so the
values of ``--const`` are split between the model and the file), the model is read,
the properties are resolved against it (a name, label or type error in the file is
exit code 2 before anything is checked) and checked one by one
(:mod:`checker.props`). A property that cannot be checked -- a construct not
supported, a bound PRISM refuses, a comparison the bounds cannot decide -- gets its
own error while the others still run.

Output: one line per property, like PRISM's ``Result:`` lines, or with ``--json``
``{"properties": [...], ...}`` (``docs/properties.md``). Exit code
(:func:`ltlmdp.cli._common.verdict`): 0, or 1 when a Boolean property is false, 2 when
some property could not be checked (after every result is printed), 3 on an internal
inconsistency.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from ltlmdp.cli._common import Console, Outcome, load_model_arg
from ltlmdp.errors import ParameterError

__all__ = ["add_arguments", "wants_properties", "check_options", "outcome"]


def add_arguments(p: argparse.ArgumentParser, source: argparse._MutuallyExclusiveGroup) -> None:
    """``--prop``/``--props`` (in the group of formula sources), ``--property`` and ``--fair``."""
    source.add_argument("--prop", metavar="PROPERTY",
                        help="one PRISM property, e.g. 'Pmax=? [ F \"goal\" ]', "
                             "'P>=0.9 [ !\"crash\" U<=20 \"done\" ]', "
                             "'R{\"time\"}min=? [ F \"done\" ]' or 'E [ G F \"home\" ]' "
                             "(docs/properties.md)")
    source.add_argument("--props", metavar="FILE",
                        help="a PRISM property file (.props, .pctl; example:NAME for a shipped "
                             "one): constants, labels, formulas and properties, each checked in "
                             "turn; or a JANI file (.jani), whose \"properties\" are checked")
    p.add_argument("--property", metavar="NAME[,NAME...]", action="append",
                   help="with --props: check only the properties of these names (repeatable)")
    p.add_argument("--build-full", action="store_true",
                   help="with --prop/--props on a PRISM model: build every reachable state (by "
                        "default states where every property is already decided -- the "
                        "targets of reachability properties -- are not expanded, as in Storm)")
    p.add_argument("--fair", action="store_true",
                   help="with --prop/--props: only fair schedulers of an MDP count (PRISM's "
                        "-fair: every choice of a state visited infinitely often is taken "
                        "infinitely often)")


def wants_properties(args: argparse.Namespace) -> bool:
    return getattr(args, "prop", None) is not None or getattr(args, "props", None) is not None


def check_options(args: argparse.Namespace) -> None:
    """Options that belong to one kind of formula source only (exit 2 at once)."""
    props = wants_properties(args)
    if getattr(args, "property", None) and getattr(args, "props", None) is None:
        raise ParameterError("--property selects properties of a --props file (expected --props FILE)")
    for opt in ("fair", "build_full"):
        if getattr(args, opt, False) and not props:
            raise ParameterError(f"--{opt.replace('_', '-')} applies to PRISM properties (expected "
                                 "--prop or --props)")
    if props:
        if getattr(args, "policy_out", None) is not None:
            raise ParameterError("--policy-out applies to --ltl and --hoa, not to PRISM properties")
        for opt in ("policy_kind", "temperature"):
            if getattr(args, opt, None) is not None and getattr(args, "policy", None) is None:
                raise ParameterError(f"--{opt.replace('_', '-')} describes a --policy file "
                                     "(expected --policy FILE)")
        if getattr(args, "pmin", False):
            raise ParameterError("--pmin applies to --ltl; a PRISM property says Pmin=? itself")


def _names(specs: list[str] | None) -> list[str]:
    out: list[str] = []
    for spec in specs or []:
        for n in spec.split(","):
            n = n.strip()
            if not n:
                raise ParameterError(f"--property {spec!r}: expected property names separated by "
                                     "commas, e.g. --property c1,c2")
            if n.startswith('"') and n.endswith('"') and len(n) > 1:
                n = n[1:-1]
            if n in out:
                raise ParameterError(f"--property {n} is given twice")
            out.append(n)
    return out


def _fmt(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isinf(x):       # as PRISM prints it
            return "Infinity" if x > 0 else "-Infinity"
        return f"{x:.12g}"
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


def result_line(res) -> str:
    """One line per property, like PRISM's ``Result:`` lines."""
    head = (f'"{res.name}": ' if res.name is not None else "") + res.text
    if res.error is not None:
        return f"{head}  Error: {res.error}"
    extra = []
    if res.filter == "range" and isinstance(res.value, list):
        extra.append(f"range over {res.states:,} states")
    elif res.filter in ("forall", "exists") and res.states > 1:
        extra.append(f"{res.filter} over {res.states:,} states")
    if isinstance(res.value, bool) and res.bounds is not None:
        what = ("expected reward" if res.kind.startswith("R") else "expected time"
                if res.kind.startswith("T") else "probability")
        extra.append(f"{what} in [{_fmt(res.bounds[0])}, {_fmt(res.bounds[1])}]")
    elif res.bounds is not None and not res.bounds[0] == res.bounds[1] == res.value:
        extra.append(f"bounds [{_fmt(res.bounds[0])}, {_fmt(res.bounds[1])}]")
    if res.filter in ("print", "printall", "argmin", "argmax"):
        value = f"{len(res.value):,} states: " + ", ".join(
            _fmt(v) for v in res.value[:10]) + (" ..." if len(res.value) > 10 else "")
    else:
        value = _fmt(res.value)
    return f"{head}  Result: {value}" + (f" ({'; '.join(extra)})" if extra else "")


def outcome(args: argparse.Namespace, console: Console) -> Outcome:
    """``ltlmdp check`` with ``--prop`` / ``--props``."""
    from ltlmdp.prism import parse_constant_values
    from ltlmdp.prism.props import parse_properties, read_properties, resolve, terminal_for

    from checker.props import PropertyChecker

    check_options(args)
    timings: dict[str, float] = {}
    stage = console.stages("check", timings)
    with stage("parse_properties"):
        if args.props is not None:
            from ltlmdp.io import resolve_path

            path = resolve_path(args.props)
            if path.name.lower().endswith(".jani"):    # a JANI file's "properties"
                from ltlmdp.jani import read_properties as read_jani_properties

                pfile = read_jani_properties(path, name=args.props)
            else:
                pfile = read_properties(path)
        else:
            pfile = parse_properties(args.prop, source="--prop")
            if len(pfile.properties) != 1:
                raise ParameterError(f"--prop takes one property, got {len(pfile.properties)} "
                                     "(expected --props FILE for several)", source="--prop")
        names = _names(args.property)
        if names:
            pfile = pfile.select(names)
    consts = parse_constant_values(args.const)
    declared = {c.name for c in pfile.constants}
    model_consts = {k: v for k, v in consts.items() if k not in declared}
    prop_consts = {k: v for k, v in consts.items() if k in declared}
    cut: dict[str, Any] = {}

    def terminal(program):
        cut["terminal"] = terminal_for(pfile, prop_consts)(program)
        return cut["terminal"]

    policy = getattr(args, "policy", None)
    with stage("read", f" {args.model}"):
        # (with a policy every state is built: the policy names the states of the full model)
        model = load_model_arg(args, stage=stage, constants=model_consts,
                               terminal=None if args.build_full or policy else terminal,
                               console=console)
    chain = None
    if policy:   # the properties are the policy's: checked on its induced Markov chain
        from ltlmdp.cli._policy import policy_chain

        with stage("read_policy"):
            chain = policy_chain(args, model)
        model = chain.mdp
    with stage("resolve"):
        resolved = resolve(pfile, model, prop_consts)
    n = len(resolved)
    results = []
    # one checker for all properties: it shares state formulas, reachability vectors and
    # products between them
    checker = PropertyChecker(model, fair=args.fair, limit=args.state_limit)
    with stage("check"):
        for i, r in enumerate(resolved):
            label = r.name or r.text[:40]
            checker.status = (lambda text, i=i, label=label:
                              stage.status(f"property {i + 1}/{n} ({label}): {text}"))
            results.append(checker.check(r))
    out = {
        "properties": [r.to_json() for r in results],
        "model": {"file": args.model, **model.summary(),
                  "initial_states": len(model.initial_states),
                  "not_expanded": None if cut.get("terminal") is None else str(cut["terminal"])},
        "fair": bool(args.fair),
        "timings": timings,
    }
    if chain is not None:
        out["policy"] = {"file": policy, "kind": chain.kind,
                         "chain": {"states": chain.mdp.n_states,
                                   "transitions": chain.mdp.n_transitions}}
    return Outcome(out, lambda: "\n".join(result_line(r) for r in results) + "\n")
