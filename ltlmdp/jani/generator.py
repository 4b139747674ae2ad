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
- an edge that takes part in several synchronisation vectors is one command per vector
  (same guard, same destinations): it is evaluated once per batch, for all of them.
"""

from __future__ import annotations

import numpy as np

from ltlmdp.errors import JaniError
from ltlmdp.jani.reader import JaniProgram
from ltlmdp.prism import ast
from ltlmdp.prism.generator import PrismGenerator, _Cmd, _GuardTables, _split_guard

__all__ = ["JaniGenerator"]


class JaniGenerator(PrismGenerator):
    """The :class:`~ltlmdp.explore.StateGenerator` of a :class:`JaniProgram`."""

    def __init__(self, program: JaniProgram, *, rewards: bool = True) -> None:
        super().__init__(program, rewards=rewards)
        self.p: JaniProgram = program
        for cmd in self.unlabelled:
            self.action_names[cmd.name_id] = program.edge_names[cmd.index]
        for ai, shown in enumerate(program.action_results):
            self.action_names[ai] = shown
        # commands that are copies of one edge (the reader shares its guard and updates)
        first: dict[tuple[int, int], int] = {}
        self._edge_of = [first.setdefault((id(c.source.guard), id(c.source.updates)), c.index)
                         for c in self.cmds]
        self._enabled_edges: dict[int, object] = {}
        distinct = sorted(set(self._edge_of))
        if len(distinct) < len(self.cmds):     # the guard tables over the distinct edges
            enc = self.encoding
            atoms, never = [], []
            for ci in distinct:
                cmd = self.cmds[ci]
                atoms.append([] if cmd.never else _split_guard(
                    cmd.source.guard, self.var_index,
                    lambda var: int(enc.high[var] - enc.low[var]) < _GuardTables.MAX_RANGE)[0])
                never.append(cmd.never)
            at = {ci: k for k, ci in enumerate(distinct)}
            self.tables = _SharedTables(_GuardTables(enc, atoms, never),
                                        [at[e] for e in self._edge_of])

    def _blocks(self, batch, keys, v):
        self._enabled_edges = {}
        try:
            return super()._blocks(batch, keys, v)
        finally:
            self._enabled_edges = {}

    def _enable(self, cmd: _Cmd, v, keys, allowed):
        edge = self._edge_of[cmd.index]
        if edge in self._enabled_edges:
            return self._enabled_edges[edge]
        out = super()._enable(cmd, v, keys, allowed)
        self._enabled_edges[edge] = out
        return out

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
            return action == self.cmds[int(act[1:])].name_id
        return super()._matches(act, action, n_actions)


class _SharedTables:
    """The guard tables of the distinct edges, handed out per command (an edge's copies for
    several synchronisation vectors share its column)."""

    def __init__(self, tables: _GuardTables, column: list[int]) -> None:
        self.tables, self.column = tables, column

    def enabled(self, batch) -> list[np.ndarray | None]:
        out = self.tables.enabled(batch)
        return [out[k] for k in self.column]
