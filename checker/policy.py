"""Policy types and their JSON form (see ``docs/policies.md``).

Three kinds of policy can be verified:

- a *product policy*: an int64 array with one global choice row of
  ``product.mdp`` per product state (the project-wide convention);
- a :class:`MemorylessPolicy` of the MDP: one choice per MDP state;
- a :class:`FiniteMemoryController`: memory states, an initial memory, an
  update on the label of each entered state (letters over ``aps`` as in
  :mod:`ltlmdp.automata.rabin`), and a choice per (MDP state, memory state).

The controller reads labels like the product does: the memory is updated on
the label of every state entered, the initial state included, before the
controller picks that state's action. A product policy is therefore a
controller whose memory is the automaton state (:func:`controller_from_product_policy`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlmdp.errors import PolicyError
from ltlmdp.mdp import MDP
from ltlmdp.product import Product
from ltlmdp.util import atomic_output, did_you_mean

__all__ = [
    "MemorylessPolicy",
    "FiniteMemoryController",
    "controller_from_product_policy",
    "check_product_policy",
    "policy_to_json",
    "policy_from_json",
    "read_policy",
    "write_policy",
    "POLICY_FORMAT",
    "OBJECTIVES",
]

#: the ``format`` field of every policy file
POLICY_FORMAT = "ltlmdp-policy"
#: the objectives a product policy can be written for (``check`` writes ``pmin`` with ``--pmin``)
OBJECTIVES = ("pmax", "pmin")


@dataclass(frozen=True, eq=False)
class MemorylessPolicy:
    """One choice per MDP state: ``choice[s]`` is a global choice row of the model."""

    choice: np.ndarray

    @classmethod
    def from_actions(cls, model: MDP, actions: Mapping[int, str] | list[str]) -> "MemorylessPolicy":
        """From an action name per state (a list indexed by state, or a mapping)."""
        items = enumerate(actions) if isinstance(actions, list) else actions.items()
        choice = np.full(model.n_states, -1, dtype=np.int64)
        for s, a in items:
            choice[int(s)] = _choice_by_name(model, int(s), str(a))
        missing = np.flatnonzero(choice < 0)
        if len(missing):
            raise PolicyError(f"the policy gives no action for state {int(missing[0])} "
                              f"({len(missing)} state(s) without one)")
        return cls(choice)


@dataclass(frozen=True, eq=False)
class FiniteMemoryController:
    """A finite-memory controller of an MDP.

    Attributes
    ----------
    aps : tuple of str
        The labels the memory update reads; letter bit j is ``aps[j]``.
    initial : int
        Memory before the initial state's label is read.
    update : ndarray of int64, shape (n_memory, 2**len(aps))
        Next memory state per (memory, letter of the entered state).
    choice : ndarray of int64, shape (n_model_states, n_memory)
        Global model choice row per (MDP state, memory); ``-1`` where undefined
        (an error only if the controlled run can reach that pair).
    memory_names : tuple of str or None
    """

    aps: tuple[str, ...]
    initial: int
    update: np.ndarray
    choice: np.ndarray
    memory_names: tuple[str, ...] | None = None

    @property
    def n_memory(self) -> int:
        return self.update.shape[0]


def _choice_by_name(model: MDP, s: int, action: str, local: int | None = None) -> int:
    if not 0 <= s < model.n_states:
        raise PolicyError(f"the policy names state {s}; the model has states 0..{model.n_states - 1}")
    rows = model.choices_of(s)
    names = [model.action_names[int(model.choice_action[c])] for c in rows]
    if local is not None:
        if not 0 <= local < len(names) or names[local] != action:
            raise PolicyError(f"state {s}: choice {local} is not action {action!r} "
                              f"(the state's actions: {names})")
        return rows.start + local
    if action not in names:
        raise PolicyError(f"state {s} has no action {action!r}{did_you_mean(action, names)} "
                          f"(its actions: {', '.join(names)})")
    return rows.start + names.index(action)


def check_product_policy(product: Product, policy: np.ndarray) -> np.ndarray:
    """Validate a product policy array (one own choice row per product state); returns it as int64."""
    pol = np.asarray(policy)
    mdp = product.mdp
    if pol.shape != (mdp.n_states,) or not np.issubdtype(pol.dtype, np.integer):
        raise PolicyError(f"a product policy is an integer array of shape ({mdp.n_states},), "
                          f"got {pol.dtype} of shape {pol.shape}")
    pol = pol.astype(np.int64)
    bad = np.flatnonzero((pol < mdp.row_starts[:-1]) | (pol >= mdp.row_starts[1:]))
    if len(bad):
        p = int(bad[0])
        raise PolicyError(f"product state {p}: choice {int(pol[p])} is not one of its choices "
                          f"{int(mdp.row_starts[p])}..{int(mdp.row_starts[p + 1]) - 1}")
    return pol


def controller_from_product_policy(product: Product, policy: np.ndarray) -> FiniteMemoryController:
    """The finite-memory controller of the MDP whose memory is the automaton state."""
    pol = check_product_policy(product, policy)
    aut = product.automaton
    choice = np.full((product.model.n_states, aut.n_states), -1, dtype=np.int64)
    local = pol - product.mdp.row_starts[:-1]
    choice[product.state_mdp, product.state_aut] = product.model.row_starts[product.state_mdp] + local
    return FiniteMemoryController(aut.aps, aut.initial, np.asarray(aut.delta, dtype=np.int64), choice,
                                  aut.state_names)


# ---------------------------------------------------------------------- JSON

def policy_to_json(policy: Any, *, product: Product | None = None, model: MDP | None = None,
                   objective: str | None = None) -> dict:
    """The JSON object of a policy (see ``docs/policies.md``).

    A product policy (array) needs *product*; the other kinds need *model*. A
    product policy records *objective* (``"pmax"``, or ``"pmin"`` for a policy
    that maximises the negation) when given.
    """
    if objective is not None and objective not in OBJECTIVES:
        raise PolicyError(f"objective {objective!r} (expected one of {', '.join(OBJECTIVES)})")
    if isinstance(policy, MemorylessPolicy):
        if model is None:
            raise PolicyError("writing a memoryless policy needs the model")
        doc = {
            "format": POLICY_FORMAT, "version": 1, "kind": "memoryless",
            "actions": [
                {"state": s, "action": model.action_names[int(model.choice_action[c])],
                 "choice": int(c - model.row_starts[s])}
                for s, c in enumerate(policy.choice.tolist())
            ],
        }
        _add_valuations(doc["actions"], model, "state")
        return doc
    if isinstance(policy, FiniteMemoryController):
        if model is None:
            raise PolicyError("writing a controller needs the model")
        ss, ms = np.nonzero(policy.choice >= 0)
        cs = policy.choice[ss, ms]
        doc = {
            "format": POLICY_FORMAT, "version": 1, "kind": "controller",
            "aps": list(policy.aps),
            "memory_states": list(policy.memory_names) if policy.memory_names else policy.n_memory,
            "initial_memory": policy.initial,
            "update": policy.update.tolist(),
            "actions": [
                {"state": int(s), "memory": int(m),
                 "action": model.action_names[int(model.choice_action[c])],
                 "choice": int(c - model.row_starts[s])}
                for s, m, c in zip(ss.tolist(), ms.tolist(), cs.tolist())
            ],
        }
        _add_valuations(doc["actions"], model, "state")
        return doc
    if product is None:
        raise PolicyError("writing a product policy needs the product")
    pol = check_product_policy(product, policy)
    mdp = product.mdp
    aut = product.automaton
    acts = mdp.choice_action[pol]
    doc = {
        "format": POLICY_FORMAT, "version": 1, "kind": "product",
        "automaton": {"states": aut.n_states, "aps": list(aut.aps), "initial": aut.initial,
                      "update": np.asarray(aut.delta).tolist()},
        "initial": int(product.initial),
        "states": [
            {"product_state": p, "mdp_state": s, "automaton_state": q,
             "action": mdp.action_names[a], "choice": int(c - r)}
            for p, (s, q, a, c, r) in enumerate(zip(
                product.state_mdp.tolist(), product.state_aut.tolist(), acts.tolist(),
                pol.tolist(), mdp.row_starts[:-1].tolist()))
        ],
    }
    if objective is not None:
        doc["objective"] = objective
    _add_valuations(doc["states"], product.model, "mdp_state")
    return doc


def _add_valuations(entries: list[dict], model: MDP, key: str) -> None:
    """Give each entry the variable valuation of its model state ``entry[key]``, if known."""
    val = model.valuations
    if val is None:
        return
    names, flags = val.names, val.is_bool
    rows = val.values.tolist()
    for e in entries:
        row = rows[e[key]]
        e["valuation"] = {n: bool(x) if b else x for n, x, b in zip(names, row, flags)}


def _get(obj: Mapping, key: str, where: str) -> Any:
    try:
        return obj[key]
    except (KeyError, TypeError):
        raise PolicyError(f"{where}: missing field {key!r}") from None


def _int(value: Any, what: str) -> int:
    """*value* as an int; PolicyError unless it is a JSON integer (not a bool, not 1.5)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise PolicyError(f"{what} is {json.dumps(value)[:30] if _plain(value) else type(value).__name__}"
                          " (expected an integer)")
    return value


