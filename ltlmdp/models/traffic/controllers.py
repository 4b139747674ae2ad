"""Finite-memory controllers run on many simulated runs at once, and the naive controller's chain."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ltlmdp.automata.rabin import RabinAutomaton
from ltlmdp.errors import PolicyError
from ltlmdp.mdp import MDP
from ltlmdp.models.traffic.params import NAIVE_CYCLE
from ltlmdp.product import concat_ranges

__all__ = ["Controller", "NaiveController", "AutomatonPolicyController", "naive_chain"]


class Controller(Protocol):
    """A finite-memory controller run on many simulator runs at once.

    ``start(states)`` returns the memory after observing the initial abstract
    states (one per run); ``act(memory, states)`` returns ``(actions, memory)``
    where *states* are the abstract states just entered (the initial ones at
    the first call) and *actions* index :data:`ACTIONS`.
    """

    def start(self, states: np.ndarray) -> np.ndarray: ...

    def act(self, memory: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class NaiveController:
    """The paper's naive controller: a fixed cycle of phases, ignoring the queues.

    Its memory is the phase counter (0 at the start). Default cycle
    :data:`NAIVE_CYCLE`: (1,2) for 3 steps, then (3,4) for 3 steps.
    """

    cycle: tuple[int, ...] = NAIVE_CYCLE

    def start(self, states: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(states), dtype=np.int64)

    def act(self, memory: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cyc = np.asarray(self.cycle)
        return cyc[memory], (memory + 1) % len(cyc)


@dataclass(frozen=True, eq=False)
class AutomatonPolicyController:
    """A stationary product policy as a controller: memory is the automaton state.

    Parameters
    ----------
    automaton : RabinAutomaton
        Read on the label of each abstract state entered (the product convention).
    table : ndarray of int, shape (n_mdp_states, automaton.n_states)
        The action (index into :data:`ACTIONS`) at each (MDP state, automaton state).
    letters : ndarray of int, shape (n_mdp_states,)
        The automaton letter of each MDP state (``ltlmdp.product.state_letters``).
    """

    automaton: RabinAutomaton
    table: np.ndarray
    letters: np.ndarray

    def start(self, states: np.ndarray) -> np.ndarray:
        return self.automaton.delta[self.automaton.initial, self.letters[states]].astype(np.int64)

    def act(self, memory: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.table[states, memory], memory

    def advance(self, memory: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The automaton state after entering *states*."""
        return self.automaton.delta[memory, self.letters[states]].astype(np.int64)


def naive_chain(model: MDP, cycle: Sequence[int] = NAIVE_CYCLE) -> tuple[MDP, np.ndarray, np.ndarray]:
    """The abstraction composed with the naive controller's phase counter.

    State ``s * len(cycle) + k`` is MDP state ``s`` with phase ``k``; its single
    choice is the MDP choice of action ``cycle[k]`` at ``s``, leading to phase
    ``(k + 1) % len(cycle)``. The result is an MDP with one choice per state
    (a Markov chain in choice-row form) with the model's labels; its product
    with an automaton and the policy "the only choice" is the naive
    controller's product chain.

    Returns
    -------
    (MDP, state_mdp, phase)
        The chain and, per chain state, the MDP state and the phase.
    """
    cyc = np.asarray(cycle, dtype=np.int64)
    k = len(cyc)
    if k == 0 or cyc.min() < 0:
        raise PolicyError(f"naive cycle {list(cycle)!r}; expected a non-empty list of action indices")
    counts = np.diff(model.row_starts)
    n = model.n_states
    s = np.repeat(np.arange(n), k)
    ph = np.tile(np.arange(k), n)
    if np.any(cyc[ph] >= counts[s]):
        raise PolicyError("the naive cycle names an action some state does not have")
    choice = model.row_starts[s] + cyc[ph]
    lens = np.diff(model.indptr)[choice]
    tr = concat_ranges(model.indptr[choice], lens)
    nxt_phase = np.repeat((ph + 1) % k, lens)
    succ = model.succ[tr].astype(np.int64) * k + nxt_phase   # (int32 * k could wrap around)
    indptr = np.concatenate([[0], np.cumsum(lens)])
    labels = {name: np.repeat(m, k) for name, m in model.labels.items()}
    chain = MDP.from_arrays(np.arange(n * k + 1), indptr, succ, model.prob[tr],
                            actions=model.choice_action[choice], action_names=model.action_names,
                            labels=labels, initial=model.initial * k, kind="dtmc")
    return chain, s, ph
