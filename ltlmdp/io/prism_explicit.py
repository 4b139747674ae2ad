"""PRISM's explicit format: ``.tra`` transitions, ``.lab`` labels, optional ``.sta`` states.

``.tra`` of an MDP::

    3 4 5            states choices transitions
    0 0 1 0.5 go     src choice dst prob [action]
    0 0 2 0.5 go
    0 1 0 1 stay
    1 0 1 1
    2 0 2 1

``.tra`` of a DTMC: header ``states transitions``, lines ``src dst prob``.
``.lab``: ``0="init" 1="deadlock" 2="goal"`` then lines ``state: label ids``.
Storm's variant of ``.tra``, with a first line ``mdp`` or ``dtmc`` instead of
the counts, is read too.
``.sta``: ``(x,y)`` then lines ``id:(1,2)``; kept as state names ``[x=1 & y=2]``,
the form Storm's DRN comments use.

A choice without an action column gets the name ``__NOLABEL__`` (Storm's
convention), and the writer omits the column for such choices.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Literal

import numpy as np

from ltlmdp.errors import FormatError, InputFileNotFound, ModelError
from ltlmdp.io.drn import (
    NOLABEL, _fallback_numbers, _format_probs, _Lines, _located, _numbers, _per_line,
    _read_source, _scalar, _tokens, _SPACE,
)
from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import atomic_output

__all__ = ["read_prism_explicit", "write_prism_explicit", "sibling_paths"]

Deadlocks = Literal["error", "selfloop"]
_LAB_DECL = re.compile(r'(\d+)="([^"]*)"')
_VALUATION = re.compile(r"\[(.*)\]\Z")


def sibling_paths(tra_path: str | os.PathLike[str]) -> tuple[Path, Path, Path]:
    """The ``.tra``, ``.lab`` and ``.sta`` paths of a model given its ``.tra`` path."""
    tra = Path(tra_path)
    return tra, tra.with_suffix(".lab"), tra.with_suffix(".sta")


def read_prism_explicit(tra_path: str | os.PathLike[str],
                        lab_path: str | os.PathLike[str] | None = None,
                        sta_path: str | os.PathLike[str] | None = None, *,
                        deadlocks: Deadlocks = "error") -> MDP:
    """Read a model in PRISM's explicit format.

    Parameters
    ----------
    tra_path :
        The transitions file. An MDP ``.tra`` has a 3-number header, a DTMC one
        a 2-number header.
    lab_path :
        The labelling file; default: the ``.lab`` file beside *tra_path* (required:
        it gives the initial state through the label ``init``).
    sta_path :
        The state file; default: the ``.sta`` beside *tra_path* if it exists.
    deadlocks :
        As for :meth:`MDP.from_arrays`.

    Raises
    ------
    InputFileNotFound
        If the ``.tra`` or ``.lab`` file does not exist.
    FormatError, ModelError
        For malformed input, as ``FILE:LINE: message``.
    """
    tra, lab_default, sta_default = sibling_paths(tra_path)
    lab = Path(lab_path) if lab_path is not None else lab_default
    if sta_path is not None:
        sta: Path | None = Path(sta_path)
    else:
        sta = sta_default if sta_default.exists() else None
    data, src = _read_source(tra, None, "PRISM explicit .tra")
    if not lab.exists():
        raise InputFileNotFound(
            f"the labelling file {lab} of this .tra file is missing (expected a .lab file "
            "beside it, giving the initial state as label 'init')", source=src)
    parsed = _parse_tra(data, src, deadlocks)
    n = parsed["n"]
    lab_data, lab_src = _read_source(lab, None, "PRISM explicit .lab")
    labels = _parse_lab(lab_data, lab_src, n)
    init = np.flatnonzero(labels.get("init", np.zeros(n, dtype=bool)))
    if not len(init):
        raise FormatError("no state carries label 'init' (expected at least one initial state)",
                          source=lab_src, line=1)
    names = None
    if sta is not None:
        sta_data, sta_src = _read_source(sta, None, "PRISM explicit .sta")
        names = _parse_sta(sta_data, sta_src, n)
    try:
        return MDP.from_arrays(
            parsed["row_starts"], parsed["indptr"], parsed["succ"], parsed["prob"],
            actions=parsed["actions"], action_names=parsed["action_names"], labels=labels,
            initial_states=init, state_names=names, kind=parsed["kind"], deadlocks=deadlocks,
        )
    except ModelError as err:
        raise _located(err, src, parsed["state_line"], parsed["choice_line"]) from None


#: with ``deadlocks="selfloop"``, at most this many states (or as many as have lines, if more)
#: may lack transition lines: a header's state count is checked against the body before
#: memory is allocated for it
MAX_FILLED_DEADLOCKS = 1 << 20


def _parse_tra(data: bytes, src: str, deadlocks: Deadlocks = "error") -> dict:
    L = _Lines.of(data)
    lines = np.flatnonzero(L.lead < L.end)
    if len(lines) == 0 or lines[0] != 0:
        raise FormatError("expected the header 'STATES CHOICES TRANSITIONS' (MDP) or "
                          "'STATES TRANSITIONS' (DTMC) on line 1", source=src, line=1)
    head = L.text(0).split()
    hint = len(head) == 1 and head[0].lower() in ("mdp", "dtmc")  # Storm's variant
    if not hint and (len(head) not in (2, 3) or not all(h.isdigit() for h in head)):
        raise FormatError(f"header {L.text(0).strip()[:40]!r} (expected 'STATES CHOICES "
                          "TRANSITIONS' for an MDP or 'STATES TRANSITIONS' for a DTMC)",
                          source=src, line=1)
    if hint:
        kind: Literal["mdp", "dtmc"] = "mdp" if head[0].lower() == "mdp" else "dtmc"
        n, n_trans = _hinted_sizes(L, lines[1:], kind)
        head = [str(n), "-1", str(n_trans)] if kind == "mdp" else [str(n), str(n_trans)]
    else:
        kind = "mdp" if len(head) == 3 else "dtmc"
        n = int(head[0])
        n_trans = int(head[-1])
    if n == 0:
        raise FormatError("no states (expected STATES > 0)", source=src, line=1)
    body = lines[1:]
    if len(body) != n_trans:
        raise FormatError(f"{len(body)} transition lines but the header says {n_trans} "
                          f"(expected {n_trans}; truncated file?)", source=src,
                          line=int(L.end.size))
    if n_trans == 0:
        raise FormatError("no transitions", source=src, line=1)
    buf, lo, hi = L.compact(L.lead[body], L.end[body])
    ts, te = _tokens(buf > _SPACE)
    first, count = _per_line(ts, lo, int(hi[-1]))
    width = 4 if kind == "mdp" else 3
    expected = ("'SRC CHOICE DST PROB [ACTION]'" if kind == "mdp" else "'SRC DST PROB'")
    bad = (count < width) | (count > width + (kind == "mdp"))
    if bad.any():
        i = int(np.argmax(bad))
        raise FormatError(f"line {L.text(int(body[i])).strip()[:40]!r} has {int(count[i])} "
                          f"fields (expected {expected})", source=src, line=int(body[i]) + 1)
    # one token per column
    cols = [first + k for k in range(width)]
    sel = np.concatenate(cols)
    values, is_int, ok = _numbers(buf, ts[sel], te[sel])
    m = len(body)
    vals = values.reshape(width, m)
    ints = is_int.reshape(width, m)
    oks = ok.reshape(width, m)
    for k in range(width - 1):
        if not ints[k].all():
            i = int(np.argmax(~ints[k]))
            tok = L.text(int(body[i])).split()[k]
            raise FormatError(f"{tok!r} is not a state/choice number (expected {expected})",
                              source=src, line=int(body[i]) + 1)
    prob = vals[width - 1].copy()
    slow = np.flatnonzero(~oks[width - 1])
    if len(slow):
        ptok = first[slow] + width - 1
        conv = _fallback_numbers(buf, ts[ptok], te[ptok])
        if conv is not None:
            prob[slow] = conv
        else:
            for j in slow.tolist():
                tok = L.text(int(body[j])).split()[width - 1]
                try:
                    prob[j] = _scalar(tok)
                except (ValueError, ZeroDivisionError):
                    raise FormatError(f"probability {tok!r} is not a number (expected a decimal "
                                      "or a fraction a/b)", source=src,
                                      line=int(body[j]) + 1) from None
    src_state = vals[0].astype(np.int64)
    succ = vals[width - 2]   # (checked here, then converted once, to the model's index type)
    file_line = body + 1
    if np.any(src_state >= n):
        i = int(np.argmax(src_state >= n))
        raise FormatError(f"source state {src_state[i]} out of range (expected 0..{n - 1})",
                          source=src, line=int(file_line[i]))
    if np.any(np.diff(src_state) < 0):
        i = int(np.argmax(np.diff(src_state) < 0)) + 1
        raise FormatError("lines not sorted by source state (expected ascending sources)",
                          source=src, line=int(file_line[i]))
    bad = np.flatnonzero(~(succ < n))   # (also a number too long for a double: NaN)
    if len(bad):
        i = int(bad[0])
        tok = L.text(int(body[i])).split()[width - 2]
        raise FormatError(f"successor {tok} out of range (expected a state 0..{n - 1})",
                          source=src, line=int(file_line[i]))
    bad = np.flatnonzero(~np.isfinite(prob) | (prob < 0) | (prob > 1))
    if len(bad):
        i = int(bad[0])
        raise FormatError(f"probability {float(prob[i])!r} (expected a finite number in [0, 1])",
                          source=src, line=int(file_line[i]))
    _check_declared_states(n, src_state, deadlocks, src)
    if kind == "mdp":
        local = vals[1].astype(np.int64)
        new = np.ones(m, dtype=bool)
        new[1:] = (src_state[1:] != src_state[:-1]) | (local[1:] != local[:-1])
        starts = np.flatnonzero(new)
        c_state, c_local = src_state[starts], local[starts]
        # local choice numbers must run 0, 1, 2, ... within each state
        first_of_state = np.ones(len(starts), dtype=bool)
        first_of_state[1:] = c_state[1:] != c_state[:-1]
        expect = np.arange(len(starts)) - np.maximum.accumulate(
            np.where(first_of_state, np.arange(len(starts)), 0))
        wrong = c_local != expect
        if wrong.any():
            i = int(np.argmax(wrong))
            raise FormatError(f"choice {c_local[i]} of state {c_state[i]} out of order "
                              f"(expected choice {expect[i]})", source=src,
                              line=int(file_line[starts[i]]))
        n_choices = int(head[1])
        if n_choices >= 0 and len(starts) != n_choices:
            raise FormatError(f"{len(starts)} choices but the header says {n_choices} "
                              f"(expected {n_choices})", source=src, line=1)
    else:
        new = np.ones(m, dtype=bool)
        new[1:] = src_state[1:] != src_state[:-1]
        starts = np.flatnonzero(new)
        c_state = src_state[starts]
    # (the model's index types, int32 when the sizes allow; succ was checked above)
    succ = succ.astype(index_dtype(n))
    indptr = np.empty(len(starts) + 1, dtype=index_dtype(m))
    indptr[:-1] = starts
    indptr[-1] = m
    rs_type = index_dtype(len(starts))
    row_starts = np.zeros(n + 1, dtype=rs_type)
    np.cumsum(np.bincount(c_state, minlength=n), dtype=rs_type, out=row_starts[1:])
    # actions: the optional fifth column of the first line of each choice
    table: dict[str, int] = {}
    actions = np.zeros(len(starts), dtype=np.int32)
    if kind == "mdp":
        has_act = count[starts] == 5
        if has_act.any():
            tok = first[starts[has_act]] + 4
            raw = bytes(buf)
            texts = [raw[a:b].decode("utf-8", "replace")
                     for a, b in zip(ts[tok].tolist(), te[tok].tolist())]
            idx = [table.setdefault(t, len(table)) for t in texts]
            actions[has_act] = idx
        if not has_act.all():
            actions[~has_act] = table.setdefault(NOLABEL, len(table))
    else:
        table[NOLABEL] = 0
    state_line = file_line[np.minimum(np.searchsorted(src_state, np.arange(n)), m - 1)]
    return {
        "n": n, "kind": kind, "row_starts": row_starts, "indptr": indptr, "succ": succ,
        "prob": prob, "actions": actions, "action_names": list(table),
        "state_line": state_line, "choice_line": file_line[starts],
    }


def _check_declared_states(n: int, src_state: np.ndarray, deadlocks: Deadlocks, src: str) -> None:
    """The header's state count against the states that have lines (sorted *src_state*), before
    any array of that size exists."""
    sources = src_state[np.concatenate([[True], src_state[1:] != src_state[:-1]])]
    missing = n - len(sources)
    if missing <= 0:
        return
    gap = np.flatnonzero(sources != np.arange(len(sources)))
    first = int(gap[0]) if len(gap) else len(sources)
    if deadlocks == "error":
        raise FormatError(f"state {first} has no transition line (a deadlock; {missing:,} of the "
                          f"{n:,} states the header declares have none); expected lines for every "
                          "state, or --deadlocks selfloop", source=src, line=1)
    if missing > max(len(sources), MAX_FILLED_DEADLOCKS):
        raise FormatError(f"the header declares {n:,} states but only {len(sources):,} have "
                          f"transition lines; --deadlocks selfloop fills in at most "
                          f"{max(len(sources), MAX_FILLED_DEADLOCKS):,} (expected STATES to match "
                          "the file)", source=src, line=1)


def _hinted_sizes(L: _Lines, body: np.ndarray, kind: str) -> tuple[int, int]:
    """States and transitions of a Storm-style ``.tra`` (a ``mdp``/``dtmc`` hint line
    instead of PRISM's counts): the largest state number + 1, and the line count."""
    n = 0
    cols = (0, 2) if kind == "mdp" else (0, 1)
    for i in body.tolist():
        parts = L.text(i).split()
        for k in cols:
            if k < len(parts) and parts[k].isdigit():
                n = max(n, int(parts[k]) + 1)
    return n, len(body)


def _parse_lab(data: bytes, src: str, n: int) -> dict[str, np.ndarray]:
    text = data.decode("utf-8")
    lines = text.split("\n")
    decls = _LAB_DECL.findall(lines[0])
    if not decls or _LAB_DECL.sub("", lines[0]).strip():
        raise FormatError(f"header {lines[0].strip()[:40]!r} (expected declarations like "
                          "0=\"init\" 1=\"deadlock\")", source=src, line=1)
    names = {int(i): name for i, name in decls}
    members: dict[int, list[int]] = {i: [] for i in names}
    for lineno, line in enumerate(lines[1:], start=2):
        line = line.strip()
        if not line:
            continue
        head, colon, rest = line.partition(":")
        if not colon or not head.strip().isdigit():
            raise FormatError(f"line {line[:40]!r} (expected 'STATE: LABEL_IDS')", source=src,
                              line=lineno)
        s = int(head)
        if s >= n:
            raise FormatError(f"state {s} out of range (expected 0..{n - 1})", source=src,
                              line=lineno)
        for tok in rest.split():
            if not tok.isdigit() or int(tok) not in members:
                raise FormatError(f"label id {tok!r} not declared (expected one of "
                                  f"{sorted(names)})", source=src, line=lineno)
            members[int(tok)].append(s)
    out = {}
    for i, name in names.items():
        mask = np.zeros(n, dtype=bool)
        mask[members[i]] = True
        out[name] = mask
    return out


def _parse_sta(data: bytes, src: str, n: int) -> list[str]:
    lines = data.decode("utf-8").split("\n")
    head = lines[0].strip()
    if not (head.startswith("(") and head.endswith(")")):
        raise FormatError(f"header {head[:40]!r} (expected variable names like '(x,y)')",
                          source=src, line=1)
    variables = [v.strip() for v in head[1:-1].split(",")]
    names = [""] * n
    seen = 0
    for lineno, line in enumerate(lines[1:], start=2):
        line = line.strip()
        if not line:
            continue
        sid, colon, vals = line.partition(":")
        vals = vals.strip()
        if not colon or not sid.strip().isdigit() or not (vals.startswith("(")
                                                          and vals.endswith(")")):
            raise FormatError(f"line {line[:40]!r} (expected 'ID:(v1,v2,...)')", source=src,
                              line=lineno)
        s = int(sid)
        values = [v.strip() for v in vals[1:-1].split(",")]
        if s >= n or len(values) != len(variables):
            raise FormatError(f"line {line[:40]!r} (expected a state 0..{n - 1} with "
                              f"{len(variables)} values)", source=src, line=lineno)
        names[s] = "[" + " & ".join(f"{v}={x}" for v, x in zip(variables, values)) + "]"
        seen += 1
    if seen != n:
        raise FormatError(f"{seen} state lines for {n} states (expected one per state)",
                          source=src, line=len(lines))
    return names


def _valuations(names: tuple[str, ...] | None) -> tuple[list[str], list[list[str]]] | None:
    """Variables and values if every name is a valuation ``[x=1 & y=2]`` over the same
    variables, else None."""
    if not names:
        return None
    variables: list[str] | None = None
    rows = []
    for name in names:
        m = _VALUATION.match(name)
        if not m:
            return None
        parts = [p.strip().partition("=") for p in m.group(1).split("&")]
        if any(not eq or not v or "," in x or "(" in x for v, eq, x in parts):
            return None
        vs = [v.strip() for v, _, _ in parts]
        if variables is None:
            variables = vs
        elif vs != variables:
            return None
        rows.append([x.strip() for _, _, x in parts])
    assert variables is not None
    return variables, rows


def write_prism_explicit(model: MDP, tra_path: str | os.PathLike[str]) -> None:
    """Write *model* as ``.tra`` and ``.lab`` (and ``.sta``) files beside *tra_path*.

    The ``.lab`` file declares ``init`` (the initial state) first, then the
    model's other labels in sorted order. A ``.sta`` file is written only when
    every state name is a variable valuation like ``[x=1 & y=2]`` (the form the
    DRN reader keeps); otherwise state names are not stored, and an existing
    ``.sta`` file beside *tra_path* is removed (it would be read with the new
    ``.tra``). A DTMC's ``.tra``
    has no action column, so a DTMC's action names are not stored.
    Each file is written to a temporary file and renamed into place.
    """
    tra, lab, sta = sibling_paths(tra_path)
    labels = dict(model.labels)
    init = np.zeros(model.n_states, dtype=bool)
    init[model.initial_states] = True
    if "init" in labels and not np.array_equal(labels["init"], init):
        raise FormatError("label 'init' does not mark exactly the initial states; the .lab "
                          f"format uses it for the initial states (expected only state(s) "
                          f"{model.initial_states[:5].tolist()})")
    if model.initial != model.initial_states.min():
        raise FormatError(f"the first initial state {model.initial} is not the lowest "
                          f"({int(model.initial_states.min())}); .lab keeps no order of initial states")
    for name in labels:
        if '"' in name or "\n" in name:
            raise FormatError(f"label {name!r} cannot be written to .lab (expected no quotes)")
    for a in model.action_names:
        if model.kind == "mdp" and (not a or any(c.isspace() for c in a)):
            raise FormatError(f"action name {a!r} cannot be written to .tra "
                              "(expected a name without blanks)")
    order = ["init"] + sorted(k for k in labels if k != "init")
    labels["init"] = init
    probs = _format_probs(model.prob)
    succ = model.succ.tolist()
    src = model.transition_source
    cs = model.choice_state.tolist()
    if model.kind == "mdp":
        local = (np.arange(model.n_choices) - model.row_starts[model.choice_state]).tolist()
        names = model.choice_names()
        suffix = ["" if a == NOLABEL else " " + a for a in names]
        rows = [f"{cs[c]} {local[c]} {d} {p}{suffix[c]}"
                for c, d, p in zip(src.tolist(), succ, probs)]
        header = f"{model.n_states} {model.n_choices} {model.n_transitions}"
    else:
        rows = [f"{cs[c]} {d} {p}" for c, d, p in zip(src.tolist(), succ, probs)]
        header = f"{model.n_states} {model.n_transitions}"
    with atomic_output(tra) as fh:
        fh.write(header + "\n")
        fh.write("\n".join(rows) + "\n")
    per_state: list[list[str]] = [[] for _ in range(model.n_states)]
    for i, name in enumerate(order):
        for s in np.flatnonzero(labels[name]).tolist():
            per_state[s].append(str(i))
    with atomic_output(lab) as fh:
        fh.write(" ".join(f'{i}="{name}"' for i, name in enumerate(order)) + "\n")
        fh.write("".join(f"{s}: {' '.join(ids)}\n" for s, ids in enumerate(per_state) if ids))
    if model.state_names is None and model.valuations is not None:
        v = model.valuations
        val = (list(v.names), [[("true" if x else "false") if b else str(x) for x, b in zip(row, v.is_bool)]
                               for row in v.values.tolist()])
    else:
        val = _valuations(model.state_names)
    if val is None:
        # the three files are one model: an older .sta beside would give wrong names
        sta.unlink(missing_ok=True)
    else:
        variables, values = val
        with atomic_output(sta) as fh:
            fh.write("(" + ",".join(variables) + ")\n")
            fh.write("".join(f"{s}:({','.join(v)})\n" for s, v in enumerate(values)))
