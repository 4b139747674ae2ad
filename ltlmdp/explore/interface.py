"""The seam between a model language and the explorer: what a state generator provides.

See the package docstring (:mod:`ltlmdp.explore`) for the contract in prose. This
module holds its types: :class:`StateGenerator` (the protocol a language
implements), :class:`Batch` (states handed to it), :class:`ChoiceBlock` and
:class:`Expansion` (what it hands back) and :class:`LenientFailure`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from ltlmdp.explore.encoding import Encoding

__all__ = ["StateGenerator", "Batch", "ChoiceBlock", "Expansion", "LenientFailure"]


class _Columns(Sequence):
    """The variables' columns of a batch, each decoded on first use."""

    __slots__ = ("_keys", "_enc", "_cols", "_raw")

    def __init__(self, keys: np.ndarray, enc: Encoding, cols: list | None = None) -> None:
        self._keys = keys
        self._enc = enc
        self._cols = cols if cols is not None else [None] * len(enc.variables)
        self._raw: list = [None] * len(enc.variables)

    def __len__(self) -> int:
        return len(self._cols)

    def raw(self, i: int) -> np.ndarray:
        """The stored field of variable *i* (``value - low``, int64)."""
        r = self._raw[i]
        if r is None:
            r = self._raw[i] = self._enc.raw(self._keys, i)
        return r

    def __getitem__(self, i):  # type: ignore[override]
        c = self._cols[i]
        if c is None:
            enc = self._enc
            r = self.raw(i)
            if enc.is_bool[i]:
                c = r.astype(bool)
            elif enc.low[i]:
                c = r + enc.low[i]
            else:
                c = r
            self._cols[i] = c
        return c


class Batch:
    """States handed to a generator: their keys and, decoded on demand, their variables.

    Attributes
    ----------
    keys : ndarray of int64, shape (n, encoding.words)
        The encoded states, in exploration order.
    encoding : Encoding
        Their layout (the generator's own).
    columns : sequence of ndarray
        ``columns[i]``: the values of variable ``i`` over the batch (int64, or bool for a
        Boolean variable), decoded when first read.
    """

    __slots__ = ("keys", "encoding", "columns")

    def __init__(self, keys: np.ndarray, encoding: Encoding, columns: _Columns | None = None) -> None:
        self.keys = keys
        self.encoding = encoding
        self.columns = columns if columns is not None else _Columns(keys, encoding)

    def __len__(self) -> int:
        return len(self.keys)

    def describe(self, i: int) -> str:
        """The valuation of state *i* of the batch as text: ``x=1, b=true``."""
        return self.encoding.describe(self.keys[i])

    def take(self, idx: np.ndarray) -> "Batch":
        """The sub-batch of the states *idx* (decoded columns carried over)."""
        cols = [None if c is None else c[idx] for c in self.columns._cols]  # type: ignore[attr-defined]
        keys = self.keys[idx]
        return Batch(keys, self.encoding, _Columns(keys, self.encoding, cols))


