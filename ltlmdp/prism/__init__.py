"""The PRISM modelling language: parser, semantic checks, the program's state generator.

- :func:`read_prism` -- a ``.prism``/``.nm``/``.pm`` file (with constant values) to an :class:`~ltlmdp.mdp.MDP`
- :func:`load_program` -- a file to a checked :class:`Program` (before building)
- :func:`parse_model` -- a model file's text to its AST (:class:`ModelFile`), syntax only
- :func:`parse_expression` -- one PRISM expression to its AST (the sublanguage shared
  with property files; see :mod:`ltlmdp.prism.parser` for extending the grammar)
- :func:`check` -- the semantic passes (:mod:`ltlmdp.prism.passes`): a :class:`ModelFile` and constant values to a :class:`Program`
- :func:`build` -- the reachable model of a :class:`Program`: its state generator
  (:mod:`ltlmdp.prism.generator`) behind the explorer (:mod:`ltlmdp.explore`)
- :func:`compile_expr` -- an expression to numpy code over arrays of states
- :func:`expression_mask` -- the states of a built model where an expression holds (``--ltl`` atoms)
- :func:`parse_constant_values` -- ``--const N=6,K=2`` to ``{"N": "6", "K": "2"}``

Property files: :mod:`ltlmdp.prism.props`. What is supported and what is refused:
``docs/formats.md``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

from ltlmdp.errors import FormatError, InputFileNotFound
from ltlmdp.mdp import MDP
from ltlmdp.prism.ast import ModelFile
from ltlmdp.prism.atoms import expression_mask
from ltlmdp.prism.builder import BuildStats, build
from ltlmdp.prism.compile import compile_expr
from ltlmdp.prism.parser import parse_expression, parse_model
from ltlmdp.prism.passes import check, parse_constant_values
from ltlmdp.prism.program import Program

__all__ = [
    "read_prism", "load_program", "parse_model", "parse_expression", "check", "build",
    "compile_expr", "expression_mask", "parse_constant_values", "Program", "ModelFile",
    "BuildStats", "EXTENSIONS",
]

#: file extensions of PRISM-language model files
EXTENSIONS = (".prism", ".nm", ".pm")


def _read_text(path: str | os.PathLike[str], name: str) -> str:
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputFileNotFound("no such file (expected a PRISM model file)", source=name) from None
    except OSError as exc:
        raise FormatError(f"cannot read the file: {exc.strerror}", source=name) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise FormatError("not UTF-8 text (expected a PRISM model file)", source=name,
                          line=line) from None


def load_program(path: str | os.PathLike[str], constants: Mapping[str, Any] | None = None, *,
                 name: str | None = None) -> Program:
    """Parse and check the model file *path* with the values of its undefined *constants*."""
    src = name or str(path)
    return check(parse_model(_read_text(path, src), source=src), constants)


def read_prism(path: str | os.PathLike[str], constants: Mapping[str, Any] | None = None, *,
               deadlocks: Literal["error", "selfloop"] = "selfloop", name: str | None = None,
               progress: Callable[[int, int], None] | None = None,
               limit: int | None = None,
               terminal: Callable[[Program], Any] | None = None, rewards: bool = True) -> MDP:
    """Build the reachable model of the PRISM file *path*.

    Parameters
    ----------
    path :
        A ``.prism``, ``.nm`` or ``.pm`` file.
    constants :
        Values of the file's undefined constants, e.g. ``{"N": 6, "K": "2"}``.
    deadlocks :
        ``"selfloop"`` (default, as PRISM and Storm) or ``"error"``.
    progress :
        Called with (states expanded, states found) as the build goes.
    limit :
        Largest number of reachable states (default
        :data:`ltlmdp.prism.builder.DEFAULT_STATE_LIMIT`); more is a StateLimitError.
    terminal :
        Called with the checked program; a Boolean expression it returns names states
        that are not expanded (``build(terminal=...)``; e.g. the states that decide a
        reachability property), None builds everything.
    rewards :
        Build the file's reward structures (default); False leaves them out
        (``build(rewards=...)``).

    Examples
    --------
    >>> from ltlmdp.io import example_path
    >>> m = read_prism(example_path("dice.pm"))
    >>> m.n_states, m.kind, m.valuations.names
    (13, 'dtmc', ('s', 'd'))
    """
    from ltlmdp.prism.builder import DEFAULT_STATE_LIMIT

    from dataclasses import replace

    program = load_program(path, constants, name=name)
    stop = terminal(program) if terminal is not None else None
    model = build(program, deadlocks=deadlocks, progress=progress,
                  limit=limit or DEFAULT_STATE_LIMIT, terminal=stop, rewards=rewards)[0]
    if rewards and program.rewards:   # the declaration order (R{2} counts in it)
        model = replace(model, reward_names=tuple(r.name for r in program.rewards))
    return model
