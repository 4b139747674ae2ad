"""Reading and writing policies: JSON files, and arrays in .npy, .npz and .csv files.

- :func:`read_policy`, :func:`write_policy` -- a policy file (JSON, or an array file by
  its extension), atomically written
- :func:`policy_to_json`, :func:`policy_from_json` -- the JSON object of each kind
- :func:`read_array_policy`, :func:`save_policy_npz` -- the array files of RL policies

The kinds are those of :mod:`checker.policies.kinds`; what every file must say about
itself and what it belongs to is checked by :mod:`checker.policies.format`. The
formats are described in ``docs/policies.md``.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np

from ltlmdp.errors import PolicyError
from ltlmdp.mdp import MDP
from ltlmdp.product import Product
from ltlmdp.util import atomic_output, did_you_mean

from checker.policies.format import (
    ARRAY_KINDS,
    ARRAY_SUFFIXES,
    NPZ_META,
    POLICY_FORMAT,
    POLICY_VERSION,
    check_automaton,
    check_json_header,
    check_npz_meta,
    check_objective,
    check_objectives_agree,
    get_field,
    json_int,
    npz_scalar,
)
from checker.policies.kinds import (
    FiniteMemoryController,
    LocalActions,
    MemorylessPolicy,
    ProductController,
    QTable,
    StochasticPolicy,
    check_product_policy,
    geometry,
    resolve,
    rows_of,
    shape_text,
    state_text,
)

__all__ = [
    "read_policy",
    "write_policy",
    "policy_to_json",
    "policy_from_json",
    "read_array_policy",
    "save_policy_npz",
]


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


# ---------------------------------------------------------------------- JSON

def policy_to_json(policy: Any, *, product: Product | None = None, model: MDP | None = None,
                   objective: str | None = None) -> dict:
    """The JSON object of a policy (see ``docs/policies.md``).

    A product policy (array) needs *product*; the other kinds need *model*. A
    product policy records *objective* (``"pmax"``, or ``"pmin"`` for a policy
    that maximises the negation) when given.
    """
    if objective is not None:
        check_objective(objective)
    if isinstance(policy, MemorylessPolicy):
        if model is None:
            raise PolicyError("writing a memoryless policy needs the model")
        doc = {
            "format": POLICY_FORMAT, "version": POLICY_VERSION, "kind": "memoryless",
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
            "format": POLICY_FORMAT, "version": POLICY_VERSION, "kind": "controller",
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
    if isinstance(policy, ProductController):
        if product is None:
            raise PolicyError("writing a product controller needs the product")
        return _product_controller_json(policy, product, objective)
    if product is None:
        raise PolicyError("writing a product policy needs the product")
    pol = check_product_policy(product, policy)
    mdp = product.mdp
    aut = product.automaton
    acts = mdp.choice_action[pol]
    doc = {
        "format": POLICY_FORMAT, "version": POLICY_VERSION, "kind": "product",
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


def _automaton_json(product: Product) -> dict:
    aut = product.automaton
    return {"states": aut.n_states, "aps": list(aut.aps), "initial": aut.initial,
            "update": np.asarray(aut.delta).tolist()}


def _product_controller_json(ctl: ProductController, product: Product,
                             objective: str | None) -> dict:
    """The ``"product-controller"`` object: one entry per (product state, memory) pair with
    the memory after entering the state and, where the controller has one, its action."""
    update = np.asarray(ctl.update, dtype=np.int64)
    choice = np.asarray(ctl.choice, dtype=np.int64)
    n_p, pm = product.n_states, ctl.n_memory
    if update.shape != (n_p, pm) or choice.shape != (n_p, pm):
        raise PolicyError(f"the product controller's tables have shapes {update.shape} and "
                          f"{choice.shape}; expected ({n_p}, n_memory)")
    model = product.model
    s_of, q_of = product.state_mdp.tolist(), product.state_aut.tolist()
    first = model.row_starts[product.state_mdp].tolist()
    names = model.action_names
    acts = model.choice_action
    entries = []
    for p, (u_row, c_row) in enumerate(zip(update.tolist(), choice.tolist())):
        for m in range(pm):
            e = {"mdp_state": s_of[p], "automaton_state": q_of[p], "memory": m,
                 "next_memory": u_row[m]}
            c = c_row[m]
            if c >= 0:
                e["action"] = names[int(acts[first[p] + c])]
                e["choice"] = c
            entries.append(e)
    doc = {"format": POLICY_FORMAT, "version": POLICY_VERSION, "kind": "product-controller",
           "automaton": _automaton_json(product), "memory_states": pm,
           "initial_memory": int(ctl.initial)}
    if objective is not None:
        doc["objective"] = objective
    doc["states"] = entries
    _add_valuations(entries, model, "mdp_state")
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


def _entries(data: Mapping, key: str, where: str) -> list:
    items = get_field(data, key, where)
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
    check_json_header(data, source)
    kind = data.get("kind")
    lines = _Lines(text)
    try:
        if kind == "memoryless":
            choice = np.full(model.n_states, -1, dtype=np.int64)
            entry_of = np.full(model.n_states, -1, dtype=np.int64)
            for k, e in enumerate(_entries(data, "actions", "memoryless policy")):
                with _at(lines, "actions", k):
                    s = json_int(get_field(e, "state", "action entry"),
                                 f"{_where(lines, 'actions', k)}: state")
                    _check_state(s, model, lines, "actions", k, "state")
                    if entry_of[s] >= 0:
                        raise _duplicate(lines, "actions", int(entry_of[s]), k, f"state {s}")
                    entry_of[s] = k
                    choice[s] = _choice_by_name(model, s, str(get_field(e, "action", "action entry")),
                                                _local(e))
            missing = np.flatnonzero(choice < 0)
            if len(missing):
                raise PolicyError(f"no action for state {int(missing[0])} ({len(missing)} "
                                  "state(s) without one; expected one entry per state)")
            return MemorylessPolicy(choice)
        if kind == "controller":
            aps = tuple(str(a) for a in _entries(data, "aps", "controller"))
            mem = get_field(data, "memory_states", "controller")
            names = tuple(str(x) for x in mem) if isinstance(mem, list) else None
            n_mem = len(mem) if isinstance(mem, list) else json_int(mem, "memory_states")
            if n_mem < 1:
                raise PolicyError(f"memory_states is {n_mem} (expected at least one memory state)")
            if len(aps) > 20:
                raise PolicyError(f"the controller reads {len(aps)} labels (expected at most 20)")
            try:
                update = np.asarray(get_field(data, "update", "controller"), dtype=np.int64)
            except (TypeError, ValueError, OverflowError):
                raise PolicyError("controller update is not a table of integers") from None
            if update.shape != (n_mem, 2 ** len(aps)):
                raise PolicyError(f"controller update table has shape {update.shape}, "
                                  f"expected ({n_mem}, {2 ** len(aps)})")
            if update.size and (update.min() < 0 or update.max() >= n_mem):
                raise PolicyError("controller update names a memory state out of range")
            for a in aps:
                model.label_mask(a)  # LabelError with did-you-mean
            m0 = json_int(get_field(data, "initial_memory", "controller"), "initial_memory")
            if not 0 <= m0 < n_mem:
                raise PolicyError(f"initial memory {m0} out of range 0..{n_mem - 1}")
            choice = np.full((model.n_states, n_mem), -1, dtype=np.int64)
            seen: dict[tuple[int, int], int] = {}
            for k, e in enumerate(_entries(data, "actions", "controller")):
                with _at(lines, "actions", k):
                    s = json_int(get_field(e, "state", "action entry"),
                                 f"{_where(lines, 'actions', k)}: state")
                    m = json_int(get_field(e, "memory", "action entry"),
                                 f"{_where(lines, 'actions', k)}: memory")
                    _check_state(s, model, lines, "actions", k, "state")
                    if not 0 <= m < n_mem:
                        raise PolicyError(f"{_where(lines, 'actions', k)}: memory state {m} out of "
                                          f"range 0..{n_mem - 1}", line=lines.of("actions", k))
                    if (s, m) in seen:
                        raise _duplicate(lines, "actions", seen[(s, m)], k,
                                         f"state {s} in memory state {m}")
                    seen[(s, m)] = k
                    choice[s, m] = _choice_by_name(model, s, str(get_field(e, "action", "action entry")),
                                                   _local(e))
            return FiniteMemoryController(aps, m0, update, choice, names)
        if kind == "product-controller":
            if product is None:
                raise PolicyError("a product controller needs the product to be read against")
            return _product_controller(data, product, lines, objective)
        if kind == "product":
            if product is None:
                raise PolicyError("a product policy needs the product to be read against")
            wrote = data.get("objective")
            if wrote is not None:
                check_objective(wrote)
            check_objectives_agree(wrote, objective, command=True)
            check_automaton(get_field(data, "automaton", "product policy"), product)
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
                    s = json_int(get_field(e, "mdp_state", "state entry"),
                                 f"{_where(lines, 'states', k)}: mdp_state")
                    q = json_int(get_field(e, "automaton_state", "state entry"),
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
                                        str(get_field(e, "action", "state entry")), _local(e))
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
    raise PolicyError(f"unknown policy kind {kind!r} (expected 'product', 'memoryless', "
                      "'controller' or 'product-controller')", source=source)


def _product_controller(data: Mapping, product: Product, lines: _Lines,
                        objective: str | None) -> ProductController:
    """A ``"product-controller"`` object read against *product* (its automaton checked as a
    product policy's): every (product state, memory) pair of the product needs an entry."""
    wrote = data.get("objective")
    if wrote is not None:
        check_objective(wrote)
    check_objectives_agree(wrote, objective, command=False)
    check_automaton(get_field(data, "automaton", "product controller"), product)
    pm = json_int(get_field(data, "memory_states", "product controller"), "memory_states")
    if not 1 <= pm <= 1 << 16:
        raise PolicyError(f"memory_states is {pm} (expected 1 to {1 << 16})")
    m0 = json_int(get_field(data, "initial_memory", "product controller"), "initial_memory")
    if not 0 <= m0 < pm:
        raise PolicyError(f"initial memory {m0} out of range 0..{pm - 1}")
    nq = product.automaton.n_states
    n_p = product.n_states
    model = product.model
    entries = _entries(data, "states", "product controller")
    cols = [_int_column(entries, key) for key in ("mdp_state", "automaton_state", "memory",
                                                  "next_memory")]
    ok = all(c is not None for c in cols)
    if ok:
        s_arr, q_arr, m_arr, u_arr = cols
        ok = not np.any((s_arr < 0) | (s_arr >= model.n_states) | (q_arr < 0) | (q_arr >= nq)
                        | (m_arr < 0) | (m_arr >= pm) | (u_arr < 0) | (u_arr >= pm))
    if not ok:   # the first entry that does not fit raises, with its line
        for k, e in enumerate(entries):
            with _at(lines, "states", k):
                where = _where(lines, "states", k)
                s = json_int(get_field(e, "mdp_state", "state entry"), f"{where}: mdp_state")
                q = json_int(get_field(e, "automaton_state", "state entry"),
                             f"{where}: automaton_state")
                m = json_int(get_field(e, "memory", "state entry"), f"{where}: memory")
                u = json_int(get_field(e, "next_memory", "state entry"), f"{where}: next_memory")
                _check_state(s, model, lines, "states", k, "mdp_state")
                if not 0 <= q < nq:
                    raise PolicyError(f"{where}: automaton_state {q} out of range (the automaton "
                                      f"has states 0..{nq - 1})", line=lines.of("states", k))
                for what, x in (("memory", m), ("next_memory", u)):
                    if not 0 <= x < pm:
                        raise PolicyError(f"{where}: {what} {x} out of range 0..{pm - 1}",
                                          line=lines.of("states", k))
        raise PolicyError("malformed product controller entries")   # (not reached)
    ids = np.atleast_1d(product.index(s_arr, q_arr)) if len(entries) else np.zeros(0, np.int64)
    used = np.flatnonzero(ids >= 0)        # entries of states this product does not reach: unused
    keys = ids[used] * pm + m_arr[used]
    order = np.argsort(keys, kind="stable")
    same = np.flatnonzero(keys[order][1:] == keys[order][:-1])
    if len(same):
        a, b = int(used[order[same[0]]]), int(used[order[same[0] + 1]])
        raise _duplicate(lines, "states", a, b, f"product state ({int(s_arr[a])}, "
                         f"{int(q_arr[a])}) in memory state {int(m_arr[a])}")
    update = np.full((n_p, pm), -1, dtype=np.int64)
    choice = np.full((n_p, pm), -1, dtype=np.int64)
    entry_of = np.full((n_p, pm), -1, dtype=np.int64)
    entry_of.reshape(-1)[keys] = used
    update.reshape(-1)[keys] = u_arr[used]
    acted = np.array([isinstance(entries[k], Mapping) and "action" in entries[k]
                      for k in used.tolist()], dtype=bool).reshape(len(used))
    lone = [k for k in used[~acted].tolist() if "choice" in entries[k]]
    if lone:
        raise PolicyError(f"{_where(lines, 'states', lone[0])}: a choice without an action "
                          "(expected both or neither)", line=lines.of("states", lone[0]))
    with_act = used[acted]
    rows = _rows_by_name(model, s_arr[with_act], [entries[k] for k in with_act.tolist()])
    if rows is None or (rows < 0).any():   # the first entry that does not fit raises
        for j in (range(len(with_act)) if rows is None else np.flatnonzero(rows < 0).tolist()):
            k = int(with_act[j])
            e = entries[k]
            with _at(lines, "states", k):
                _choice_by_name(model, int(s_arr[k]), str(get_field(e, "action", "state entry")),
                                _local(e))
    choice.reshape(-1)[keys[acted]] = rows - model.row_starts[s_arr[with_act]]
    missing = np.argwhere(entry_of < 0)
    if len(missing):
        p, m = (int(x) for x in missing[0])
        raise PolicyError(f"no entry for product state ({int(product.state_mdp[p])}, "
                          f"{int(product.state_aut[p])}) in memory state {m}, which this product "
                          f"has ({len(missing)} such pair(s); expected one entry per product "
                          "state and memory state)")
    return ProductController(m0, update, choice)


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
    return None if c is None else json_int(c, "choice")


def read_policy(path: str | os.PathLike[str], *, model: MDP, product: Product | None = None,
                objective: str | None = None, kind: str | None = None,
                temperature: float | None = None) -> Any:
    """Read a policy file: JSON (see :func:`policy_from_json`), or an array file (``.npy``,
    ``.npz``, ``.csv``; see :func:`read_array_policy`, which takes
    *kind* and *temperature*)."""
    from ltlmdp.util import load_json, read_input_text

    src = str(path)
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


# ----------------------------------------------------------------- array files
def _npy_array(fp: io.BytesIO, what: str, limit: int, source: str) -> np.ndarray:
    """Read one .npy array, refusing a header whose shape has more than *limit* entries
    before anything of that size is allocated."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fp)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(fp)
        else:
            shape, fortran, dtype = fmt.read_array_header_2_0(fp)
    except (ValueError, OSError, EOFError) as exc:
        raise PolicyError(f"{what} is not a numpy array file ({exc})", source=source) from None
    size = int(np.prod(shape, dtype=np.float64))
    if size > limit:
        raise PolicyError(f"{what} has shape {shape_text(shape)}, more entries than this product's "
                          f"policy can have ({limit:,})", source=source)
    if dtype.hasobject:
        raise PolicyError(f"{what} holds Python objects (expected numbers)", source=source)
    start = fp.tell()
    need = size * dtype.itemsize
    if len(fp.getbuffer()) - start < need:
        raise PolicyError(f"{what} is truncated: shape {shape_text(shape)} needs {need} bytes of data, "
                          f"the file has {len(fp.getbuffer()) - start}", source=source)
    data = np.frombuffer(fp.getbuffer(), dtype=dtype, count=size, offset=start)
    return data.reshape(shape, order="F" if fortran else "C").copy()


def _read_npz(data: bytes, limit: int, source: str) -> dict[str, np.ndarray]:
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        names = zf.namelist()
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise PolicyError(f"not an .npz file ({exc})", source=source) from None
    out: dict[str, np.ndarray] = {}
    for name in names:
        key = name[:-4] if name.endswith(".npy") else name
        allowed = key in ARRAY_KINDS or key in NPZ_META
        if not allowed:
            raise PolicyError(f"unknown array {key!r} in the .npz file (expected one of "
                              f"{', '.join(ARRAY_KINDS)} and optionally {', '.join(NPZ_META)})",
                              source=source)
        info = zf.getinfo(name)
        if info.file_size > 16 * limit + 4096:
            raise PolicyError(f"array {key!r} has {info.file_size:,} bytes, more than this product's "
                              "policy can have", source=source)
        try:
            raw = zf.read(name)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
            raise PolicyError(f"array {key!r} cannot be read from the .npz file ({exc})",
                              source=source) from None
        out[key] = _npy_array(io.BytesIO(raw), f"array {key!r}", limit, source)
    return out


def _rows_by_state(product: Product, s: np.ndarray, q: np.ndarray, data: np.ndarray,
                   where: Callable[[int], tuple[str, int | None]], source: str) -> np.ndarray:
    """Rows named by (MDP state, automaton state) columns, in product order: states in range,
    no pair twice, every pair the product reaches present (rows of other pairs are unused)."""
    n_mdp, nq = product.model.n_states, product.automaton.n_states
    out_of = np.flatnonzero((s < 0) | (s >= n_mdp) | (q < 0) | (q >= nq))
    if len(out_of):
        k = int(out_of[0])
        text, line = where(k)
        raise PolicyError(f"{text}: state ({int(s[k])}, {int(q[k])}) out of range (the model has "
                          f"states 0..{n_mdp - 1}, the automaton 0..{nq - 1})", source=source, line=line)
    keys = s * nq + q
    order = np.argsort(keys, kind="stable")
    same = np.flatnonzero(keys[order][1:] == keys[order][:-1])
    if len(same):
        a, b = int(order[same[0]]), int(order[same[0] + 1])
        (ta, la), (tb, lb) = where(a), where(b)
        at = f" (lines {la} and {lb})" if la is not None else ""
        raise PolicyError(f"{ta} and {tb}{at} both give state ({int(s[a])}, {int(q[a])}) (expected "
                          "one each)", source=source, line=lb)
    ids = np.atleast_1d(product.index(s, q)) if len(s) else np.zeros(0, dtype=np.int64)
    have = np.full(product.n_states, -1, dtype=np.int64)
    used = ids >= 0
    have[ids[used]] = np.flatnonzero(used)
    missing = np.flatnonzero(have < 0)
    if len(missing):
        p = int(missing[0])
        raise PolicyError(f"the policy gives nothing for state {state_text(product, p)}, which "
                          f"this product reaches ({len(missing)} such state(s))", source=source)
    return data[have]


def _read_csv(text: str, product: Product, kind: str | None, source: str) -> tuple[str, np.ndarray]:
    """``mdp_state,automaton_state,action`` (actions) or ``mdp_state,automaton_state,v0..v{k-1}``
    (probabilities or Q-values, *kind* says which) with one row per pair."""
    import csv

    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise PolicyError("empty CSV policy (expected a header mdp_state,automaton_state,...)",
                          source=source, line=1)
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader)]
    if header[:2] != ["mdp_state", "automaton_state"] or len(header) < 3:
        raise PolicyError(f"CSV header {','.join(header)[:80]!r} (expected mdp_state,automaton_state "
                          "and then action, or one column per action)", source=source, line=1)
    k = int(np.diff(product.model.row_starts).max(initial=1))
    ncol = len(header) - 2
    if ncol == 1 and header[2] == "action":
        if kind not in (None, "actions"):
            raise PolicyError(f"the CSV file has an action column; --policy-kind {kind} needs one "
                              f"column per action ({k})", source=source, line=1)
        kind = "actions"
    else:
        if kind is None or kind == "actions":
            raise PolicyError(f"the CSV file has {ncol} value columns: say what they are with "
                              "--policy-kind probabilities or --policy-kind q (a column 'action' "
                              "holds one action per state)", source=source, line=1)
        if ncol != k:
            raise PolicyError(f"the CSV file has {ncol} value columns; this model's states have up to "
                              f"{k} actions (expected {k} columns)", source=source, line=1)
    limit = 2 * product.model.n_states * product.automaton.n_states + 16  # bounds the memory only
    s_col, q_col, vals = [], [], []
    model = product.model
    for i, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(s_col) >= limit:
            raise PolicyError(f"more than {limit:,} rows (expected at most one per (MDP state, "
                              f"automaton state) pair: {limit // 2 - 8:,})", source=source, line=i)
        if len(row) != len(header):
            raise PolicyError(f"{len(row)} fields (expected {len(header)}, as in the header)",
                              source=source, line=i)
        try:
            s, q = int(row[0]), int(row[1])
        except ValueError:
            raise PolicyError(f"state {row[0].strip()!r}, {row[1].strip()!r} (expected two integers)",
                              source=source, line=i) from None
        if kind == "actions":
            cell = row[2].strip()
            try:
                v: Any = int(cell)
            except ValueError:
                v = cell  # an action name, resolved below
        else:
            try:
                v = [float(c) for c in row[2:]]
            except ValueError:
                raise PolicyError(f"a value is not a number: {','.join(row[2:])[:60]!r}",
                                  source=source, line=i) from None
        s_col.append(s)
        q_col.append(q)
        vals.append(v)
    s_arr = np.array(s_col, dtype=np.int64)
    q_arr = np.array(q_col, dtype=np.int64)
    line_of = lambda r: (f"row {r + 1}", _csv_line(lines, r))  # noqa: E731
    if kind == "actions":
        acts = np.zeros(len(vals), dtype=np.int64)
        for r, v in enumerate(vals):
            if isinstance(v, str):
                s = int(s_col[r])
                if not 0 <= s < model.n_states:
                    continue  # reported as out of range below
                names = [model.action_names[int(model.choice_action[c])] for c in model.choices_of(s)]
                if v not in names:
                    raise PolicyError(f"state {s} has no action {v!r} (its actions: {', '.join(names)}; "
                                      "expected a local action number or an action name)",
                                      source=source, line=line_of(r)[1])
                acts[r] = names.index(v)
            else:
                acts[r] = v
        data = acts
    else:
        data = np.array(vals, dtype=np.float64).reshape(len(vals), k)
    return kind, _rows_by_state(product, s_arr, q_arr, data, line_of, source)


def _csv_line(lines: list[str], r: int) -> int | None:
    """1-based line of data row *r* (blank lines skipped as the reader does)."""
    seen = -1
    for i, text in enumerate(lines[1:], start=2):
        if text.strip().strip(","):
            seen += 1
            if seen == r:
                return i
    return None


def read_array_policy(path: str | os.PathLike[str], *, model: MDP, product: Product,
                      objective: str | None = None, kind: str | None = None,
                      temperature: float | None = None) -> Any:
    """Read a policy from an .npy, .npz or .csv file (see ``docs/policies.md``).

    *kind* (``"actions"``, ``"probabilities"`` or ``"q"``, ``check --policy-kind``)
    says what the numbers are: integers default to actions, an .npz file names
    its array (``actions``, ``probabilities`` or ``q``), floats in an .npy or
    .csv file need it. *temperature* turns a Q-table into its softmax policy.
    An .npz file may carry the automaton and objective (as
    :func:`save_policy_npz` writes them), which are then checked as a JSON
    policy's are, and ``mdp_state`` / ``automaton_state`` columns naming the
    state of each row. Returns a :class:`LocalActions`, :class:`StochasticPolicy`
    or :class:`QTable` over product states.
    """
    from ltlmdp.util import read_input_bytes, read_input_text

    src = os.fspath(path)
    if kind is not None and kind not in ARRAY_KINDS:
        raise PolicyError(f"policy kind {kind!r} (expected one of {', '.join(ARRAY_KINDS)})")
    if temperature is not None and kind not in (None, "q"):
        raise PolicyError(f"a softmax temperature is for a Q-table, not --policy-kind {kind}")
    del model  # the product carries it
    suffix = os.path.splitext(src)[1].lower()
    n_mdp, nq, k, _c, _ids = geometry(product)
    limit = 4 * n_mdp * nq * k + 4096  # bounds what is allocated; the shape is checked after
    temp_file = None
    if suffix == ".csv":
        kind, rows = _read_csv(read_input_text(path, "CSV policy", PolicyError, src), product,
                               kind, src)
    else:
        data = read_input_bytes(path, "numpy policy file", PolicyError, src)
        if suffix == ".npy":
            arr = _npy_array(io.BytesIO(data), "the policy array", limit, src)
            meta: dict[str, np.ndarray] = {}
        elif suffix == ".npz":
            meta = _read_npz(data, limit, src)
            found = [key for key in ARRAY_KINDS if key in meta]
            if len(found) != 1:
                raise PolicyError(f"the .npz file holds {len(found) and ' and '.join(found) or 'none'} "
                                  f"of the arrays {', '.join(ARRAY_KINDS)} (expected exactly one)",
                                  source=src)
            if kind is not None and kind != found[0]:
                raise PolicyError(f"the .npz file holds {found[0]!r}, not {kind!r} (--policy-kind)",
                                  source=src)
            kind = found[0]
            arr = meta.pop(kind)
            check_npz_meta(meta, product, objective, src)
            if "temperature" in meta:
                temp_file = npz_scalar(meta["temperature"], "temperature", float, src)
        else:
            raise PolicyError(f"unknown policy file type {suffix or '(none)'!r} (expected .json, "
                              f"{', '.join(ARRAY_SUFFIXES)})", source=src)
        if kind is None:
            if arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
                raise PolicyError(f"a {arr.dtype} array: say what it holds with --policy-kind "
                                  "probabilities or --policy-kind q (integers are actions)", source=src)
            kind = "actions"
        try:
            if "mdp_state" in meta or "automaton_state" in meta:
                cols = [meta.get(c) for c in ("mdp_state", "automaton_state")]
                if any(c is None or c.ndim != 1 or c.dtype == bool
                       or not np.issubdtype(c.dtype, np.integer) for c in cols):
                    raise PolicyError("'mdp_state' and 'automaton_state' must both be integer arrays "
                                      "with one entry per row", source=src)
                if not (len(cols[0]) == len(cols[1]) == (arr.shape[0] if arr.ndim else -1)):
                    raise PolicyError(f"'mdp_state' and 'automaton_state' have {len(cols[0])} and "
                                      f"{len(cols[1])} entries for {arr.shape[0] if arr.ndim else 0} "
                                      "rows (expected one per row)", source=src)
                if arr.shape[1:] != ((k,) if kind != "actions" else ()):
                    raise PolicyError(f"the {kind} array has shape {shape_text(arr.shape)}; with state "
                                      f"columns expected ({arr.shape[0]}{', ' + str(k) if kind != 'actions' else ','})",
                                      source=src)
                rows = _rows_by_state(product, cols[0].astype(np.int64), cols[1].astype(np.int64),
                                      arr, lambda r: (f"row {r}", None), src)
            else:
                rows = rows_of(product, arr, "pairs", f"the {kind} array", values=kind != "actions")
        except PolicyError as exc:
            raise exc.located(src) from None
    if temperature is None:
        temperature = temp_file
    elif temp_file is not None and temp_file != temperature:
        raise PolicyError(f"the file's temperature {temp_file:g} differs from --temperature "
                          f"{temperature:g}", source=src)
    if temperature is not None and kind != "q":
        raise PolicyError(f"a softmax temperature is for a Q-table, not {kind}", source=src)
    if kind == "actions":
        out: Any = LocalActions(rows, over="product")
    elif kind == "probabilities":
        out = StochasticPolicy(rows, over="product")
    else:
        out = QTable(rows, over="product", temperature=temperature)
    try:  # every value is checked now, with the file's name, before any solve
        resolve(product, out)
    except PolicyError as exc:
        raise exc.located(src) from None
    return out


def save_policy_npz(path: str | os.PathLike[str], policy: Any, *, product: Product,
                    objective: str | None = None) -> None:
    """Write a :class:`LocalActions`, :class:`StochasticPolicy` or :class:`QTable` as .npz over
    pairs, with the automaton and (optionally) the objective, atomically."""
    if objective is not None:
        check_objective(objective)
    if isinstance(policy, LocalActions):
        key, data, values = "actions", policy.actions, False
    elif isinstance(policy, StochasticPolicy):
        key, data, values = "probabilities", policy.probabilities, True
    elif isinstance(policy, QTable):
        key, data, values = "q", policy.values, True
    else:
        raise PolicyError(f"save_policy_npz writes array policies, not {type(policy).__name__}")
    arr = np.asarray(data)
    rows = rows_of(product, arr, policy.over, f"the {key} array", values=values)
    aut = product.automaton
    out = {key: rows, "mdp_state": product.state_mdp, "automaton_state": product.state_aut,
           "format": np.array(POLICY_FORMAT), "version": np.array(POLICY_VERSION),
           "automaton_aps": np.array(list(aut.aps), dtype=str),
           "automaton_initial": np.array(int(aut.initial)),
           "automaton_update": np.asarray(aut.delta, dtype=np.int64)}
    if objective is not None:
        out["objective"] = np.array(objective)
    if isinstance(policy, QTable) and policy.temperature is not None:
        out["temperature"] = np.array(float(policy.temperature))
    buf = io.BytesIO()
    np.savez(buf, **out)
    with atomic_output(path, "wb") as fh:
        fh.write(buf.getvalue())