def _plain(value: Any) -> bool:
    return isinstance(value, str | int | float | bool) or value is None


def _entries(data: Mapping, key: str, where: str) -> list:
    items = _get(data, key, where)
    if not isinstance(items, list):
        raise PolicyError(f"{where}: {key!r} is not a list (expected a list of entries)")
    return items


class _Lines:
    """The line of the k-th element of a top-level list in the policy text (for messages)."""

    def __init__(self, text: str | None) -> None:
        self.text = text
        self._cache: dict[str, list[int]] = {}

    def of(self, key: str, k: int) -> int | None:
        if self.text is None:
            return None
        if key not in self._cache:
            self._cache[key] = _element_lines(self.text, key)
        lines = self._cache[key]
        return lines[k] if k < len(lines) else None


def _element_lines(text: str, key: str) -> list[int]:
    """1-based lines where the elements of the list ``"key": [...]`` start (first such list)."""
    import re

    m = re.search(r'"%s"\s*:\s*\[' % re.escape(key), text)
    if m is None:
        return []
    dec = json.JSONDecoder()
    skip = re.compile(r"[\s,]*")
    out: list[int] = []
    pos, line, i = 0, 1, m.end()
    try:
        while True:
            i = skip.match(text, i).end()  # type: ignore[union-attr]
            if i >= len(text) or text[i] == "]":
                return out
            line += text.count("\n", pos, i)
            pos = i
            out.append(line)
            _, i = dec.raw_decode(text, i)
    except (ValueError, RecursionError):
        return out


