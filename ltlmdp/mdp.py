"""The labelled MDP: sparse choice rows, a mutable builder, validation at the edge.

A model has states ``0..n-1``. Each state owns a contiguous group of *choices*
(rows): the choices of state ``s`` are ``row_starts[s]:row_starts[s+1]``. Each
choice is one sparse row of successor probabilities (CSR: ``indptr``,
``succ``, ``prob``) and carries an action name. Labels are boolean masks over
states, one per atomic proposition. A Markov chain (DTMC) is an MDP with one
choice per state and ``kind == "dtmc"``.

A model may have several initial states (``initial_states``; ``initial`` is the
first), state valuations (:class:`StateValuations`: variable names and one row of
values per state, as built from a PRISM program), and reward structures of state
rewards (one value per state) and action rewards (one value per choice).

:class:`MDP` is frozen: its arrays are read-only and it is built once, through
:meth:`MDP.from_arrays`, :class:`MDPBuilder` or a reader in :mod:`ltlmdp.io`,
all of which validate; code whose data is valid by construction (the product,
the PRISM explorer) uses :meth:`MDP.from_trusted_arrays`, which only freezes.
Algorithms trust the invariants.

An entry of probability 0 is no transition: :meth:`MDP.from_arrays` (and with
it :class:`MDPBuilder` and every reader) drops such entries after checking
them, so every stored transition has a positive probability and every graph
built from :attr:`MDP.succ` has exactly the edges a run can take.
:attr:`MDP.n_transitions` counts those entries (as Storm does).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from types import MappingProxyType
from typing import TYPE_CHECKING, Literal

import numpy as np

from ltlmdp.errors import ModelError

if TYPE_CHECKING:  # scipy is imported where the matrix is made (a tenth of start-up)
    import scipy.sparse as sp

__all__ = ["MDP", "MDPBuilder", "StateValuations", "ROW_SUM_TOLERANCE", "DEADLOCK_ACTION"]

#: each choice's probabilities must sum to 1 within this tolerance
ROW_SUM_TOLERANCE = 1e-9
#: the action name given to the self-loop added to a deadlock state on request
DEADLOCK_ACTION = "__deadlock__"


#: the largest bound :func:`index_dtype` gives int32 for (one below int32's maximum, so that
#: ``bound + 1`` of a length array such as ``indptr`` fits too)
INT32_INDEX_LIMIT = 2 ** 31 - 2


def index_dtype(bound: int) -> type:
    """The index type of an array whose values lie in ``0..bound``: int32 when *bound* is
    at most :data:`INT32_INDEX_LIMIT`, else int64.

    The model's arrays take it from their sizes: ``row_starts`` (values up to
    ``n_choices``), ``indptr`` (up to ``n_transitions``) and ``succ`` (below
    ``n_states``), and derived arrays such as :attr:`MDP.choice_state` likewise.
    Arithmetic that can leave that range (``s * n_aut + q``, offsets summed over
    several models) must promote first: numpy keeps ``int32 * int`` in int32.

    >>> index_dtype(2 ** 31 - 2).__name__, index_dtype(2 ** 31 - 1).__name__
    ('int32', 'int64')
    """
    return np.int32 if bound <= INT32_INDEX_LIMIT else np.int64


def _index_array(values, bound: int) -> np.ndarray:
    """*values* as a 1-d integer array of :func:`index_dtype` (*bound*), without a copy when
    it has that type already. Values that do not fit int32 keep int64 (as before), so that
    validation reports them instead of a wrapped-around number."""
    dt = index_dtype(bound)
    a = values if isinstance(values, np.ndarray) else np.asarray(values)
    if a.dtype.kind not in "iu":
        a = np.asarray(a, dtype=np.int64)
    if a.dtype == dt:
        return a
    if dt is np.int32 and a.size and (a.min() < -2 ** 31 or a.max() > 2 ** 31 - 1):
        return a.astype(np.int64)
    return a.astype(dt)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    if a.flags.writeable:
        a = a.copy() if a.base is not None else a
        a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class StateValuations:
    """The variable valuation of every state.

    Attributes
    ----------
    names : tuple of str
        The variables, in declaration order.
    values : ndarray of int, shape (n_states, n_variables)
        Row ``s`` holds the values of state ``s`` (0/1 for a Boolean variable).
    is_bool : tuple of bool
        Which variables are Boolean.
    definitions : mapping of str to str
        Constants and formulas of the program the states come from, as PRISM
        expression text (``{"N": "6", "done": "pc1 = 3 & pc2 = 3"}``), so that
        expressions over the variables can be evaluated later (``--ltl`` atoms).
    """

    names: tuple[str, ...]
    values: np.ndarray
    is_bool: tuple[bool, ...]
    definitions: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        values = _frozen(np.asarray(self.values))
        if values.ndim != 2 or values.shape[1] != len(self.names) or len(self.is_bool) != len(self.names):
            raise ModelError(f"state valuations of shape {values.shape} for {len(self.names)} variables")
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "definitions", MappingProxyType(dict(self.definitions)))

    def column(self, name: str) -> np.ndarray:
        """The values of variable *name* over all states."""
        return self.values[:, self.names.index(name)]

    def of(self, state: int) -> dict[str, int | bool]:
        """``{variable: value}`` of *state* (Booleans as bool)."""
        row = self.values[state].tolist()
        return {n: bool(v) if b else int(v) for n, v, b in zip(self.names, row, self.is_bool)}

    def text(self, state: int, sep: str = " & ") -> str:
        """``[x=1 & b & !c]``: the valuation as Storm prints it (Booleans first)."""
        row = self.values[state].tolist()
        bools = [("" if v else "!") + n for n, v, b in zip(self.names, row, self.is_bool) if b]
        ints = [f"{n}={v}" for n, v, b in zip(self.names, row, self.is_bool) if not b]
        return "[" + sep.join(bools + ints) + "]"


@dataclass(frozen=True, eq=False)
class MDP:
    """A labelled Markov decision process in sparse choice-row form.

    Build one with :meth:`from_arrays`, :class:`MDPBuilder` or a reader, which
    validate. Code that makes a model from data it has validated itself (the
    product, the PRISM explorer, a sub-model of a model) uses
    :meth:`from_trusted_arrays`; do not call the constructor directly (it neither
    validates nor freezes).

    Attributes
    ----------
    row_starts : ndarray of int32 or int64, shape (n_states + 1,)
        Choices of state ``s`` are rows ``row_starts[s]:row_starts[s+1]``.
    indptr, succ, prob : ndarray
        CSR storage of the choice rows: the successors of choice ``c`` are
        ``succ[indptr[c]:indptr[c+1]]`` with probabilities ``prob[...]`` (float64).
        The three index arrays are int32 when their values fit and int64 otherwise,
        each by its own size (:func:`index_dtype`): ``row_starts`` by ``n_choices``,
        ``indptr`` by ``n_transitions``, ``succ`` by ``n_states``. On a model of
        int32 arrays, arithmetic on them stays int32 under numpy's rules (a
        product key ``s * n_aut + q`` wraps around past 2**31): promote first.
    choice_action : ndarray of int32, shape (n_choices,)
        Index into :attr:`action_names` of each choice's action.
    action_names : tuple of str
        The distinct action names.
    labels : mapping of str to ndarray of bool
        One mask over states per atomic proposition.
    initial : int
        The initial state.
    state_names : tuple of str or None
        Optional names or variable valuations of the states.
    state_rewards : mapping of str to ndarray of float
        Optional state reward models (kept from the input, not used by the checker).
    kind : "mdp" or "dtmc"
    deadlocks_fixed : tuple of int
        States that had no choice and got a self-loop (only with ``deadlocks="selfloop"``).
    initial_states : ndarray of int64
        All initial states, ``initial`` first (``[initial]`` unless given).
    valuations : StateValuations or None
        The variable valuation of each state, if known.
    action_rewards : mapping of str to ndarray of float
        Optional action reward models, one value per choice.
    reward_names : tuple of str
        The reward structures in the order of their declaration, when the input has one
        that the two mappings cannot tell (a PRISM file whose structures have state
        rewards, action rewards or neither); empty otherwise. Read the order from
        :attr:`reward_structures`.
    """

    row_starts: np.ndarray
    indptr: np.ndarray
    succ: np.ndarray
    prob: np.ndarray
    choice_action: np.ndarray
    action_names: tuple[str, ...]
    labels: Mapping[str, np.ndarray]
    initial: int
    state_names: tuple[str, ...] | None = None
    state_rewards: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    kind: Literal["mdp", "dtmc"] = "mdp"
    deadlocks_fixed: tuple[int, ...] = ()
    initial_states: np.ndarray | None = None
    valuations: StateValuations | None = None
    action_rewards: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    reward_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.initial_states is None:
            object.__setattr__(self, "initial_states", _frozen(np.array([self.initial], dtype=np.int64)))

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        return len(self.row_starts) - 1

    @property
    def n_choices(self) -> int:
        return len(self.indptr) - 1

    @property
    def n_transitions(self) -> int:
        """The number of stored transitions, all of positive probability."""
        return len(self.succ)

    # --------------------------------------------------------- derived arrays
    # (int32 when the indices fit: these are cached beside the model, and on the
    # product of a large model each int64 copy per transition costs 8 bytes each)
    @cached_property
    def choice_state(self) -> np.ndarray:
        """The state owning each choice, shape (n_choices,) (int32 if it fits, else int64)."""
        counts = np.diff(self.row_starts)
        return _frozen(np.repeat(np.arange(self.n_states, dtype=index_dtype(self.n_states)),
                                 counts))

    @cached_property
    def matrix(self) -> sp.csr_array:
        """The choice rows as a sparse (n_choices, n_states) matrix."""
        import scipy.sparse as sp

        return sp.csr_array(
            (self.prob, self.succ, self.indptr), shape=(self.n_choices, self.n_states)
        )

    @cached_property
    def transition_source(self) -> np.ndarray:
        """The choice of each stored transition, shape (n_transitions,) (int32 if it fits)."""
        return _frozen(np.repeat(np.arange(self.n_choices, dtype=index_dtype(self.n_choices)),
                                 np.diff(self.indptr)))

    @cached_property
    def transition_state(self) -> np.ndarray:
        """The state owning each stored transition, shape (n_transitions,) (int32 if it fits).

        The transitions of a state are contiguous (its choices' rows are), so
        this is non-decreasing and ``indptr[row_starts]`` delimits each state's range.
        """
        counts = np.diff(self.indptr[self.row_starts])
        return _frozen(np.repeat(np.arange(self.n_states, dtype=index_dtype(self.n_states)),
                                 counts))

    def choice_names(self) -> list[str]:
        """The action name of every choice."""
        names = self.action_names
        return [names[i] for i in self.choice_action.tolist()]

    def choices_of(self, state: int) -> range:
        """The choice rows of *state*."""
        return range(int(self.row_starts[state]), int(self.row_starts[state + 1]))

    def label_names(self) -> list[str]:
        return sorted(self.labels)

    def label_mask(self, name: str) -> np.ndarray:
        """The mask of label *name*; :class:`~ltlmdp.errors.LabelError` if unknown."""
        try:
            return self.labels[name]
        except KeyError:
            from ltlmdp.errors import LabelError
            from ltlmdp.util import did_you_mean

            raise LabelError(
                f"unknown label {name!r}{did_you_mean(name, self.labels)}"
                f" (the model has {', '.join(map(repr, sorted(self.labels))) or 'no labels'})"
            ) from None

    def labels_of(self, state: int) -> list[str]:
        return sorted(k for k, v in self.labels.items() if v[state])

    def successors(self, choice: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.indptr[choice], self.indptr[choice + 1]
        return self.succ[lo:hi], self.prob[lo:hi]

    @property
    def reward_structures(self) -> tuple[str, ...]:
        """The names of the reward structures in order: :attr:`reward_names` when given,
        else those of :attr:`state_rewards` and then the others of :attr:`action_rewards`
        (a structure in neither has reward 0 everywhere)."""
        if self.reward_names:
            return self.reward_names
        return tuple(dict.fromkeys([*self.state_rewards, *self.action_rewards]))

    def summary(self) -> dict:
        """The stable summary used by ``ltlmdp info --json``."""
        return {
            "kind": self.kind,
            "states": self.n_states,
            "choices": self.n_choices,
            "transitions": self.n_transitions,
            "initial": int(self.initial),
            "actions": len(self.action_names),
            "labels": {k: int(np.count_nonzero(v)) for k, v in sorted(self.labels.items())},
            "deadlocks_fixed": len(self.deadlocks_fixed),
        }

    def same_as(self, other: "MDP", *, names: bool = True) -> bool:
        """Structural equality: same matrices, actions, labels and initial states."""
        if (self.n_states, self.n_choices, self.n_transitions, self.initial) != (
            other.n_states, other.n_choices, other.n_transitions, other.initial
        ):
            return False
        if not (
            np.array_equal(self.row_starts, other.row_starts)
            and np.array_equal(self.indptr, other.indptr)
            and np.array_equal(self.succ, other.succ)
            and np.array_equal(self.prob, other.prob)
        ):
            return False
        if self.choice_names() != other.choice_names():
            return False
        if set(self.labels) != set(other.labels):
            return False
        if any(not np.array_equal(self.labels[k], other.labels[k]) for k in self.labels):
            return False
        if not np.array_equal(self.initial_states, other.initial_states):
            return False
        if names and self.state_names != other.state_names:
            return False
        return True

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_arrays(
        cls,
        row_starts: Sequence[int] | np.ndarray,
        indptr: Sequence[int] | np.ndarray,
        succ: Sequence[int] | np.ndarray,
        prob: Sequence[float] | np.ndarray,
        *,
        actions: Sequence[str] | np.ndarray | None = None,
        action_names: Sequence[str] | None = None,
        labels: Mapping[str, Sequence[bool] | np.ndarray] | None = None,
        initial: int = 0,
        state_names: Sequence[str] | None = None,
        state_rewards: Mapping[str, Sequence[float] | np.ndarray] | None = None,
        kind: Literal["mdp", "dtmc"] = "mdp",
        deadlocks: Literal["error", "selfloop"] = "error",
        initial_states: Sequence[int] | np.ndarray | None = None,
        valuations: StateValuations | None = None,
        action_rewards: Mapping[str, Sequence[float] | np.ndarray] | None = None,
        deadlocks_fixed: Sequence[int] | np.ndarray = (),
    ) -> "MDP":
        """Build and validate a model from CSR arrays.

        Parameters
        ----------
        row_starts : (n_states + 1,) ints
            Row group boundaries.
        indptr, succ, prob :
            CSR arrays of the choice rows.
        actions :
            Either one name per choice (strings), or, with *action_names*, one
            index into *action_names* per choice. Default: every choice is ``"a"``.
        labels :
            Boolean mask (or list of state ids is *not* accepted) per label.
        deadlocks :
            ``"error"`` (default) rejects states without a choice; ``"selfloop"``
            gives each a self-loop choice named ``__deadlock__`` and records them
            in :attr:`deadlocks_fixed`.
        initial_states :
            Several initial states (``initial`` is then the first of them).
        valuations :
            The variable valuation of each state.
        action_rewards :
            One value per choice per reward model (given before any self-loop is
            added; an added self-loop gets 0).
        deadlocks_fixed :
            States the caller already gave a self-loop for a deadlock (recorded
            in :attr:`deadlocks_fixed` with those added here).

        Entries of probability 0 are checked like any other (a successor in
        range, a number in [0, 1]) and then dropped: they are no transitions.
        A successor may be listed twice in a choice only if all but one of its
        entries are 0.

        Raises
        ------
        ModelError
            With attributes ``state`` and ``choice`` set where they apply.

        Examples
        --------
        >>> m = MDP.from_arrays([0, 1, 2], [0, 2, 3], [0, 1, 1], [0.5, 0.5, 1.0],
        ...                     actions=["go", "stay"], labels={"goal": [False, True]})
        >>> m.n_states, m.n_choices, m.n_transitions
        (2, 2, 3)
        >>> MDP.from_arrays([0, 1, 2], [0, 2, 3], [0, 1, 1], [1.0, 0.0, 1.0]).n_transitions
        2
        """
        # int32 when the sizes allow (index_dtype), from the lengths alone
        n_rows, n_ptr, n_succ = len(row_starts), len(indptr), len(succ)
        row_starts = _index_array(row_starts, max(n_ptr - 1, 0))
        indptr = _index_array(indptr, n_succ)
        succ = _index_array(succ, max(n_rows - 1, 0))
        prob = np.asarray(prob, dtype=np.float64)
        if row_starts.ndim != 1 or len(row_starts) < 2:
            raise ModelError("a model needs at least one state")
        n = len(row_starts) - 1
        n_choices = len(indptr) - 1
        if row_starts[0] != 0 or row_starts[-1] != n_choices or np.any(np.diff(row_starts) < 0):
            raise ModelError("row_starts must rise from 0 to the number of choices")
        if indptr[0] != 0 or indptr[-1] != len(succ) or np.any(np.diff(indptr) < 0):
            raise ModelError("indptr must rise from 0 to the number of transitions")
        if len(prob) != len(succ):
            raise ModelError("succ and prob must have the same length")

        # actions
        if actions is None:
            names: tuple[str, ...] = ("a",)
            choice_action = np.zeros(n_choices, dtype=np.int32)
        elif action_names is not None:
            names = tuple(action_names)
            choice_action = np.asarray(actions, dtype=np.int32)
            if len(choice_action) != n_choices:
                raise ModelError("one action per choice is needed")
            if n_choices and (choice_action.min() < 0 or choice_action.max() >= len(names)):
                raise ModelError("action index out of range")
        else:
            acts = list(actions)
            if len(acts) != n_choices:
                raise ModelError(f"{len(acts)} action names for {n_choices} choices")
            uniq, inv = np.unique(np.asarray(acts, dtype=object).astype(str), return_inverse=True)
            names = tuple(str(u) for u in uniq)
            choice_action = inv.astype(np.int32)

        given_fixed = np.asarray(deadlocks_fixed, dtype=np.int64)
        deadlocks_fixed = tuple(int(x) for x in given_fixed.tolist())
        empty = np.flatnonzero(np.diff(row_starts) == 0)
        if len(empty):
            if deadlocks == "error":
                raise ModelError(
                    f"state {int(empty[0])} has no choice (a deadlock; "
                    f"{len(empty)} such state(s)); expected at least one choice per state",
                    state=int(empty[0]))
            if deadlocks != "selfloop":
                raise ModelError(f"deadlocks must be 'error' or 'selfloop', not {deadlocks!r}")
            row_starts, indptr, succ, prob, choice_action, names = _add_selfloops(
                empty, row_starts, indptr, succ, prob, choice_action, names
            )
            n_choices = len(indptr) - 1
            deadlocks_fixed = tuple(sorted(set(deadlocks_fixed) | {int(s) for s in empty}))
            if action_rewards:
                kept = np.ones(n_choices, dtype=bool)
                kept[row_starts[empty]] = False
                action_rewards = {k: _spread(v, kept) for k, v in action_rewards.items()}

        _validate_rows(n, row_starts, indptr, succ, prob, names, choice_action)
        indptr, succ, prob = _drop_zeros(indptr, succ, prob)
        _check_duplicates(n, row_starts, indptr, succ, names, choice_action)

        if initial_states is not None:
            init_arr = np.asarray(initial_states, dtype=np.int64).ravel()
            if len(init_arr) == 0:
                raise ModelError("no initial state (expected at least one)")
            if np.any((init_arr < 0) | (init_arr >= n)):
                bad = int(init_arr[(init_arr < 0) | (init_arr >= n)][0])
                raise ModelError(f"initial state {bad} out of range (expected 0..{n - 1})")
            if len(np.unique(init_arr)) != len(init_arr):
                raise ModelError("an initial state is listed twice")
            initial = int(init_arr[0])
        else:
            init_arr = np.array([int(initial)], dtype=np.int64)
        if not 0 <= int(initial) < n:
            raise ModelError(f"initial state {initial} out of range (expected 0..{n - 1})")
        if valuations is not None and valuations.values.shape[0] != n:
            raise ModelError(f"valuations of {valuations.values.shape[0]} states for {n} states")
        arew: dict[str, np.ndarray] = {}
        for k, v in (action_rewards or {}).items():
            arr = np.asarray(v, dtype=np.float64)
            if arr.shape != (n_choices,):
                raise ModelError(f"action reward model {k!r} has {arr.shape} entries, "
                                 f"expected ({n_choices},)")
            arew[str(k)] = _frozen(arr)

        lab: dict[str, np.ndarray] = {}
        for k, v in (labels or {}).items():
            arr = np.asarray(v, dtype=bool)
            if arr.shape != (n,):
                raise ModelError(f"label {k!r} has {arr.shape} entries, expected ({n},)")
            lab[str(k)] = _frozen(arr)
        rew: dict[str, np.ndarray] = {}
        for k, v in (state_rewards or {}).items():
            arr = np.asarray(v, dtype=np.float64)
            if arr.shape != (n,):
                raise ModelError(f"reward model {k!r} has {arr.shape} entries, expected ({n},)")
            rew[str(k)] = _frozen(arr)
        if state_names is not None:
            if not (isinstance(state_names, tuple) and all(type(x) is str for x in state_names)):
                state_names = tuple(str(x) for x in state_names)
            if len(state_names) != n:
                raise ModelError(f"{len(state_names)} state names for {n} states")
        if kind not in ("mdp", "dtmc"):
            raise ModelError(f"kind must be 'mdp' or 'dtmc', not {kind!r}")
        if kind == "dtmc" and np.any(np.diff(row_starts) != 1):
            raise ModelError("a DTMC has exactly one choice per state")

        return cls.from_trusted_arrays(
            _frozen(row_starts), _frozen(indptr), _frozen(succ), _frozen(prob),
            _frozen(choice_action), names,
            labels=lab,
            initial=int(initial),
            state_names=state_names,
            state_rewards=rew,
            kind=kind,
            deadlocks_fixed=deadlocks_fixed,
            initial_states=_frozen(init_arr),
            valuations=valuations,
            action_rewards=arew,
        )

    @classmethod
    def from_trusted_arrays(
        cls,
        row_starts: np.ndarray,
        indptr: np.ndarray,
        succ: np.ndarray,
        prob: np.ndarray,
        choice_action: np.ndarray,
        action_names: tuple[str, ...],
        *,
        labels: Mapping[str, np.ndarray] | None = None,
        initial: int | None = None,
        state_names: tuple[str, ...] | None = None,
        state_rewards: Mapping[str, np.ndarray] | None = None,
        kind: Literal["mdp", "dtmc"] = "mdp",
        deadlocks_fixed: tuple[int, ...] = (),
        initial_states: np.ndarray | None = None,
        valuations: StateValuations | None = None,
        action_rewards: Mapping[str, np.ndarray] | None = None,
    ) -> "MDP":
        """A model from arrays its maker has validated: no check, no copy.

        For internal use by code that builds a model from data valid by
        construction (:meth:`from_arrays` after its checks, the product, the
        PRISM explorer, sub-models of a model); anything else goes through
        :meth:`from_arrays`. The arrays must already hold every invariant that
        :meth:`from_arrays` establishes (row groups rising from 0, CSR rows of
        positive probabilities summing to 1, successors in range, one label mask
        and one state reward per state, one action reward per choice, the index
        types of :func:`index_dtype`, ``choice_action`` int32, ``initial_states``
        int64), except where the caller says otherwise about its own sub-model.

        Every array (labels and rewards included) is made read-only in place:
        the caller hands them over and must not keep writing them (no copy is
        made, so a read-only view such as a zero-stride one stays a view). The
        mappings are wrapped read-only. *initial* defaults to the first of
        *initial_states*, *initial_states* to ``[initial]``.
        """
        def frozen(a: np.ndarray) -> np.ndarray:
            a = np.asarray(a)
            if a.flags.writeable:
                a.setflags(write=False)
            return a

        if initial is None:
            initial = int(initial_states[0]) if initial_states is not None else 0
        if initial_states is None:
            initial_states = np.array([initial], dtype=np.int64)
        return cls(
            row_starts=frozen(row_starts),
            indptr=frozen(indptr),
            succ=frozen(succ),
            prob=frozen(prob),
            choice_action=frozen(choice_action),
            action_names=tuple(action_names),
            labels=MappingProxyType({k: frozen(v) for k, v in (labels or {}).items()}),
            initial=int(initial),
            state_names=state_names,
            state_rewards=MappingProxyType({k: frozen(v) for k, v in (state_rewards or {}).items()}),
            kind=kind,
            deadlocks_fixed=tuple(deadlocks_fixed),
            initial_states=frozen(initial_states),
            valuations=valuations,
            action_rewards=MappingProxyType({k: frozen(v) for k, v in (action_rewards or {}).items()}),
        )

    def with_labels(self, labels: Mapping[str, np.ndarray]) -> "MDP":
        """A copy with *labels* added to (or replacing) the model's labels."""
        lab = dict(self.labels)
        for k, v in labels.items():
            arr = np.asarray(v, dtype=bool)
            if arr.shape != (self.n_states,):
                raise ModelError(f"label {k!r} has {arr.shape} entries, expected ({self.n_states},)")
            lab[k] = _frozen(arr)
        return replace(self, labels=MappingProxyType(lab))


def _spread(values, kept: np.ndarray) -> np.ndarray:
    """*values* (one per kept choice) spread over all choices, 0 at the others."""
    out = np.zeros(len(kept), dtype=np.float64)
    out[kept] = np.asarray(values, dtype=np.float64)
    return out


def _add_selfloops(empty, row_starts, indptr, succ, prob, choice_action, names):
    """Insert one self-loop choice for each state in *empty* (sorted)."""
    names = tuple(names)
    if DEADLOCK_ACTION in names:
        dl = names.index(DEADLOCK_ACTION)
    else:
        dl = len(names)
        names = names + (DEADLOCK_ACTION,)
    n = len(row_starts) - 1
    n_choices = int(row_starts[-1]) + len(empty)
    n_trans = int(indptr[-1]) + len(empty)
    # (every array in its index type: the sizes are known before anything is made)
    rs_type, ip_type = index_dtype(n_choices), index_dtype(n_trans)
    counts = np.diff(row_starts).astype(rs_type, copy=False)
    counts[empty] = 1
    new_row_starts = np.zeros(n + 1, dtype=rs_type)
    np.cumsum(counts, dtype=rs_type, out=new_row_starts[1:])
    # where old choices go
    is_new = np.zeros(n_choices, dtype=bool)
    is_new[new_row_starts[empty]] = True
    row_len = np.ones(n_choices, dtype=ip_type)
    row_len[~is_new] = np.diff(indptr)
    new_indptr = np.zeros(n_choices + 1, dtype=ip_type)
    np.cumsum(row_len, dtype=ip_type, out=new_indptr[1:])
    del row_len
    new_succ = np.empty(n_trans, dtype=index_dtype(n))
    new_prob = np.empty(n_trans, dtype=np.float64)
    # old transitions keep their relative order
    trans_is_new = np.zeros(new_indptr[-1], dtype=bool)
    trans_is_new[new_indptr[:-1][is_new]] = True
    new_succ[~trans_is_new] = succ
    new_prob[~trans_is_new] = prob
    new_succ[trans_is_new] = empty
    new_prob[trans_is_new] = 1.0
    new_act = np.empty(n_choices, dtype=np.int32)
    new_act[~is_new] = choice_action
    new_act[is_new] = dl
    del n
    return new_row_starts, new_indptr, new_succ, new_prob, new_act, names


def _validate_rows(n, row_starts, indptr, succ, prob, names, choice_action) -> None:
    """Raise ModelError naming the first offending state and action."""
    n_choices = len(indptr) - 1

    def where(c: int) -> tuple[int, str]:
        s = int(np.searchsorted(row_starts, c, side="right") - 1)
        return s, names[int(choice_action[c])] if len(names) else "?"

    def owner(t: int) -> int:
        return int(np.searchsorted(indptr, t, side="right") - 1)

    if len(succ):
        bad = np.flatnonzero((succ < 0) | (succ >= n))
        if len(bad):
            c = owner(int(bad[0]))
            s, a = where(c)
            raise ModelError(
                f"state {s}, action {a!r}: successor {int(succ[bad[0]])} out of range "
                f"(expected 0..{n - 1})",
                state=s, choice=c,
            )
        bad = np.flatnonzero(~np.isfinite(prob) | (prob < 0) | (prob > 1))
        if len(bad):
            c = owner(int(bad[0]))
            s, a = where(c)
            raise ModelError(
                f"state {s}, action {a!r}: probability {float(prob[bad[0]])!r} "
                "(expected a finite number in [0, 1])",
                state=s, choice=c,
            )
    lens = np.diff(indptr)
    if n_choices:
        sums = np.add.reduceat(prob, indptr[:-1]) if len(prob) else np.zeros(n_choices)
        sums = np.where(lens == 0, 0.0, sums)
        bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
        if len(bad):
            c = int(bad[0])
            s, a = where(c)
            raise ModelError(
                f"state {s}, action {a!r}: probabilities sum to {sums[c]:.12g} "
                f"(expected 1 within {ROW_SUM_TOLERANCE:g})",
                state=s, choice=c,
            )


def _drop_zeros(indptr: np.ndarray, succ: np.ndarray, prob: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSR arrays without their entries of probability 0 (the same arrays if there are none)."""
    zero = prob == 0.0
    if not zero.any():
        return indptr, succ, prob
    keep = ~zero
    dt = index_dtype(len(keep) - int(np.count_nonzero(zero)))
    kept = np.empty(len(keep) + 1, dtype=dt)
    kept[0] = 0
    np.cumsum(keep, dtype=dt, out=kept[1:])
    return kept[indptr], succ[keep], prob[keep]


def _check_duplicates(n, row_starts, indptr, succ, names, choice_action) -> None:
    """Raise ModelError if a choice lists a successor twice (rows sorted by successor need no sort)."""
    if len(succ) <= 1:
        return
    n_choices = len(indptr) - 1
    # a step that does not increase is fine only where a new row starts (no per-transition
    # row index unless there is a suspect)
    not_rising = succ[1:] <= succ[:-1]
    cut = indptr[1:-1]
    not_rising[cut[(cut > 0) & (cut < len(succ))] - 1] = False
    if not not_rising.any():
        return
    same_row = np.repeat(np.arange(n_choices), np.diff(indptr))
    key = same_row * np.int64(n) + succ
    order = np.argsort(key, kind="stable")
    dup = np.flatnonzero(np.diff(key[order]) == 0)
    if len(dup):
        t = int(order[dup[0] + 1])
        c = int(same_row[t])
        s = int(np.searchsorted(row_starts, c, side="right") - 1)
        a = names[int(choice_action[c])] if len(names) else "?"
        raise ModelError(
            f"state {s}, action {a!r}: successor {int(succ[t])} is listed twice "
            "(expected each successor once per choice)",
            state=s, choice=c,
        )


class MDPBuilder:
    """A mutable model under construction; :meth:`build` validates and freezes it.

    Examples
    --------
    >>> b = MDPBuilder()
    >>> s0 = b.add_state(labels=["start"])
    >>> s1 = b.add_state(labels=["goal"])
    >>> b.add_choice(s0, "go", {s1: 0.9, s0: 0.1})
    >>> b.add_choice(s1, "stay", {s1: 1.0})
    >>> m = b.build()
    >>> m.n_states, m.n_choices, m.label_names()
    (2, 2, ['goal', 'start'])
    """

    def __init__(self) -> None:
        self._labels: list[set[str]] = []
        self._names: list[str | None] = []
        self._choices: list[tuple[int, str, dict[int, float]]] = []
        self._declared_labels: set[str] = set()
        self.initial = 0

    @property
    def n_states(self) -> int:
        return len(self._labels)

    def add_state(self, labels: Iterable[str] = (), name: str | None = None) -> int:
        """Add a state; returns its id."""
        self._labels.append(set(labels))
        self._names.append(name)
        return len(self._labels) - 1

    def add_states(self, count: int) -> range:
        start = len(self._labels)
        for _ in range(count):
            self.add_state()
        return range(start, start + count)

    def declare_label(self, name: str) -> None:
        """Make *name* a label of the model even if no state carries it."""
        self._declared_labels.add(name)

    def label(self, state: int, *names: str) -> None:
        self._labels[state].update(names)

    def add_choice(self, state: int, action: str, successors: Mapping[int, float]) -> None:
        """Add a choice of *state* named *action* with the given successor distribution."""
        self._choices.append((int(state), str(action), dict(successors)))

    def set_initial(self, state: int) -> None:
        self.initial = int(state)

    def build(self, *, deadlocks: Literal["error", "selfloop"] = "error",
              kind: Literal["mdp", "dtmc"] = "mdp") -> MDP:
        n = len(self._labels)
        if n == 0:
            raise ModelError("a model needs at least one state")
        order = sorted(range(len(self._choices)), key=lambda i: self._choices[i][0])
        counts = np.zeros(n, dtype=np.int64)
        indptr = [0]
        succ: list[int] = []
        prob: list[float] = []
        acts: list[str] = []
        for i in order:
            s, a, dist = self._choices[i]
            if not 0 <= s < n:
                raise ModelError(f"choice {a!r} for unknown state {s} (expected 0..{n - 1})")
            counts[s] += 1
            for t in sorted(dist):
                succ.append(t)
                prob.append(dist[t])
            indptr.append(len(succ))
            acts.append(a)
        row_starts = np.concatenate([[0], np.cumsum(counts)])
        names = set().union(*self._labels) | self._declared_labels
        labels = {k: np.array([k in ls for ls in self._labels], dtype=bool) for k in names}
        state_names = None
        if any(x is not None for x in self._names):
            state_names = [x if x is not None else str(i) for i, x in enumerate(self._names)]
        return MDP.from_arrays(
            row_starts, indptr, succ, prob, actions=acts, labels=labels,
            initial=self.initial, state_names=state_names, kind=kind, deadlocks=deadlocks,
        )
