"""JANI models (jani-spec.org, QComp's native format): a second front end of the explorer.

- :func:`read_jani` -- a ``.jani`` file (with constant values) to an :class:`~ltlmdp.mdp.MDP`
- :func:`load_program` -- a file to a checked :class:`JaniProgram` (before building)
- :func:`build` -- the reachable model of a :class:`JaniProgram`: its state generator
  (:mod:`ltlmdp.jani.generator`) behind the explorer (:mod:`ltlmdp.explore`)
- :func:`read_properties` -- the file's ``"properties"`` as a PRISM property file
  (:mod:`ltlmdp.jani.properties`)
- :func:`write_jani` -- a PRISM program as a JANI file (:mod:`ltlmdp.jani.writer`)

The reader (:mod:`ltlmdp.jani.reader`) translates a JANI model into the checked form
of a PRISM program, with JANI's expressions in PRISM's AST
(:mod:`ltlmdp.jani.expressions`), so that both languages share type checking,
compiled expressions and the vectorised generator. What is supported and what is
refused: ``docs/formats.md``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from typing import Any, Literal

from ltlmdp.mdp import MDP
from ltlmdp.jani.reader import JaniProgram, parse_program, read_program

__all__ = ["read_jani", "load_program", "build", "read_properties", "write_jani", "JaniProgram",
           "parse_program", "EXTENSIONS"]

#: file extensions of JANI model files
EXTENSIONS = (".jani",)


def load_program(path: str | os.PathLike[str], constants: Mapping[str, Any] | None = None, *,
                 name: str | None = None) -> JaniProgram:
    """Read and check the JANI file *path* with the values of its undefined *constants*."""
    return read_program(path, constants, name=name)


def build(program: JaniProgram, **options: Any):
    """The reachable model of *program* and the explorer's statistics; *options* as for
    :func:`ltlmdp.prism.build` (``deadlocks``, ``limit``, ``progress``, ``terminal``,
    ``rewards``, ``strategy``)."""
    from ltlmdp.jani.generator import JaniGenerator
    from ltlmdp.prism.builder import build as build_program

    return build_program(program, generator=JaniGenerator, **options)


def read_jani(path: str | os.PathLike[str], constants: Mapping[str, Any] | None = None, *,
              deadlocks: Literal["error", "selfloop"] = "selfloop", name: str | None = None,
              progress: Callable[[int, int], None] | None = None,
              limit: int | None = None,
              terminal: Callable[[JaniProgram], Any] | None = None, rewards: bool = True) -> MDP:
    """Build the reachable model of the JANI file *path* (arguments as for
    :func:`ltlmdp.prism.read_prism`).

    Labels are the transient Boolean variables, reward structures the transient
    numeric ones (state rewards from the locations' ``transient-values``, action
    rewards from the edges' and destinations' assignments).
    """
    from ltlmdp.prism.builder import DEFAULT_STATE_LIMIT

    program = load_program(path, constants, name=name)
    stop = terminal(program) if terminal is not None else None
    return build(program, deadlocks=deadlocks, progress=progress,
                 limit=limit or DEFAULT_STATE_LIMIT, terminal=stop, rewards=rewards)[0]


def read_properties(path: str | os.PathLike[str], *, name: str | None = None,
                    constants: Mapping[str, Any] | None = None):
    """The ``"properties"`` of the JANI file *path* as a
    :class:`~ltlmdp.prism.props.PropertyFile` (see :mod:`ltlmdp.jani.properties`)."""
    from ltlmdp.jani.properties import read_properties as read

    return read(path, name=name, constants=constants)


def write_jani(program, path: str | os.PathLike[str]) -> None:
    """Write the checked PRISM *program* as a JANI file (see :mod:`ltlmdp.jani.writer`)."""
    from ltlmdp.jani.writer import write_jani as write

    write(program, path)