@contextmanager
def _at(lines: _Lines, key: str, k: int) -> Iterator[None]:
    """Give a PolicyError raised for entry *k* of list *key* that entry's line."""
    try:
        yield
    except PolicyError as exc:
        if exc.line is None:
            exc.line = lines.of(key, k)
        raise


def _where(lines: _Lines, key: str, k: int) -> str:
    """``entry k`` (the error carries the entry's line, see :meth:`_Lines.of`)."""
    return f"entry {k}"


def _duplicate(lines: _Lines, key: str, first: int, second: int, what: str) -> PolicyError:
    a, b = lines.of(key, first), lines.of(key, second)
    at = f" (lines {a} and {b})" if a is not None and b is not None else ""
    return PolicyError(f"entries {first} and {second}{at} both give {what} "
                       "(expected one entry each)", line=b)


def _check_state(s: int, model: MDP, lines: _Lines, key: str, k: int, field: str) -> None:
    if not 0 <= s < model.n_states:
        raise PolicyError(f"{_where(lines, key, k)}: {field} {s} out of range (the model has "
                          f"states 0..{model.n_states - 1})", line=lines.of(key, k))


def _check_automaton(aut: Any, product: Product) -> None:
    """PolicyError naming what differs between the policy's automaton and the product's."""
    mine = product.automaton
    if not isinstance(aut, Mapping):
        raise PolicyError("product policy: 'automaton' is not an object (expected states, aps, "
                          "initial, update)")
    n = _int(_get(aut, "states", "automaton"), "automaton.states")
    if n != mine.n_states:
        raise PolicyError(f"the policy was made for an automaton with {n} states; this "
                          f"automaton has {mine.n_states}")
    aps = _get(aut, "aps", "automaton")
    if not isinstance(aps, list) or [str(a) for a in aps] != list(mine.aps):
        raise PolicyError(f"the policy's automaton reads {aps!r}; this automaton reads "
                          f"{list(mine.aps)!r} (a policy belongs to the formula it was made for)")
    q0 = _int(_get(aut, "initial", "automaton"), "automaton.initial")
    if q0 != mine.initial:
        raise PolicyError(f"the policy's automaton starts in state {q0}; this automaton in "
                          f"state {mine.initial}")
    try:
        update = np.asarray(_get(aut, "update", "automaton"), dtype=np.int64)
    except (TypeError, ValueError, OverflowError):
        raise PolicyError("automaton.update is not a table of integers (expected "
                          f"{mine.n_states} rows of {mine.n_letters})") from None
    delta = np.asarray(mine.delta, dtype=np.int64)
    if update.shape != delta.shape:
        raise PolicyError(f"automaton.update has shape {update.shape}; this automaton's table "
                          f"has shape {delta.shape}")
    diff = np.argwhere(update != delta)
    if len(diff):
        q, letter = (int(x) for x in diff[0])
        raise PolicyError(
            f"the policy's automaton differs from this one: from state {q} on letter {letter} "
            f"it goes to {int(update[q, letter])}, this one to {int(delta[q, letter])} "
            f"({len(diff)} entries differ; a policy belongs to the formula it was made for)")


