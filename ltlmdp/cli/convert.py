"""``ltlmdp convert IN OUT``: convert a model between DRN, PRISM explicit and JSON, or a
PRISM-language model to JANI.

:func:`compute` (convert has no ``--json``) returns ``{"output", "states", "choices",
"transitions"}``, what its one line of output says.
"""

from __future__ import annotations

import argparse

from ltlmdp.cli._common import Console, Outcome, add_model_arguments, finish, load_model_arg
from ltlmdp.errors import FormatError, ParameterError
from ltlmdp.io import WRITABLE, model_format, save_model
from ltlmdp.io.prism_explicit import sibling_paths
from ltlmdp.util import check_output_path

__all__ = ["register", "run", "compute"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "convert", help="convert a model file to another format (by extension)",
        description="Read IN and write OUT, each format chosen by its extension: .drn, "
                    ".drn.gz, .tra (writes .tra, .lab and, for valuation names, .sta) or .json. "
                    "IN takes every MODEL form (a file, a PRISM-language model with --const for "
                    "its undefined constants, example:NAME, gridworld[:N]). DRN keeps state "
                    "valuations (as comments) and reward structures. OUT .jani writes a PRISM-"
                    "language IN as a JANI model (the program, not its state space).")
    add_model_arguments(p, dest="input", metavar="IN")
    p.add_argument("output", metavar="OUT", help="the file to write; its extension picks the format")
    p.set_defaults(func=run)


def compute(args: argparse.Namespace, console: Console | None = None) -> dict:
    """Convert ``args.input`` to ``args.output``; the file written and the model's sizes."""
    return _outcome(args, console or Console()).value()


def run(args: argparse.Namespace) -> int:
    return finish("convert", args, _outcome(args, Console.terminal()))


def _outcome(args: argparse.Namespace, console: Console) -> Outcome:
    if args.output == "-":
        raise ParameterError("convert writes a file (expected OUT with an extension: .drn, "
                             ".drn.gz, .tra or .json; - is not a format)")
    fmt = model_format(args.output)  # reject an unknown output extension before reading
    if fmt == "jani":
        return _to_jani(args)
    if fmt not in WRITABLE:
        raise FormatError("ltlmdp does not write PRISM-language models (expected .drn, .drn.gz, "
                          ".tra or .json)", source=args.output)
    outs = sibling_paths(args.output) if fmt == "prism-explicit" else (args.output,)
    for path in outs:  # every file convert writes, before the work
        check_output_path(path, "output file")
    model = load_model_arg(args, "input", console=console)
    save_model(model, args.output)
    out = {"output": args.output, "states": model.n_states, "choices": model.n_choices,
           "transitions": model.n_transitions}
    return Outcome(out, lambda: f"wrote {out['output']}: {out['states']} states, {out['choices']} "
                                f"choices, {out['transitions']} transitions\n")


def _to_jani(args: argparse.Namespace) -> Outcome:
    """A PRISM-language model written as a JANI model."""
    from ltlmdp.io import resolve_path

    if model_format(resolve_path(args.input)) != "prism":
        raise FormatError("convert writes JANI from a PRISM-language model only (expected IN "
                          ".prism, .nm or .pm)", source=args.input)
    check_output_path(args.output, "output file")
    from ltlmdp.jani import write_jani
    from ltlmdp.prism import load_program, parse_constant_values

    program = load_program(resolve_path(args.input), parse_constant_values(args.const),
                           name=args.input)
    write_jani(program, args.output)
    out = {"output": args.output, "variables": len(program.variables),
           "automata": len(program.modules), "edges": len(program.commands)}
    return Outcome(out, lambda: f"wrote {out['output']}: {out['variables']} variables, "
                                f"{out['automata']} automata, {out['edges']} edges\n")
