"""``ltlmdp info MODEL``: sizes, initial state, actions and labels of a model file.

``--json`` prints :meth:`MDP.summary` plus ``file``, ``format``, ``state_rewards``,
``action_rewards``, ``action_names``, ``initial_states`` and ``variables``; the contract
is documented in ``docs/formats.md``.
"""

from __future__ import annotations

import argparse

from ltlmdp.cli._common import Console, Outcome, add_model_arguments, finish, load_model_arg
from ltlmdp.io import model_format, resolve_path
from ltlmdp.mdp import MDP

__all__ = ["register", "run", "compute", "info_dict"]

#: version of the ``info --json`` document (bumped on incompatible changes)
INFO_SCHEMA_VERSION = 1


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "info", help="show the size, initial state, actions and labels of a model file",
        description="Read a model (.drn, .drn.gz, .tra with .lab, .json, a PRISM-language "
                    ".prism/.nm/.pm file, a JANI .jani file, example:NAME for a shipped example, or "
                    "gridworld[:N]) "
                    "and print its size, initial state, actions, labels (with the number of "
                    "states carrying each) and, for a PRISM or JANI model, its variables.")
    add_model_arguments(p)
    p.add_argument("--json", action="store_true", help="print a JSON object (stable contract)")
    p.set_defaults(func=run)


def info_dict(model: MDP, path: str) -> dict:
    """The ``info --json`` document of *model* read from *path*."""
    builtin = path == "gridworld" or path.startswith("gridworld:")
    doc = {"schema": INFO_SCHEMA_VERSION, "file": path,
           "format": "builtin" if builtin else model_format(resolve_path(path))}
    doc.update(model.summary())
    doc["deadlock_states"] = list(model.deadlocks_fixed)
    doc["action_names"] = sorted(model.action_names)
    doc["state_rewards"] = sorted(model.state_rewards)
    doc["action_rewards"] = sorted(model.action_rewards)
    doc["state_names"] = model.state_names is not None or model.valuations is not None
    doc["initial_states"] = len(model.initial_states)
    doc["variables"] = variables(model)
    return doc


def variables(model: MDP) -> list[dict]:
    """``[{"name", "type", "min", "max"}]``: the state variables and the values they take."""
    val = model.valuations
    if val is None:
        return []
    lo, hi = val.values.min(axis=0).tolist(), val.values.max(axis=0).tolist()
    return [{"name": n, "type": "bool" if b else "int",
             "min": bool(a) if b else int(a), "max": bool(z) if b else int(z)}
            for n, b, a, z in zip(val.names, val.is_bool, lo, hi)]


def compute(args: argparse.Namespace, console: Console | None = None) -> dict:
    """What ``ltlmdp info MODEL --json`` prints (``docs/formats.md``)."""
    return _outcome(args, console or Console()).value()


def run(args: argparse.Namespace) -> int:
    return finish("info", args, _outcome(args, Console.terminal()))


def _outcome(args: argparse.Namespace, console: Console) -> Outcome:
    model = load_model_arg(args, console=console)
    doc = info_dict(model, args.model)

    def report() -> str:
        acts = doc["action_names"]
        shown = ", ".join(acts[:8]) + (f", ... ({len(acts)} in all)" if len(acts) > 8 else "")
        rows = [
            ("model", f"{args.model} ({doc['format']}, {model.kind.upper()})"),
            ("states", f"{model.n_states:,}"),
            ("choices", f"{model.n_choices:,}"),
            ("transitions", f"{model.n_transitions:,}"),
            ("initial state", str(model.initial)
             + (f"  {model.state_names[model.initial]}" if model.state_names else "")
             + (f"  {model.valuations.text(model.initial)}" if model.valuations is not None
                and not model.state_names else "")
             + (f"  (the first of {doc['initial_states']:,})" if doc["initial_states"] > 1 else "")),
            ("actions", f"{len(acts)}: {shown}"),
        ]
        if doc["variables"]:
            rows.append(("variables", ", ".join(
                f"{v['name']} ({'bool' if v['type'] == 'bool' else str(v['min']) + '..' + str(v['max'])})"
                for v in doc["variables"])))
        labels = doc["labels"]
        if labels:
            rows.append(("labels", ", ".join(f"{k} ({v})" for k, v in labels.items())))
        else:
            rows.append(("labels", "none"))
        if doc["state_rewards"]:
            rows.append(("state rewards", ", ".join(doc["state_rewards"])))
        if doc["action_rewards"]:
            rows.append(("action rewards", ", ".join(doc["action_rewards"])))
        if args.deadlocks == "selfloop" or model.deadlocks_fixed:
            fixed = model.deadlocks_fixed
            listed = ", ".join(map(str, fixed[:10])) + (", ..." if len(fixed) > 10 else "")
            rows.append(("deadlocks fixed", f"{len(fixed)}" + (f" (states {listed})" if fixed else "")))
        width = max(len(k) for k, _ in rows)
        return "".join(f"{k:<{width}}  {v}\n" for k, v in rows)

    return Outcome(doc, report)