def policy_from_json(data: Mapping, *, model: MDP, product: Product | None = None,
                     source: str = "<policy>", text: str | None = None,
                     objective: str | None = None) -> Any:
    """Read a policy object: an int64 product policy (kind "product", needs *product*),
    a :class:`MemorylessPolicy` or a :class:`FiniteMemoryController`.

    A product policy must belong to *product*: its automaton (``aps``, ``states``,
    ``initial``, ``update``) must equal the product's, and when both the file and
    *objective* (``"pmax"`` or ``"pmin"``) name an objective they must agree.
    Every entry must name states in range, and no state (or pair) may have two
    entries; *text* (the file's text) lets the messages give line numbers.

    Raises
    ------
    PolicyError
        Naming what does not fit, with the line of the entry where known.
    """
    if not isinstance(data, Mapping) or data.get("format") != POLICY_FORMAT:
        raise PolicyError(f"not an ltlmdp policy (expected an object with \"format\": "
                          f"\"{POLICY_FORMAT}\")", source=source)
    version = data.get("version")
    if version != 1 or isinstance(version, bool):
        raise PolicyError(f"unsupported policy version {version!r} (expected \"version\": 1)",
                          source=source)
    kind = data.get("kind")
    lines = _Lines(text)
    try:
        if kind == "memoryless":
            choice = np.full(model.n_states, -1, dtype=np.int64)
            entry_of = np.full(model.n_states, -1, dtype=np.int64)
            for k, e in enumerate(_entries(data, "actions", "memoryless policy")):
                with _at(lines, "actions", k):
                    s = _int(_get(e, "state", "action entry"), f"{_where(lines, 'actions', k)}: state")
                    _check_state(s, model, lines, "actions", k, "state")
                    if entry_of[s] >= 0:
                        raise _duplicate(lines, "actions", int(entry_of[s]), k, f"state {s}")
                    entry_of[s] = k
                    choice[s] = _choice_by_name(model, s, str(_get(e, "action", "action entry")),
                                                _local(e))
            missing = np.flatnonzero(choice < 0)
            if len(missing):
                raise PolicyError(f"no action for state {int(missing[0])} ({len(missing)} "
                                  "state(s) without one; expected one entry per state)")
            return MemorylessPolicy(choice)
        if kind == "controller":
            aps = tuple(str(a) for a in _entries(data, "aps", "controller"))
            mem = _get(data, "memory_states", "controller")
            names = tuple(str(x) for x in mem) if isinstance(mem, list) else None
            n_mem = len(mem) if isinstance(mem, list) else _int(mem, "memory_states")
            if n_mem < 1:
                raise PolicyError(f"memory_states is {n_mem} (expected at least one memory state)")
            if len(aps) > 20:
                raise PolicyError(f"the controller reads {len(aps)} labels (expected at most 20)")
            try:
                update = np.asarray(_get(data, "update", "controller"), dtype=np.int64)
            except (TypeError, ValueError, OverflowError):
                raise PolicyError("controller update is not a table of integers") from None
            if update.shape != (n_mem, 2 ** len(aps)):
                raise PolicyError(f"controller update table has shape {update.shape}, "
                                  f"expected ({n_mem}, {2 ** len(aps)})")
            if update.size and (update.min() < 0 or update.max() >= n_mem):
                raise PolicyError("controller update names a memory state out of range")
            for a in aps:
                model.label_mask(a)  # LabelError with did-you-mean
            m0 = _int(_get(data, "initial_memory", "controller"), "initial_memory")
            if not 0 <= m0 < n_mem:
                raise PolicyError(f"initial memory {m0} out of range 0..{n_mem - 1}")
            choice = np.full((model.n_states, n_mem), -1, dtype=np.int64)
            seen: dict[tuple[int, int], int] = {}
            for k, e in enumerate(_entries(data, "actions", "controller")):
                with _at(lines, "actions", k):
                    s = _int(_get(e, "state", "action entry"), f"{_where(lines, 'actions', k)}: state")
                    m = _int(_get(e, "memory", "action entry"), f"{_where(lines, 'actions', k)}: memory")
                    _check_state(s, model, lines, "actions", k, "state")
                    if not 0 <= m < n_mem:
                        raise PolicyError(f"{_where(lines, 'actions', k)}: memory state {m} out of "
                                          f"range 0..{n_mem - 1}", line=lines.of("actions", k))
                    if (s, m) in seen:
                        raise _duplicate(lines, "actions", seen[(s, m)], k,
                                         f"state {s} in memory state {m}")
                    seen[(s, m)] = k
                    choice[s, m] = _choice_by_name(model, s, str(_get(e, "action", "action entry")),
                                                   _local(e))
            return FiniteMemoryController(aps, m0, update, choice, names)
        if kind == "product":
            if product is None:
                raise PolicyError("a product policy needs the product to be read against")
            wrote = data.get("objective")
            if wrote is not None and wrote not in OBJECTIVES:
                raise PolicyError(f"objective {wrote!r} (expected one of {', '.join(OBJECTIVES)})")
            if wrote is not None and objective is not None and wrote != objective:
                raise PolicyError(
                    f"the policy was written for {_TITLE[wrote]} "
                    f"(check{' --pmin' if wrote == 'pmin' else ''}); this check asks for "
                    f"{_TITLE[objective]} ({'with' if objective == 'pmin' else 'without'} --pmin)")
            _check_automaton(_get(data, "automaton", "product policy"), product)
            nq = product.automaton.n_states
            pol = np.full(product.n_states, -1, dtype=np.int64)
            entries = _entries(data, "states", "product policy")
            s_arr = _int_column(entries, "mdp_state")
            q_arr = _int_column(entries, "automaton_state")
            bad = None
            if s_arr is None or q_arr is None:
                bad = np.arange(len(entries))  # some entry is malformed: find it below
            else:
                out = (s_arr < 0) | (s_arr >= product.model.n_states) | (q_arr < 0) | (q_arr >= nq)
                if out.any():
                    bad = np.flatnonzero(out)
            for k in ([] if bad is None else bad.tolist()):  # the first bad entry raises
                e = entries[k]
                with _at(lines, "states", k):
                    s = _int(_get(e, "mdp_state", "state entry"), f"{_where(lines, 'states', k)}: mdp_state")
                    q = _int(_get(e, "automaton_state", "state entry"),
                             f"{_where(lines, 'states', k)}: automaton_state")
                    _check_state(s, product.model, lines, "states", k, "mdp_state")
                    if not 0 <= q < nq:
                        raise PolicyError(f"{_where(lines, 'states', k)}: automaton_state {q} out of "
                                          f"range (the automaton has states 0..{nq - 1})",
                                          line=lines.of("states", k))
            assert s_arr is not None and q_arr is not None
            keys = s_arr * nq + q_arr
            if len(keys) > 1:
                order = np.argsort(keys, kind="stable")
                same = np.flatnonzero(keys[order][1:] == keys[order][:-1])
                if len(same):
                    a, b = int(order[same[0]]), int(order[same[0] + 1])
                    raise _duplicate(lines, "states", a, b,
                                     f"product state ({int(s_arr[a])}, {int(q_arr[a])})")
            ids = np.atleast_1d(product.index(s_arr, q_arr)) if len(entries) else np.zeros(0, dtype=np.int64)
            used = np.flatnonzero(ids >= 0)  # entries of states this product does not reach are unused
            rows = _rows_by_name(product.model, s_arr[used], [entries[k] for k in used.tolist()])
            if rows is None or (rows < 0).any():  # the first entry that does not fit raises
                for j in (range(len(used)) if rows is None else np.flatnonzero(rows < 0).tolist()):
                    k = int(used[j])
                    e = entries[k]
                    with _at(lines, "states", k):
                        _choice_by_name(product.model, int(s_arr[k]),
                                        str(_get(e, "action", "state entry")), _local(e))
            assert rows is not None
            p_used = ids[used]
            pol[p_used] = product.mdp.row_starts[p_used] + (rows - product.model.row_starts[s_arr[used]])
            missing = np.flatnonzero(pol < 0)
            if len(missing):
                p = int(missing[0])
                raise PolicyError(
                    f"the policy gives no action for product state ({int(product.state_mdp[p])}, "
                    f"{int(product.state_aut[p])}), which this product reaches ({len(missing)} "
                    "such state(s))")
            return pol
    except PolicyError as exc:
        raise exc.located(source) from None
    except (TypeError, ValueError, AttributeError) as exc:
        raise PolicyError(f"malformed policy: {exc}", source=source) from None
    raise PolicyError(f"unknown policy kind {kind!r} (expected 'product', 'memoryless' or 'controller')",
                      source=source)


