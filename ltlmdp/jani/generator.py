"""The state generator of a JANI model: the PRISM program's, with JANI's names.

A :class:`~ltlmdp.jani.reader.JaniProgram` is a checked program (automata are its
modules, edges its commands, synchronisation vectors its actions), so
:class:`JaniGenerator` is :class:`ltlmdp.prism.generator.PrismGenerator` -- the same
vectorised guards, updates, checks and synchronisation -- with what differs:

- errors name the JSON path of the edge, destination or assignment and the
  state's valuation (``automata[0].edges[3].destinations[1]: ... in state (x=1)``);
- the choice of a silent edge is named ``AUTOMATON:EDGE`` (the edge's index), that of a
  synchronisation vector by its result (several vectors may share one);
- an action reward item of a silent edge applies to that edge's choices only;
- an edge that takes part in several synchronisation vectors is one command of the
  program per vector (same guard, same destinations), and one command of the generator
  (``copy_of``): it is evaluated once per batch and combined per vector.
"""

from __future__ import annotations

import numpy as np

from ltlmdp.errors import JaniError
from ltlmdp.jani.reader import JaniProgram
from ltlmdp.prism import ast
from ltlmdp.prism.generator import PrismGenerator, _Cmd

__all__ = ["JaniGenerator"]


class JaniGenerator(PrismGenerator):
    """The :class:`~ltlmdp.explore.StateGenerator` of a :class:`JaniProgram`."""

    def __init__(self, program: JaniProgram, *, rewards: bool = True) -> None:
        # the reader's copies of one edge share its guard and updates
        first: dict[tuple[int, int], int] = {}
        copy_of = [first.setdefault((id(c.guard), id(c.updates)), ci)
                   for ci, c in enumerate(program.commands)]
        super().__init__(program, rewards=rewards, copy_of=copy_of)
        self.p: JaniProgram = program
        for cmd in self.unlabelled:
            self.action_names[cmd.name_id] = program.edge_names[cmd.command]
        for ai, shown in enumerate(program.action_results):
            self.action_names[ai] = shown

    def error(self, message: str) -> JaniError:
        return JaniError(message, source=self.p.source)

    def _fail(self, cmd: _Cmd | None, message: str, pos: ast.Pos | None,
              key: np.ndarray | None) -> JaniError:
        where = f" in state ({self.encoding.describe(key)})" if key is not None else ""
        if pos is None and cmd is not None:
            pos = cmd.source.pos
        return self.p.error(message + where, pos)

    def _matches(self, act: str | None, action: np.ndarray, n_actions: int) -> np.ndarray:
        if act is not None and act.startswith("#"):      # one silent edge (command index)
            return action == self.cmds[self.command_of[int(act[1:])]].name_id
        return super()._matches(act, action, n_actions)
