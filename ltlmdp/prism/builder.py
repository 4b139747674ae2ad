"""The explicit builder of a PRISM program: its state generator behind the explorer.

:func:`build` hands a :class:`~ltlmdp.prism.generator.PrismGenerator` (the program's
semantics, vectorised over batches of states) to :func:`ltlmdp.explore.explore` (the
reachable states, their order, the index, the assembly of the model). The result is
an ordinary :class:`~ltlmdp.mdp.MDP` with the program's labels (plus ``init`` and
``deadlock``), one action name per choice (the command's action, or ``MODULE:LINE``
for an unlabelled command), reward structures and the state valuations; states are
numbered in breadth-first order (:mod:`ltlmdp.explore.explorer`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ltlmdp.explore import CHUNK, DEFAULT_STATE_LIMIT, TERMINAL_ACTION, Batch, Deadlocks, Strategy
from ltlmdp.explore import ExploreStats as BuildStats
from ltlmdp.explore import explore
from ltlmdp.mdp import MDP
from ltlmdp.prism import ast
from ltlmdp.prism.compile import EvalError, compile_expr
from ltlmdp.prism.generator import PrismGenerator
from ltlmdp.prism.program import Program

__all__ = ["build", "BuildStats", "DEFAULT_STATE_LIMIT", "CHUNK", "TERMINAL_ACTION"]


def build(program: Program, *, deadlocks: Deadlocks = "selfloop",
          limit: int = DEFAULT_STATE_LIMIT,
          progress: Callable[[int, int], None] | None = None,
          terminal: ast.Expr | None = None, rewards: bool = True,
          strategy: Strategy = "auto",
          generator: Callable[..., PrismGenerator] = PrismGenerator) -> tuple[MDP, BuildStats]:
    """The reachable MDP (or DTMC) of a checked program.

    Parameters
    ----------
    program :
        From :func:`ltlmdp.prism.program.check`.
    deadlocks :
        ``"selfloop"`` (default, as PRISM and Storm do) gives each state without an
        enabled command a self-loop (labelled ``deadlock``, listed in
        ``MDP.deadlocks_fixed``); ``"error"`` refuses such a state.
    limit :
        Largest number of reachable states accepted.
    progress :
        Called after every chunk with (states expanded, states found).
    terminal :
        A Boolean expression over the variables (checked and folded, as the
        program's): the states where it holds are not expanded, each gets one
        self-loop of action ``__terminal__`` instead (as Storm does for states that
        decide the properties it builds for). Reachability of them, and of anything
        decided before them, is unchanged; nothing beyond them is built.
    rewards :
        Build the reward structures (default); with False the model has none (as Storm
        builds only the reward models its properties name): a query of probabilities
        needs none, and each costs 8 bytes per state or choice.
    strategy :
        The explorer's strategy (``"auto"``, ``"layered"``, ``"box"``): the same model
        whichever (:func:`ltlmdp.explore.explore`).
    generator :
        The state generator's class, called as ``generator(program, rewards=...)``: the
        PRISM program's, or one derived from it for a language translated into a
        checked program (JANI: :class:`ltlmdp.jani.generator.JaniGenerator`).

    Raises
    ------
    PrismError
        A probability or an assignment that breaks the semantics (naming the
        command and the state), or a deadlock with ``deadlocks="error"``.
    StateLimitError
        More than *limit* reachable states.
    """
    if deadlocks not in ("error", "selfloop"):
        raise ValueError(f"deadlocks must be 'error' or 'selfloop', not {deadlocks!r}")
    gen = generator(program, rewards=rewards)
    stop = None
    if terminal is not None:
        f = compile_expr(terminal, program.var_index, [v.type for v in program.variables],
                         program.var_ranges)

        def stop(batch: Batch) -> np.ndarray:
            with np.errstate(all="ignore"):
                try:
                    return np.broadcast_to(np.asarray(f(batch.columns), dtype=bool), (len(batch),))
                except EvalError:   # not cutting is sound; the property reports the error
                    return np.zeros(len(batch), dtype=bool)

    return explore(gen, deadlocks=deadlocks, limit=limit, progress=progress, terminal=stop,
                   strategy=strategy)