_TITLE = {"pmax": "Pmax", "pmin": "Pmin"}


def _int_column(entries: list, key: str) -> np.ndarray | None:
    """``[e[key] for e in entries]`` as int64, or None if an entry lacks it or it is not an int."""
    try:
        vals = [e[key] for e in entries]
    except (KeyError, TypeError, IndexError):
        return None
    if any(type(v) is not int for v in vals):  # bools and floats are not state numbers
        return None
    try:
        return np.array(vals, dtype=np.int64).reshape(len(vals))
    except OverflowError:
        return None


def _rows_by_name(model: MDP, states: np.ndarray, entries: list) -> np.ndarray | None:
    """The model choice row of each entry (its ``action`` in its state, checked against an
    optional ``choice``), vectorised; -1 where it does not fit, None if an entry is malformed.
    The same answer as :func:`_choice_by_name`, which gives the message for a misfit."""
    try:
        names = [e["action"] for e in entries]
        local = [e.get("choice") for e in entries]
    except (KeyError, TypeError, AttributeError):
        return None
    if any(type(a) is not str for a in names) or any(c is not None and type(c) is not int
                                                        for c in local):
        return None
    index = {a: i for i, a in enumerate(model.action_names)}
    act = np.array([index.get(a, -1) for a in names], dtype=np.int64).reshape(len(names))
    n_act = max(len(model.action_names), 1)
    # first row of each (state, action); int64 (choice_state may be int32: int32 * int stays int32)
    keys = np.multiply(model.choice_state, np.int64(n_act), dtype=np.int64) + model.choice_action
    uniq, first = np.unique(keys, return_index=True)
    want = states * n_act + act
    pos = np.minimum(np.searchsorted(uniq, want), max(len(uniq) - 1, 0))
    found = (act >= 0) & (len(uniq) > 0) & (uniq[pos] == want)
    rows = np.where(found, first[pos], -1)
    given = np.array([-1 if c is None else c for c in local], dtype=np.int64).reshape(len(local))
    has = np.array([c is not None for c in local], dtype=bool).reshape(len(local))
    if has.any():
        start = model.row_starts[states]
        n_ch = model.row_starts[states + 1] - start
        ok = (given >= 0) & (given < n_ch)
        row = np.where(ok, start + np.where(ok, given, 0), 0)
        ok &= model.choice_action[row] == act
        rows = np.where(has, np.where(ok & found, row, -1), rows)
    return rows