class ChoiceBlock:
    """Choices of some states of a batch (one action, or one command, typically).

    ``state[c]`` is the batch index of choice ``c`` (non-decreasing), ``action[c]`` an
    index into the generator's ``action_names``, ``count[c]`` its number of entries; the
    entries of the choices follow one another in ``succ`` (successor keys, shape
    ``(T, words)``) and ``prob`` (shape ``(T,)``). An entry of probability 0 is no
    transition (the explorer drops it). The order of the entries of a choice is the order
    in which the explorer meets (and numbers) new states.

    A block made by :meth:`padded` (every choice ``width`` entries) keeps its arrays in
    that shape (``succ2``: ``(n, width, words)``, ``prob2``: ``(n, width)``); ``succ``,
    ``prob`` and ``count`` are then made when first read.
    """

    __slots__ = ("state", "action", "width", "succ2", "prob2", "_count", "_succ", "_prob")

    def __init__(self, state: np.ndarray, action: np.ndarray, count: np.ndarray,
                 succ: np.ndarray, prob: np.ndarray) -> None:
        self.state, self.action = state, action
        self._count, self._succ, self._prob = count, succ, prob
        self.width: int | None = None
        self.succ2 = self.prob2 = None

    @classmethod
    def padded(cls, state: np.ndarray, action: np.ndarray | int, succ: np.ndarray,
               prob: np.ndarray) -> "ChoiceBlock":
        """A block whose choices all have ``w`` entries: *succ* of shape ``(n, w, words)``,
        *prob* of shape ``(n, w)`` (pad with probability 0; a broadcast view is fine)."""
        n, w = prob.shape
        act = np.full(n, action, dtype=np.int32) if np.isscalar(action) else action
        b = cls(state, act, None, None, None)  # type: ignore[arg-type]
        b.width, b.succ2, b.prob2 = w, succ, prob
        return b

    @property
    def count(self) -> np.ndarray:
        if self._count is None:
            self._count = np.full(len(self.state), self.width, dtype=np.int64)
        return self._count

    @property
    def succ(self) -> np.ndarray:
        if self._succ is None:
            self._succ = self.succ2.reshape(-1, self.succ2.shape[-1])
        return self._succ

    @property
    def prob(self) -> np.ndarray:
        if self._prob is None:
            self._prob = np.ascontiguousarray(self.prob2).reshape(-1)
        return self._prob

    def take(self, keep: np.ndarray) -> "ChoiceBlock":
        """The block of the choices where the boolean *keep* holds."""
        if self.width is not None:
            b = ChoiceBlock.padded(self.state[keep], self.action[keep], self.succ2[keep],
                                   self.prob2[keep])
            return b
        ent = np.repeat(keep, self.count)
        return ChoiceBlock(self.state[keep], self.action[keep], self.count[keep], self.succ[ent],
                           self.prob[ent])

    def at(self, states: np.ndarray) -> "ChoiceBlock":
        """The same block with the states renumbered: choice ``c`` at ``states[state[c]]``."""
        if self.width is not None:
            return ChoiceBlock.padded(states[self.state], self.action, self.succ2, self.prob2)
        return ChoiceBlock(states[self.state], self.action, self.count, self.succ, self.prob)


@dataclass
class Expansion:
    """What :meth:`StateGenerator.expand` returns: the blocks of choices, in the order a
    state's choices are to be listed (block by block), and with ``lenient=True`` the
    states that break the semantics (a boolean mask over the batch, or None: none); such
    states have no choice in the blocks."""

    blocks: list[ChoiceBlock]
    bad: np.ndarray | None = None


class LenientFailure(Exception):
    """Raised by :meth:`StateGenerator.expand` with ``lenient=True`` for a state whose
    expansion cannot even be computed (an expression that fails on it); ``index`` is its
    position in the batch. The explorer sets the state aside and asks again."""

    def __init__(self, index: int) -> None:
        super().__init__(f"state {index} of the batch cannot be expanded")
        self.index = index


@runtime_checkable
class StateGenerator(Protocol):
    """The states of a model, for the explorer (see :mod:`ltlmdp.explore`)."""

    #: the model's file (errors the explorer raises name it)
    source: str
    #: ``"mdp"`` or ``"dtmc"`` (the choices of a DTMC state are merged uniformly)
    kind: Literal["mdp", "dtmc"]
    #: the state layout, made from the model's variables
    encoding: Encoding
    #: the names of the action ids that choices carry
    action_names: Sequence[str]
    #: label names, and reward structures with state / action rewards
    label_names: Sequence[str]
    state_reward_names: Sequence[str]
    action_reward_names: Sequence[str]
    #: constants and formulas kept beside the valuations (name -> expression text)
    definitions: Mapping[str, str]

    def initial_states(self, limit: int) -> np.ndarray:
        """The initial states' keys, ``(n, words)``, in their order (at most *limit*)."""
        ...

    def expand(self, batch: Batch, *, lenient: bool = False) -> Expansion:
        """The choices of every state of *batch*."""
        ...

    def labels(self, batch: Batch) -> dict[str, np.ndarray]:
        """Per label name, a boolean array over the batch."""
        ...

    def state_rewards(self, batch: Batch) -> dict[str, np.ndarray]:
        """Per name in ``state_reward_names``, a float array over the batch."""
        ...

    def action_rewards(self, batch: Batch, state: np.ndarray, action: np.ndarray) -> dict[str, np.ndarray]:
        """Per name in ``action_reward_names``, the reward of each choice given by its state
        (batch index) and action id."""
        ...

    def error(self, message: str) -> Exception:
        """The exception to raise for a problem the explorer finds (a deadlock, a reward
        that is not finite), naming the model's file."""
        ...