def _local(e: Any) -> int | None:
    c = e.get("choice") if isinstance(e, Mapping) else None
    return None if c is None else _int(c, "choice")


def read_policy(path: str | os.PathLike[str], *, model: MDP, product: Product | None = None,
                objective: str | None = None, kind: str | None = None,
                temperature: float | None = None) -> Any:
    """Read a policy file: JSON (see :func:`policy_from_json`), or an array file (``.npy``,
    ``.npz``, ``.csv``; see :func:`checker.policy_kinds.read_array_policy`, which takes
    *kind* and *temperature*)."""
    from ltlmdp.util import load_json, read_input_text

    src = str(path)
    from checker.policy_kinds import ARRAY_SUFFIXES, read_array_policy

    if os.path.splitext(src)[1].lower() in ARRAY_SUFFIXES:
        if product is None:
            raise PolicyError("an array policy needs the product to be read against", source=src)
        return read_array_policy(path, model=model, product=product, objective=objective,
                                 kind=kind, temperature=temperature)
    if kind is not None or temperature is not None:
        raise PolicyError("--policy-kind and --temperature are for array policies (.npy, .npz, "
                          ".csv); a JSON policy names its kind", source=src)
    text = read_input_text(path, "policy file (JSON)", PolicyError, src)
    data = load_json(text, "policy file", PolicyError, src)
    return policy_from_json(data, model=model, product=product, source=src, text=text,
                            objective=objective)


def write_policy(path: str | os.PathLike[str], policy: Any, *, product: Product | None = None,
                 model: MDP | None = None, objective: str | None = None) -> None:
    """Write a policy as JSON, atomically (``-``: standard output); see :func:`policy_to_json`."""
    data = policy_to_json(policy, product=product, model=model, objective=objective)
    with atomic_output(path) as fh:
        json.dump(data, fh, indent=1)
        fh.write("\n")
